"""The host's fast paths of the visual yaw give the portable C's bits: the GCC-vector butterflies, maxima and
packing (with and without AVX) against -DHF_FFT_PORTABLE (plain C, as a compiler without vector extensions
builds it), frame by frame, for every supported patch size, cached and uncached. tests/test_visual_arm.py
proves the M4F's assembly against the host; this closes the chain whatever the CI machine's CPU."""
import math
import platform

import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import VisualLibrary, build, host_lines
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.visual_yaw import VisualYawSettings

X86 = platform.machine().lower() in ("x86_64", "amd64")


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    seq = simulate(tmp_path_factory.mktemp("spin") / "spin", duration=0.3, seed=6, scenario="spin")
    cam = asl.read_camera(seq / "mav0" / "cam0")
    frames = [asl.load_frame(cam, i) for i in range(len(cam.files))]
    frames.insert(3, np.zeros_like(frames[0]))  # a dark frame
    frames.insert(5, np.random.default_rng(0).integers(0, 256, frames[0].shape, dtype=np.uint8))  # noise
    return cam.camera, frames


@pytest.fixture(scope="module")
def builds():
    variants = {"default": (), "portable": ("-DHF_FFT_PORTABLE",)}
    if X86:
        variants["no-avx"] = ("-mno-avx",)  # the SSE2 vectors: two complex values a step
    return {name: VisualLibrary(build(flags)) for name, flags in variants.items()}


@pytest.mark.parametrize("patch_size", [32, 64, 128])
@pytest.mark.parametrize("cache_spectra", [True, False])
def test_host_vector_paths_equal_the_portable_c_bit_for_bit(sequence, builds, patch_size, cache_spectra):
    camera, frames = sequence
    settings = VisualYawSettings(patch_size=patch_size)
    lines = {name: host_lines(camera, settings, frames, math.nan, cache_spectra, lib=lib)
             for name, lib in builds.items()}
    statuses = [int(line.split()[0], 16) for line in lines["portable"]]
    assert statuses[0] == 1 and statuses.count(0) >= len(frames) - 4  # first frame, then measured frames
    for name, got in lines.items():
        assert got == lines["portable"], name
