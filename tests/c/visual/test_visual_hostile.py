"""Hostile frames and arguments for the C visual yaw under AddressSanitizer and UBSan (tests/c/visual/visual_hostile.c):
each gets a status, never a crash, and an argument error leaves the whole state bit-identical."""
import shutil

import pytest

from hoverfuse.firmware_c.visual_binding import STRICT_CFLAGS, VISUAL_INCLUDES, VISUAL_SOURCES
from pathlib import Path

from support.sanitized import run_sanitized

DRIVER = Path(__file__).parent / "visual_hostile.c"
ERR_ARG = 8


@pytest.fixture(scope="module")
def lines(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    exe = tmp_path_factory.mktemp("hostile") / "visual_hostile"
    # the driver's texture generator converts freely (no -Wconversion); the library is built strict
    flags = [f for f in STRICT_CFLAGS if f != "-Wconversion"] + list(VISUAL_INCLUDES)
    out = run_sanitized([DRIVER, *VISUAL_SOURCES], exe, flags)
    return [line.split() for line in out.splitlines()]


def test_bad_setup_is_rejected(lines):
    got = {name: int(st) for name, st, *_ in lines if name.startswith("setup_")}
    assert got == {k: ERR_ARG for k in ("setup_zero_focal", "setup_negative_focal", "setup_nan_focal",
                                         "setup_image_smaller_than_patch", "setup_small_buffer", "setup_null",
                                         "setup_bad_cache_flag")}


def test_argument_errors_leave_the_state_bit_identical(lines):
    cases = {"null_frame", "null_state", "zero_size", "stride_below_width", "frame_smaller_than_grid", "negative_size"}
    seen = [(name, int(st), int(same)) for name, st, same, _ in lines if name in cases]
    assert {n for n, _, _ in seen} == cases
    assert all(st == ERR_ARG and same == 1 for _, st, same in seen), seen
    assert not any(line[0] == "STATE" for line in lines)


def test_bad_frames_get_their_status_and_the_yaw_stays_finite(lines):
    got = {}
    for name, st, _, finite in lines:
        if name == "counts":
            continue
        got.setdefault(name, []).append(int(st))
        assert finite == "1", name
    assert got["first_frame"] == [1] and got["textured_moved"] == [0]
    assert got["all_black"] == [2] and got["all_white"] == [3]
    assert got["pure_noise"][0] in (4, 5, 6, 7)
    assert all(st in (5, 6, 7) for st in got["random_bytes"]), got["random_bytes"]  # never a yaw from noise
    assert got["lean_first_frame"] == [1] and got["lean_textured_moved"] == [0]
    assert got["lean_random_bytes"][0] in (5, 6, 7)
    counts = next(line for line in lines if line[0] == "counts")
    assert counts[1] == "1" and counts[3] == "0"
