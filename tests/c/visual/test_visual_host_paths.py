"""The host's fast paths of the visual yaw give the portable C's bits: the GCC-vector butterflies, maxima,
packing and products (with AVX2, AVX alone and SSE2) against -DHF_FFT_PORTABLE (plain C, as a compiler
without vector extensions builds it), frame by frame, for every supported patch size, cached and uncached,
flat patches included. tests/m4f/test_visual_m4f.py proves the M4F's assembly against the host; this closes the
chain whatever the CI machine's CPU (the AVX2 path where the CPU has it)."""
import math
import platform
from pathlib import Path

import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import VISUAL_CFLAGS, VisualLibrary, build, host_lines
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.visual_yaw import VisualYawSettings

X86 = platform.machine().lower() in ("x86_64", "amd64")
CPU_FLAGS = set(next((line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("flags")),
                     "").split()) if Path("/proc/cpuinfo").exists() else set()


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    seq = simulate(tmp_path_factory.mktemp("spin") / "spin", duration=0.3, seed=6, scenario="spin")
    cam = asl.read_camera(seq / "mav0" / "cam0")
    frames = [asl.load_frame(cam, i) for i in range(len(cam.files))]
    frames.insert(3, np.zeros_like(frames[0]))  # a dark frame
    frames.insert(5, np.random.default_rng(0).integers(0, 256, frames[0].shape, dtype=np.uint8))  # noise
    half_flat = frames[7].copy()
    half_flat[:, half_flat.shape[1] // 2:] = 128  # flat patches reach the correlation: all-equal surfaces, ties
    frames.insert(8, half_flat)
    return cam.camera, frames


@pytest.fixture(scope="module")
def builds():
    variants = {"default": (), "portable": ("-DHF_FFT_PORTABLE",)}
    if X86:
        variants["no-avx"] = ("-mno-avx",)  # the SSE2 vectors: two complex values a step
    if X86 and "avx" in CPU_FLAGS:
        variants["avx-no-avx2"] = ("-mavx", "-mno-avx2")  # eight-lane maxima, the packing row by row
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


@pytest.mark.skipif(not (X86 and "avx2" in CPU_FLAGS), reason="no AVX2 on this CPU: hf_phasecorr_vec.h's AVX2 "
                    "path is not run here")
def test_the_default_build_runs_the_avx2_path_where_the_cpu_has_it():
    assert "-mavx2" in VISUAL_CFLAGS
