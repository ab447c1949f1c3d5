"""Shared fixtures: the C filter built once per session in each precision."""
from pathlib import Path

import pytest

from hoverfuse.firmware_c.binding import CLibrary

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def clib_float():
    return CLibrary("float")


@pytest.fixture(scope="session")
def clib_double():
    return CLibrary("double")
