"""The improved visual mode (the C keyframe tracker, 9 x 64^2 windows at 752 x 480) on the Cortex-M4F: the
module's RAM and the instructions of every frame, counted under QEMU mps2-an386 (deterministic counts, marks
around every hf_keyframe_process in m4f/keyframe_main.c), against the budget of a 168 MHz M4F at 20 Hz
(8,000,000 instructions a frame at one a cycle, 192 KiB of RAM), with the M4F output bit-identical to the host
float build's on the same frames.

Needs arm-none-eabi-gcc (with newlib) and qemu-system-arm; without them these tests skip. bench/keyframe_m4f.py
reports the same counts on longer scenarios (docs/figures.md, section keyframe_m4f).
"""
import shutil
import subprocess
from dataclasses import replace

import pytest

from hoverfuse.firmware_c.measure import qemu_marks
from hoverfuse.firmware_c.visual_binding import keyframe_host_lines, write_keyframe_arm_inputs
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation.metrics import interpolate_groundtruth
from hoverfuse.pyref.sim.render import load_texture
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.keyframe import m4f_realtime
from hoverfuse.pyref.vision.visual_yaw import VisualYawSettings
from support.tools import copy_firmware
from support.views import body_R, make_camera, quat_of, view

TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "qemu-system-arm")
missing = [t for t in TOOLS if shutil.which(t) is None]
pytestmark = pytest.mark.skipif(bool(missing), reason=f"missing {', '.join(missing)}")
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config", "enable=on,target=native",
        "-kernel"]
FRAME_BUDGET = 8_000_000  # 168 MHz / 20 Hz, one instruction a cycle
RAM_BUDGET = 192 * 1024   # buffer + state
_LIBRARY = VisualYawSettings(mode="improved")  # 9 x 64^2, the library's default: a whole second pass
WHOLE = _LIBRARY
# the M4F's real-time configuration: at most 2 windows measured again, and a key made on the frame after the one
# that asked for it (docs/visual_yaw.md "Cost on the M4F")
DEFAULT = replace(_LIBRARY, keyframe=m4f_realtime(_LIBRARY.keyframe))
AT_ONCE = replace(DEFAULT, keyframe=replace(DEFAULT.keyframe, defer_key=False))  # a switching frame also keys
ONE_PASS = replace(DEFAULT, keyframe=replace(DEFAULT.keyframe, second_pass_px=1e9))  # never a second pass


@pytest.fixture(scope="module")
def spin(tmp_path_factory):
    """8 frames of the simulated spin (fast yaw: the prediction is poor after the key, so the default
    settings measure some frames twice) and their ground-truth attitudes."""
    seq = simulate(tmp_path_factory.mktemp("kf") / "spin", duration=0.4, seed=6, scenario="spin")
    s = asl.read_sequence(seq)
    q, _ = interpolate_groundtruth(s.groundtruth.t_ns, s.groundtruth.q, s.cam.t_ns)
    return s.cam.camera, [asl.load_frame(s.cam, i) for i in range(len(s.cam.files))], list(q)


@pytest.fixture(scope="module")
def turn():
    """Ten rendered views of gravel turning 0.08 rad a frame (1.6 rad/s at 20 Hz) and their attitudes: the key
    is about to leave the view on frame 6, which switches it (deferred: frame 7 makes the new key)."""
    tex, cam = load_texture("gravel"), make_camera()
    yaws = [0.08 * i for i in range(10)]
    frames = [view(tex, cam, y, p=(0.3 + 0.01 * i, -0.2, 1.0)) for i, y in enumerate(yaws)]
    return cam, frames, [quat_of(body_R(y)) for y in yaws]


def run_m4f(tmp_path, camera, settings, frames, q):
    """(per-frame instructions, buffer bytes + sizeof(HfKeyframe)) of m4f/keyframe_main.c, after checking
    that its printed bits equal the host float build's frame by frame."""
    work = tmp_path / "firmware_c"
    copy_firmware(work)
    buffer = write_keyframe_arm_inputs(tmp_path / "inputs", camera, settings, frames, q)
    r = subprocess.run(["make", "-C", str(work), "arm-keyframe", f"ARM_INPUTS={tmp_path / 'inputs'}"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    elf = work / "build" / "arm" / "hf_keyframe_check.elf"
    run = subprocess.run([*QEMU, str(elf)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stderr.splitlines() == keyframe_host_lines(camera, settings, frames, q)
    marks = qemu_marks(elf, timeout=600)
    nm = subprocess.run(["arm-none-eabi-nm", "-S", str(elf)], capture_output=True, text=True, check=True).stdout
    state = [int(line.split()[1], 16) for line in nm.splitlines() if line.split()[-1:] == ["k"]]
    assert len(state) == 1
    return [b - a for a, b in zip(marks[0::2], marks[1::2])], buffer + state[0]


def test_every_frame_fits_the_m4f_budget_in_192_kib(tmp_path, spin):
    """The default settings on the spin: every frame (the key, one-pass frames and frames measured again) is
    compared with 8 M instructions, and the module's RAM (buffer + state) with 192 KiB (188,688 B:
    hf_keyframe.h's formula, 185,352, + the state). No frame switches the key here; the next test has
    switches."""
    camera, frames, q = spin
    per_frame, ram = run_m4f(tmp_path, camera, DEFAULT, frames, q)
    assert len(per_frame) == len(frames) == 8
    assert max(per_frame) <= FRAME_BUDGET, per_frame
    assert ram == 188_688 <= RAM_BUDGET


def test_a_deferred_key_keeps_every_frame_of_a_switch_in_budget(tmp_path, turn):
    """A frame that measures and then switches the key pays for both: over the budget (11.6 M on the spin,
    docs/visual_yaw.md "Cost on the M4F"). With defer_key the next frame makes the key and is not measured, so
    the costliest frame is one or the other, and every frame fits; the switching frame is then an ordinary one."""
    camera, frames, q = turn
    at_once, _ = run_m4f(tmp_path / "at_once", camera, AT_ONCE, frames, q)
    deferred, _ = run_m4f(tmp_path / "deferred", camera, DEFAULT, frames, q)
    assert at_once[6] > FRAME_BUDGET >= max(deferred), (at_once, deferred)
    assert deferred[6] < at_once[6] and deferred[7] <= deferred[0] * 1.1, (at_once, deferred)


def test_a_second_pass_costs_its_windows(tmp_path, spin):
    """A frame measured again re-samples and correlates at most second_pass_windows (2) of the 9 windows: it
    is compared with 11/9 of the costliest one-pass frame (second_pass_px so large that no frame is measured
    again); a whole second pass (second_pass_windows = 9) with twice that frame. The spin does trigger second
    passes (else nothing is compared): some default frames cost more than every one-pass frame."""
    camera, frames, q = spin
    one, _ = run_m4f(tmp_path / "one", camera, ONE_PASS, frames, q)
    default, _ = run_m4f(tmp_path / "default", camera, DEFAULT, frames, q)
    whole, _ = run_m4f(tmp_path / "whole", camera, WHOLE, frames, q)
    assert default[0] == one[0] == whole[0] <= FRAME_BUDGET  # the key: no measurement yet
    assert max(default) > max(one[1:]) and max(whole) > max(default), (one, default, whole)
    assert max(default) <= 11 / 9 * max(one), (one, default)
    assert max(whole) <= 2 * max(one), (one, whole)
