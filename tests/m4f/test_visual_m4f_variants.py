"""The Cortex-M4F visual yaw's other builds give the host float build's bits too (as tests/m4f/test_visual_m4f.py
for the default build): without unaligned access (the 8-bit product rows' C instead of their word loads,
hf_phasecorr.h), with a frame pointer (the asm's operands in one core register fewer), at -O0 (the phase
correlation's C) and with HF_FFT_PORTABLE (no assembly at all)."""
import math
import shutil
import subprocess

import pytest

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


VARIANTS = {"no-unaligned": ["ARM_CC=arm-none-eabi-gcc -mno-unaligned-access"],
            "frame-pointer": ["ARM_CC=arm-none-eabi-gcc -fno-omit-frame-pointer"],
            "O0": ["ARM_VIS_OPT=-O0"], "portable": ["ARM_CC=arm-none-eabi-gcc -DHF_FFT_PORTABLE"]}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_qemu_cortex_m4f_variant_equals_host_float_build_bit_for_bit(tmp_path, variant):
    seq = simulate(tmp_path / "spin", duration=0.3, seed=6, scenario="spin")
    cam = asl.read_camera(seq / "mav0" / "cam0")
    frames = [asl.load_frame(cam, i) for i in range(len(cam.files))]
    settings = VisualYawSettings()
    work = tmp_path / "firmware_c"
    copy_firmware(work)
    write_arm_inputs(tmp_path / "inputs", cam.camera, settings, frames, math.nan)
    r = subprocess.run(["make", "-C", str(work), "arm-visual", f"ARM_INPUTS={tmp_path / 'inputs'}",
                        *VARIANTS[variant]], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    run = subprocess.run(QEMU + [str(work / "build" / "arm" / "hf_visual_check.elf")], capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    host = host_lines(cam.camera, settings, frames, math.nan)
    assert run.stderr.splitlines() == host
    statuses = [int(line.split()[0], 16) for line in host]
    assert statuses[0] == 1 and statuses.count(0) >= len(frames) - 2
