"""Shared fixtures (the C filter built once per session in each precision) and the CI strictness.

Under CI=true (.ci/run in CI) nothing may be skipped: a missing tool is an error, and any other skip is
turned into a failure by the hook below, so a green CI means every test ran. Elsewhere a test whose tool
is missing skips and says why (pytest -rs prints it).
"""
import os
import shutil
from pathlib import Path

import pytest

from hoverfuse.firmware_c.binding import CLibrary

REPO = Path(__file__).resolve().parent.parent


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


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if in_ci() and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"skipped under CI=true, which allows no skip: {reason}"


@pytest.fixture(scope="session")
def clib_float():
    return CLibrary("float")


@pytest.fixture(scope="session")
def clib_double():
    return CLibrary("double")
