"""The reference the C is checked against never loads the CasADi model, codegen, the C binding or CasADi.

Each import runs in a fresh interpreter, so what another test imported cannot hide (or cause) a leak.
"""
import subprocess
import sys

import pytest

FORBIDDEN = ("hoverfuse.model", "hoverfuse.codegen", "hoverfuse.firmware_c", "casadi")
REFERENCE_PACKAGES = ["hoverfuse.pyref.reference", "hoverfuse.pyref.vision"]
PROBE = """
import importlib, pkgutil, sys
pkg = importlib.import_module({name!r})
for info in pkgutil.iter_modules(pkg.__path__, pkg.__name__ + "."):
    importlib.import_module(info.name)
print("\\n".join(sorted(sys.modules)))
"""


def loaded_modules(package: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", PROBE.format(name=package)], check=True,
                         capture_output=True, text=True).stdout
    return set(out.split())


@pytest.mark.parametrize("package", REFERENCE_PACKAGES)
def test_reference_loads_no_model_codegen_binding_or_casadi(package):
    loaded = loaded_modules(package)
    assert package + ".ekf" in loaded or package + ".visual_yaw" in loaded  # the probe did import the package
    leaks = sorted(m for m in loaded if any(m == f or m.startswith(f + ".") for f in FORBIDDEN))
    assert leaks == []


def test_probe_sees_a_forbidden_import():
    """The probe itself works: importing codegen's modules does load the model and CasADi."""
    loaded = loaded_modules("hoverfuse.codegen")
    assert {"casadi", "hoverfuse.model.ekf"} <= loaded
