"""The C visual yaw on the emulated Cortex-M4F (QEMU mps2-an386) gives the host float build's bits, frame by
frame, on a short simulated sequence linked into the program (arm/visual_main.c)."""
import math
import shutil
import subprocess

import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import HERE as FIRMWARE, host_lines, write_arm_inputs
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.visual_yaw import VisualYawSettings

TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-objcopy", "qemu-system-arm", "make")
missing = [t for t in TOOLS if shutil.which(t) is None]
pytestmark = pytest.mark.skipif(bool(missing), reason=f"missing {', '.join(missing)}")
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config", "enable=on,target=native",
        "-kernel"]


@pytest.mark.parametrize("cache_spectra", [True, False])
def test_qemu_cortex_m4f_visual_yaw_equals_host_float_build_bit_for_bit(tmp_path, cache_spectra):
    seq = simulate(tmp_path / "spin", duration=0.3, seed=6, scenario="spin")
    cam = asl.read_camera(seq / "mav0" / "cam0")
    frames = [asl.load_frame(cam, i) for i in range(len(cam.files))]
    frames.insert(3, np.zeros_like(frames[0]))           # a dark frame
    frames.insert(5, np.random.default_rng(0).integers(0, 256, frames[0].shape, dtype=np.uint8))  # noise
    settings = VisualYawSettings()
    work = tmp_path / "firmware_c"
    shutil.copytree(FIRMWARE, work, ignore=shutil.ignore_patterns("build", "__pycache__"))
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
