"""The C API convention (docs/c_api.md), read from the public headers the manifests list: every public
function and extern object starts with its header's name (hf_<basename>_) or its module's prefix
(hf_<module>_), every type with Hf<Basename> or Hf<Module>, every macro with HF_<BASENAME>_ or
HF_<MODULE>_; every getter (*_get_*) and every check (*_check) returns an HfStatus."""
import re

import pytest

from support.c_headers import declarations, public_headers


@pytest.mark.parametrize("module,header", public_headers(), ids=lambda x: getattr(x, "name", x))
def test_public_names_carry_their_file_or_module_prefix(module, header):
    prefixes = (f"{header.stem}_", f"hf_{module}_")
    names = [name for _, name in declarations(header.read_text())]
    assert [n for n in names if not n.startswith(prefixes)] == [], header.name


def _camel(name):
    return "Hf" + "".join(part.capitalize() for part in name.split("_"))


@pytest.mark.parametrize("module,header", public_headers(), ids=lambda x: getattr(x, "name", x))
def test_types_and_macros_carry_their_file_or_module_prefix(module, header):
    """hf_real (the precision's scalar) and the include guard are the only names outside the rule."""
    code = re.sub(r"/\*.*?\*/", "", header.read_text(), flags=re.S)
    base = header.stem.removeprefix("hf_")
    types = set(re.findall(r"\}\s*(\w+)\s*;", code)) | set(re.findall(r"typedef\s+[\w\s\*]+?\b(\w+)\s*;", code))
    macros = set(re.findall(r"^\s*#\s*define\s+(\w+)", code, re.M)) - {header.name.upper().replace(".", "_")}
    assert [t for t in types - {"hf_real"} if not t.startswith((_camel(base), _camel(module)))] == [], header.name
    assert [m for m in macros if not m.startswith((f"HF_{base.upper()}_", f"HF_{module.upper()}_"))] == [], header.name


@pytest.mark.parametrize("module,header", public_headers(), ids=lambda x: getattr(x, "name", x))
def test_getters_and_checks_return_a_status(module, header):
    decls = declarations(header.read_text())
    wrong = [(t, n) for t, n in decls if ("_get_" in n or n.endswith("_check")) and t != "HfStatus"]
    assert wrong == [], header.name


def test_the_declaration_reader_finds_what_it_must():
    """The reader above on a written-out header: functions, an extern object, pointers; not typedefs."""
    text = ("/* int hf_in_comment(void); */\nextern const HfX hf_x_default;\n"
            "typedef struct { int a; } HfX;\nHfStatus hf_x_get_a(const HfX *x, int *a);\n"
            "float *hf_y_ptr(void);\nuint32_t hf_x_get_b(const HfX *x);\n")
    assert declarations(text) == [("HfX", "hf_x_default"), ("HfStatus", "hf_x_get_a"), ("float", "hf_y_ptr"),
                                  ("uint32_t", "hf_x_get_b")]
