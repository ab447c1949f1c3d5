"""The C visual yaw on the emulated Cortex-M4F (QEMU mps2-an386) gives the host float build's bits, frame by
frame, on a short simulated sequence linked into the program (m4f/visual_main.c)."""
import math
import shutil
import subprocess

import numpy as np
import pytest

from hoverfuse.firmware_c.measure import qemu_marks
from hoverfuse.firmware_c.visual_binding import host_lines, write_arm_inputs
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.visual_yaw import VisualYawSettings
from support.tools import copy_firmware

TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-objcopy", "qemu-system-arm", "make")
missing = [t for t in TOOLS if shutil.which(t) is None]
pytestmark = pytest.mark.skipif(bool(missing), reason=f"missing {', '.join(missing)}")
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config", "enable=on,target=native",
        "-kernel"]


# every supported patch size: 32^2 and 128^2 run the plain packing and odd-width column transforms
@pytest.mark.parametrize("patch_size, cache_spectra", [(64, True), (64, False), (32, True), (128, False)])
def test_qemu_cortex_m4f_visual_yaw_equals_host_float_build_bit_for_bit(tmp_path, patch_size, cache_spectra):
    seq = simulate(tmp_path / "spin", duration=0.3, seed=6, scenario="spin")
    cam = asl.read_camera(seq / "mav0" / "cam0")
    frames = [asl.load_frame(cam, i) for i in range(len(cam.files))]
    frames.insert(3, np.zeros_like(frames[0]))           # a dark frame
    frames.insert(5, np.random.default_rng(0).integers(0, 256, frames[0].shape, dtype=np.uint8))  # noise
    settings = VisualYawSettings(patch_size=patch_size)
    work = tmp_path / "firmware_c"
    copy_firmware(work)
    write_arm_inputs(tmp_path / "inputs", cam.camera, settings, frames, math.nan, cache_spectra)
    r = subprocess.run(["make", "-C", str(work), "arm-visual", f"ARM_INPUTS={tmp_path / 'inputs'}"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    run = subprocess.run(QEMU + [str(work / "build" / "arm" / "hf_visual_check.elf")], capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    arm = run.stderr.splitlines()
    host = host_lines(cam.camera, settings, frames, math.nan, cache_spectra)
    assert len(arm) == len(host) == len(frames)
    for k, (a, h) in enumerate(zip(arm, host)):
        assert a == h, f"frame {k}: Cortex-M4F and host differ\narm:  {a}\nhost: {h}"
    statuses = [int(line.split()[0], 16) for line in host]
    assert statuses[0] == 1 and statuses.count(0) >= len(frames) - 4 and 2 in statuses


def m4f_counts(tmp_path, settings):
    """(per-frame instruction counts, module RAM = hf_visual_buffer_bytes + sizeof(HfVisual) on the M4F) of
    m4f/visual_main.c over the spinning sequence of test_qemu_... (every patch moves: every frame runs the
    second pass)."""
    seq = simulate(tmp_path / "spin", duration=0.3, seed=6, scenario="spin")
    cam = asl.read_camera(seq / "mav0" / "cam0")
    frames = [asl.load_frame(cam, i) for i in range(len(cam.files))]
    work = tmp_path / "firmware_c"
    copy_firmware(work)
    buffer = write_arm_inputs(tmp_path / "inputs", cam.camera, settings, frames, math.nan)
    r = subprocess.run(["make", "-C", str(work), "arm-visual", f"ARM_INPUTS={tmp_path / 'inputs'}"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    elf = work / "build" / "arm" / "hf_visual_check.elf"
    marks = qemu_marks(elf, timeout=600)
    per_frame = [b - a for a, b in zip(marks[0::2], marks[1::2])]
    assert len(per_frame) == len(frames)
    nm = subprocess.run(["arm-none-eabi-nm", "-S", str(elf)], capture_output=True, text=True, check=True).stdout
    state = [int(line.split()[1], 16) for line in nm.splitlines() if line.split()[-1:] == ["v"]]
    assert len(state) == 1
    return per_frame, buffer + state[0]


def test_m4f_instruction_and_ram_budget_of_64_px_patches(tmp_path):
    """Deterministic QEMU counts of the default paper configuration (9 patches of 64^2 at 752x480, cached
    phasors): the module's RAM within issue 12's 192 KB (an STM32F4's), and a per-frame ceiling that guards
    the measured cost (6.99-7.17 M on this sequence, arm-none-eabi-gcc 12.2.1: another compiler version may
    move it) within issue 12's 8 M."""
    per_frame, ram = m4f_counts(tmp_path, VisualYawSettings())
    assert ram <= 192 * 1024, ram
    assert max(per_frame[1:]) <= 7_350_000, per_frame
    assert min(per_frame[1:]) > 6_000_000  # the frames were processed, second pass included


def test_m4f_instruction_budget_of_32_px_patches(tmp_path):
    """9 patches of 32^2 at 752x480 stay well within issue 12's 8 M instructions per frame (at most 2.28 M
    here, arm-none-eabi-gcc 12.2.1), in 51 KB."""
    per_frame, ram = m4f_counts(tmp_path, VisualYawSettings(patch_size=32))
    assert max(per_frame[1:]) <= 2_350_000, per_frame
    assert min(per_frame[1:]) > 1_500_000  # the frames were processed, not rejected early
    assert ram <= 52 * 1024, ram
