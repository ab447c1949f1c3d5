"""What many tests share: the repository root and the CI strictness for missing tools.

Under CI=true (.ci/run in CI) nothing may be skipped: a missing tool is an error. Elsewhere a test whose
tool is missing skips and says why (pytest -rs prints it).
"""
import os
import shutil
from pathlib import Path

import pytest

# Every program these tests run; .ci/run installs each (tests/repo/test_repo_ci.py checks that it knows them all).
ARM_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "arm-none-eabi-objdump",
             "arm-none-eabi-ar", "qemu-system-arm", "make", "gcc")

REPO = Path(__file__).resolve().parents[2]
TESTS = REPO / "tests"


def in_ci() -> bool:
    return os.environ.get("CI") == "true"


def skip_or_fail(reason: str):
    """Skip with the reason, or under CI=true fail with it."""
    if in_ci():
        pytest.fail(f"{reason} (CI=true: this is an error, not a skip)", pytrace=False)
    pytest.skip(reason)


def require_tools(*tools: str, hint: str = ""):
    """Skip (fail in CI) unless every named program is on PATH."""
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        skip_or_fail(f"missing {', '.join(missing)}" + (f" ({hint})" if hint else ""))


def copy_firmware(dest: Path, *also_ignore: str) -> Path:
    """A copy of the package's firmware_c at dest as a fresh clone has it (no build/, no caches), for the
    tests that build it with make, CMake or the cross compiler; also_ignore: more names to leave out."""
    from hoverfuse.firmware_c import manifest
    shutil.copytree(manifest.HERE, dest, ignore=shutil.ignore_patterns("build", "__pycache__", *also_ignore))
    return dest
