"""The C library's public headers, from the manifests, and a reader of the hf_* names they declare
(tests/c/common/test_c_api_names.py, test_c_cplusplus.py)."""
import re

from hoverfuse.firmware_c import manifest

INTERNAL = {"hf_macros.h"}  # shared by the .c files, included by no public header
DECLARATION = re.compile(r"(?:^|;|\})\s*(?:extern\s+)?([A-Za-z_][\w\s\*]*?)\b(hf_\w+)\s*(\(|;|\[)", re.S)


def public_headers():
    """(module, header path) of every header a manifest lists, without the fast paths, the generated kernels'
    and the internal ones: those directly in a module folder."""
    headers = {h for m in manifest.MODULES for h in manifest.headers(m)}
    return sorted((h.parent.name, h) for h in headers if h.parent.parent == manifest.HERE and h.name not in INTERNAL)


def declarations(text):
    """(return type, name) of each top-level function or object declaration named hf_*."""
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    code = re.sub(r"^\s*#.*$", "", code, flags=re.M)
    return [((m.group(1).replace("*", " ").split() or [""])[-1], m.group(2)) for m in DECLARATION.finditer(code)
            if "typedef" not in m.group(1)]
