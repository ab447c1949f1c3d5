"""Bicubic affine re-sampling: pyref/vision/resample.py's warp_cubic (numpy) against the C
(firmware_c/visual/hf_warp.c): the same Q20 coordinates, Q14 weight table and integers, so the same values; against
cv2.warpAffine INTER_CUBIC within OpenCV's 1/32 px coordinate quantization, and exactly the shifted pixels on
integer translations.
"""
import ctypes
import re

import cv2
import numpy as np
import pytest

from hoverfuse.firmware_c import manifest
from hoverfuse.firmware_c.prims_binding import HERE, library, warp_cubic as c_warp
from hoverfuse.pyref.app.estimators import make_visual
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation.metrics import interpolate_groundtruth
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision import keyframe
from hoverfuse.pyref.vision.resample import FRAC_BITS, WEIGHT_BITS, cubic_weights, warp_cubic, weight_table
from support.sanitized import run_sanitized

P = 32


def random_affine(rng, shape, P):
    """A rotation/scale/shear about a point well inside the image, so the 4x4 footprint stays inside."""
    h, w = shape
    ang, s = rng.uniform(-np.pi, np.pi), rng.uniform(0.8, 1.25)
    J = s * np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]]) + rng.normal(0, 0.05, (2, 2))
    centre = rng.uniform([P + 4, P + 4], [w - P - 4, h - P - 4])
    o = -np.array([(P - 1) / 2.0, (P - 1) / 2.0])
    return np.column_stack([J, J @ o + centre])


def test_weights_are_opencvs_kernel_and_sum_to_one():
    f = np.linspace(0.0, 0.999, 50)
    w = cubic_weights(f)
    a = -0.75
    def keys(t):
        t = np.abs(t)
        return np.where(t < 1, (a + 2) * t ** 3 - (a + 3) * t ** 2 + 1,
                        np.where(t < 2, a * t ** 3 - 5 * a * t ** 2 + 8 * a * t - 4 * a, 0.0))
    expected = np.stack([keys(f + 1), keys(f), keys(1 - f), keys(2 - f)], axis=1)
    assert np.abs(w - expected).max() < 1e-12
    assert np.abs(w.sum(axis=1) - 1).max() < 1e-15


def test_weight_table_is_the_kernel_rounded_to_q14_and_each_row_sums_to_2_14():
    """The table against cubic_weights at f = i / 4096: rounding is at most half a unit, and the row's rounding
    error put into its largest weight at most 2 units more (4 roundings of half a unit each)."""
    t = weight_table()
    exact = cubic_weights(np.arange(1 << FRAC_BITS) / (1 << FRAC_BITS)) * (1 << WEIGHT_BITS)
    assert t.shape == (1 << FRAC_BITS, 4) and np.all(t.sum(axis=1) == 1 << WEIGHT_BITS)
    assert np.abs(t - exact).max() <= 2.5
    assert np.array_equal(t[0], [0, 1 << WEIGHT_BITS, 0, 0])  # integer coordinates: the pixel itself


def test_the_c_table_is_pyrefs():
    """hf_warp.c's HF_WARP_W literal, row by row in its (w0, w2, w1, w3) order, against weight_table()."""
    src = (HERE / "visual" / "hf_warp.c").read_text()
    body = src[src.index("HF_WARP_W[1 << FRAC_BITS][4] = {"):]
    body = body[body.index("=") + 1:body.index("};")]
    rows = np.array([[int(v) for v in r.split(",")] for r in re.findall(r"\{([^{}]*)\}", body)])
    assert np.array_equal(rows[:, [0, 2, 1, 3]], weight_table())


def assert_same(out, img, A, size=P):
    """The C's window equals pyref's value for value: the same Q20 map, table and integers (the C's float32
    output holds the multiples of 2^-14 grey exactly)."""
    assert np.array_equal(out, warp_cubic(img, np.asarray(A, dtype=np.float64), size))


@pytest.mark.parametrize("seed", range(4))
def test_c_equals_pyref_on_random_images_and_maps(seed):
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 256, (120, 160), dtype=np.uint8)
    for _ in range(5):
        A = random_affine(rng, img.shape, P).astype(np.float32)  # the map both see
        assert_same(c_warp(img, A, P), img, A)


def test_c_reads_a_strided_view_and_replicates_out_of_range_taps():
    rng = np.random.default_rng(7)
    big = rng.integers(0, 256, (60, 90), dtype=np.uint8)
    view = big[5:45, 7:67]  # stride 90, width 60
    A = np.array([[1.3, 0.2, -20.0], [-0.1, 0.9, -15.0]], np.float32)  # partly far outside the image
    assert_same(c_warp(view, A, P), view, A)
    # far outside every tap is the corner pixel: the value is that pixel
    far = warp_cubic(view, [[0.0, 0.0, -50.0], [0.0, 0.0, -50.0]], 4)
    assert np.all(far == view[0, 0])
    nan = c_warp(view, [[np.nan, 0.0, 0.0], [0.0, np.nan, 0.0]], 4)
    assert np.allclose(nan, view[0, 0], atol=1e-4)
    assert np.allclose(warp_cubic(view, [[np.nan, 0, 0], [0, np.nan, 0]], 4), view[0, 0])


def test_integer_translations_are_exactly_the_shifted_pixels():
    rng = np.random.default_rng(11)
    img = rng.integers(0, 256, (80, 100), dtype=np.uint8)
    for tx, ty in [(0, 0), (3, 7), (40, 30), (66, 46)]:
        A = np.array([[1.0, 0.0, tx], [0.0, 1.0, ty]])
        expected = img[ty:ty + P, tx:tx + P].astype(np.float64)
        assert np.array_equal(warp_cubic(img, A, P), expected)
        assert np.array_equal(c_warp(img, A, P), expected.astype(np.float32))


@pytest.mark.parametrize("seed", range(3))
def test_pyref_equals_opencv_within_its_coordinate_quantization(seed):
    """OpenCV 4 rounds each coordinate to 1/32 px: at most 1/64 px in x and in y. The error is then bounded by
    the interpolant's slope times that offset; a smoothed image keeps the slope moderate, and the bound is
    checked per pixel (with the slope from central differences of the exact interpolant). OpenCV 5's float
    path (5.1 here) evaluates exact float coordinates and lands within ~1e-4 grey; the bound holds for both."""
    rng = np.random.default_rng(100 + seed)
    img = cv2.GaussianBlur(rng.uniform(0, 255, (120, 160)).astype(np.float32), (0, 0), 2.0)
    for _ in range(4):
        A = random_affine(rng, img.shape, P)
        ref = warp_cubic(img, A, P)
        cv = cv2.warpAffine(img, A, (P, P), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP)
        h = 1.0 / 64
        dx = (warp_cubic(img, A + [[0, 0, h], [0, 0, 0]], P) - warp_cubic(img, A - [[0, 0, h], [0, 0, 0]], P)) / 2
        dy = (warp_cubic(img, A + [[0, 0, 0], [0, 0, h]], P) - warp_cubic(img, A - [[0, 0, 0], [0, 0, h]], P)) / 2
        bound = 1.2 * (np.abs(dx) + np.abs(dy)) + 1e-3
        err = np.abs(cv - ref)
        assert np.all(err <= bound), (err - bound).max()


def test_hostile_arguments_return_an_error_and_leave_out_untouched():
    lib = library()
    img = np.zeros((10, 10), np.uint8)
    A = np.array([1, 0, 0, 0, 1, 0], np.float32)
    out = np.full(16, 7.0, np.float32)
    vp = lambda a: a.ctypes.data_as(ctypes.c_void_p)  # noqa: E731
    for args in [(None, 10, 10, 10, vp(A), 4, vp(out)), (vp(img), 0, 10, 10, vp(A), 4, vp(out)),
                 (vp(img), 10, -1, 10, vp(A), 4, vp(out)), (vp(img), 10, 10, 9, vp(A), 4, vp(out)),
                 (vp(img), 10, 10, 10, None, 4, vp(out)), (vp(img), 10, 10, 10, vp(A), 0, vp(out)),
                 (vp(img), 10, 10, 10, vp(A), 4, None)]:
        assert lib.hf_warp_cubic(*args) == -1
    assert np.all(out == 7.0)


SANITIZER_DRIVER = r"""
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "hf_warp.h"
int main(void) {
    static const int sizes[][2] = {{752, 480}, {7, 5}, {1, 1}, {2, 40}};
    const float inf = 1.0f / 0.0f, nan = inf - inf;
    const float maps[][6] = {{1, 0, 0, 0, 1, 0}, {1.3f, 0.2f, -20, -0.1f, 0.9f, -15}, {0, 0, 1e30f, 0, 0, -1e30f},
                             {nan, 0, 0, 0, nan, 0}, {inf, 1, 0, -inf, 1, 0}, {0.5f, 0.5f, 3.7f, -0.5f, 0.5f, 2.2f},
                             {-3, 0, 2e9f, 0, -3, -2e9f}};
    float out[64 * 64], sum = 0;
    int s, m, k;
    for (s = 0; s < 4; ++s) {
        const int w = sizes[s][0], h = sizes[s][1];
        unsigned char *img = malloc((size_t)(w * h));  /* exact size: ASan sees any overread */
        for (k = 0; k < w * h; ++k) img[k] = (unsigned char)(k * 37);
        for (m = 0; m < 7; ++m) {
            if (hf_warp_cubic(img, w, h, w, maps[m], 64, out) != 0) return 2;
            for (k = 0; k < 64 * 64; ++k) sum += out[k] == out[k] ? out[k] : 0.0f;
        }
        free(img);
    }
    printf("%g\n", (double)sum);
    return 0;
}
"""


def test_sanitizers_clean_on_hostile_maps_and_tiny_images(tmp_path):
    (tmp_path / "drv.c").write_text(SANITIZER_DRIVER)
    out = run_sanitized([tmp_path / "drv.c", HERE / "visual" / "hf_warp.c"], tmp_path / "drv",
                        manifest.include_flags("visual"), timeout=120)
    assert float(out) > 0


def test_c_inside_and_clamped_paths_give_the_same_bits():
    """The C skips the clamps when the map's corners keep every tap inside; a larger window over the same
    map (whose far corner leaves the image, so it takes the clamped path) starts with the same pixels."""
    rng = np.random.default_rng(21)
    img = rng.integers(0, 256, (100, 120), dtype=np.uint8)
    A = np.array([[0.98, -0.2, 30.4], [0.2, 0.98, 12.6]], np.float32)
    inside = c_warp(img, A, 40)             # corners within [2, size - 4]
    clamped = c_warp(img, A, 90)            # its far corner leaves the image
    assert np.array_equal(clamped[:40, :40], inside)
    assert_same(inside, img, A, 40)


def test_c_equals_pyref_on_the_trackers_own_maps(tmp_path, monkeypatch):
    """The maps the improved mode builds on a simulated spin (rotation, scale, sub-pixel shifts), recorded
    from keyframe.py's calls, re-sampled by the C: pyref's windows, value for value."""
    seq = simulate(tmp_path / "spin", duration=0.3, seed=4, scenario="spin")
    cam = asl.read_camera(seq / "mav0" / "cam0")
    gt = asl.read_sequence(seq).groundtruth
    q, _ = interpolate_groundtruth(gt.t_ns, gt.q, cam.t_ns)
    calls = []
    def recording(img, A, P):
        calls.append((np.asarray(img).copy(), np.asarray(A, np.float32), P))
        return warp_cubic(img, A, P)
    monkeypatch.setattr(keyframe, "warp_cubic", recording)
    vy = make_visual(cam.camera, "improved", backend="python")
    frames = [asl.load_frame(cam, i) for i in range(len(cam.files))]
    for i, f in enumerate(frames):
        vy.process(f, attitude=q[i])
    assert len(calls) >= 9 * (len(frames) - 1)
    for img, A, P in calls[::3]:
        u8 = img.astype(np.uint8)
        assert np.array_equal(u8, img)  # 8-bit frames: the C sees the same pixels
        assert_same(c_warp(u8, A, P), u8, A, P)
