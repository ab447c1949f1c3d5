"""Shared fixtures (the C filter built once per session in each precision) and the CI strictness.

Under CI=true (.ci/run in CI) nothing may be skipped: a missing tool is an error (support/tools.py), and
any other skip is turned into a failure by the hook below, so a green CI means every test ran.
"""
import pytest

from hoverfuse.firmware_c.binding import CLibrary
from support.tools import in_ci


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
