"""The host examples' shared fixtures: firmware_c copied once per session (its build/ left out) and hf_example
made there in each precision, so the tests of tests/c/examples build each once."""
import subprocess

import pytest

from support.tools import copy_firmware as copy_firmware_to


def copy_firmware(folder):
    """A fresh copy of firmware_c (no build/, no caches) at folder/firmware_c."""
    return copy_firmware_to(folder / "firmware_c")


@pytest.fixture
def fresh_firmware(tmp_path):
    """A copy of firmware_c as a fresh clone has it: nothing built."""
    return copy_firmware(tmp_path)


@pytest.fixture(scope="session")
def example_sources(tmp_path_factory):
    return copy_firmware(tmp_path_factory.mktemp("examples"))


def make_example(work, precision):
    r = subprocess.run(["make", "-C", str(work), f"PRECISION={precision}", f"build/{precision}/hf_example"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return work / "build" / precision / "hf_example"


@pytest.fixture(scope="session")
def example(example_sources):
    """The float build of hf_example (the visual yaw included)."""
    return make_example(example_sources, "float")


@pytest.fixture(scope="session")
def example_double(example_sources):
    return make_example(example_sources, "double")
