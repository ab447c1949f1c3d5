"""The C visual yaw is float-pure and heap-free: no double literal in its sources; on the objects (host at
-O0/-O2/-Os, on x86-64 also the AVX2 fast paths at -O3, and the Cortex-M4F build) no double libm symbol, no
double instruction, no heap, no globals.
"""
import platform
import re
import shutil
import subprocess

import pytest

from hoverfuse.firmware_c import manifest
from hoverfuse.firmware_c.visual_binding import HERE as FIRMWARE, STRICT_CFLAGS, VISUAL_INCLUDES
from support.purity import assert_float_object
from support.tools import copy_firmware

UNITS = ("hf_visual", "hf_phasecorr", "hf_robust", "hf_camera", "hf_vmath", "hf_fft",
         "hf_warp", "hf_texture")  # the improved mode's primitives
HEAP = {"malloc", "free", "calloc", "realloc", "_malloc_r", "_free_r", "sbrk", "_sbrk"}
ALLOWED = {"memcpy", "memset", "sqrtf", "abs", "hf_trig_sincos", "hf_trig_atan2", "__aeabi_ul2f", "__floatundisf"} | {
    f"hf_{n}" for n in ("fft_setup", "fft_rfft2", "fft_rfft2_pack", "fft_rfft2_packed", "fft_irfft2",
                        "fft_irfft2_unscaled", "fft_irfft2_prepared", "vmath_expf", "vmath_logf", "vmath_rintf",
                        "camera_check", "camera_normalize", "camera_distort", "warp_cubic", "texture_select",
                        "robust_homography", "robust_similarity", "robust_fit_similarity", "phasecorr_hann",
                        "phasecorr_weight", "phasecorr_features", "phasecorr_correlate")}

# the improved mode (hf_keyframe.h): the tracker and its levelling
UNITS += ("hf_keyframe", "hf_level")
ALLOWED |= {"hf_warp_cubic", "hf_texture_select", "hf_camera_distort", "hf_level_rotation", "hf_level_tilt_matrix",
            "hf_level_tilt_from_up", "hf_level_mul", "hf_level_point", "hf_level_unlevel_point",
            "hf_level_similarity_apply", "hf_level_fit_similarity", "hf_level_robust_fit", "hf_visual_frame_gate",
            "hf_phasecorr_correlate_into"}


def assert_pure_and_heap_free(obj):
    """tests/support/purity.py's float check (any host architecture, and the M4F), with calls limited to ALLOWED."""
    assert_float_object(obj, allowed=ALLOWED - HEAP)


# headers included by their .c only
FAST_PATHS = ("simd/hf_fft_m4.h", "simd/hf_fft_vec.h", "simd/hf_phasecorr_m4.h", "simd/hf_phasecorr_vec.h")
VISUAL = FIRMWARE / "visual"


def test_sources_have_no_double_literal():
    for name in [f"{unit}{ext}" for unit in UNITS for ext in (".c", ".h")] + list(FAST_PATHS):
        text = (VISUAL / name).read_text()
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
        bare = re.findall(r"(?<![\w.])(\d+\.\d*(?:e[+-]?\d+)?|\.\d+(?:e[+-]?\d+)?)(?![\w.])", code)
        assert bare == [], (name, bare)


X86 = platform.machine().lower() in ("x86_64", "amd64")


@pytest.mark.parametrize("opt", ["-O0", "-O2", "-Os"] + (["-O3 -mavx2"] if X86 else []))  # compiled, not run
def test_host_objects_are_float_pure(tmp_path, opt):
    for unit in UNITS:
        obj = tmp_path / f"{unit}.o"
        r = subprocess.run(["gcc", "-std=c99", *STRICT_CFLAGS, "-ffp-contract=off", *opt.split(), *VISUAL_INCLUDES,
                            "-c", str(VISUAL / f"{unit}.c"), "-o", str(obj)], capture_output=True, text=True)
        assert r.returncode == 0 and r.stderr == "", r.stderr
        assert_pure_and_heap_free(obj)


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="no arm-none-eabi-gcc")
def test_cortex_m4f_objects_are_float_pure_without_globals(tmp_path):
    work = tmp_path / "firmware_c"
    copy_firmware(work)
    r = subprocess.run(["make", "-C", str(work), "build/arm/libhoverfuse.a"], capture_output=True, text=True)
    assert r.returncode == 0 and "warning" not in r.stderr.lower(), r.stderr
    objs = [work / "build" / "arm" / f"{u}.o" for u in UNITS]
    for obj in objs:
        assert_pure_and_heap_free(obj)
    out = subprocess.run(["arm-none-eabi-size", *map(str, objs)], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines()[1:]:
        _, data, bss = (int(x) for x in line.split()[:3])
        assert data == 0 and bss == 0, line
# the compact-phasor path of the visual yaw and the FFT's staged entry (the M4F budget's)
ALLOWED |= {f"hf_{n}" for n in ("phasecorr_phasors", "fft_rfft2_packed_r2", "fft_rows_r2", "fft_rfft2_packed_brev",
                                 "fft_irfft2_spread", "phasecorr_phasors_correlate", "fft_phasor_bytes")}
