"""hf_phasecorr.c's entry points, one at a time, against pyref/vision/phase_correlation.py on constructed
patches: the window, the spectral weight, the whitened spectrum and the correlation peak (offset, height,
ratio). A failure here points at the phase correlation alone, not at the whole visual yaw
(tests/c/visual/test_visual_c.py runs it end to end)."""
import ctypes

import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import CFft
from hoverfuse.pyref.vision import phase_correlation as pc

VP = ctypes.c_void_p
SIGMA = pc.DEFAULT_LOWPASS


class Peak(ctypes.Structure):  # HfPhasecorrPeak
    _fields_ = [("d", ctypes.c_float * 2), ("peak", ctypes.c_float), ("ratio", ctypes.c_float)]


@pytest.fixture(scope="module")
def fft():
    return CFft(6)  # 64 x 64, the visual yaw's default patch


def ptr(a):
    return a.ctypes.data_as(VP)


def window_and_weight(f):
    hann, g = np.empty(f.n, np.float32), np.empty(f.n, np.float32)
    f.lib.hf_phasecorr_hann(f.n, ptr(hann))
    f.lib.hf_phasecorr_weight(f.n, ctypes.c_float(SIGMA), ptr(g))
    return hann, g


def features(f, patch, hann, g):
    """hf_phasecorr_features of a uint8 patch: its whitened, weighted half spectrum over n."""
    img = np.ascontiguousarray(patch, np.uint8)
    work = np.empty(f.n * f.n, np.float32)
    out = np.empty((f.n, f.n // 2 + 1), np.complex64)
    f.lib.hf_phasecorr_features(f._f, ptr(img), f.n, ptr(hann), ptr(g), ptr(work), ptr(out))
    return out


def correlate(f, ref, cur, subpixel=1):
    """hf_phasecorr_correlate of two feature spectra (copies: the C overwrites ref)."""
    ref, cur = np.array(ref, np.complex64), np.array(cur, np.complex64)
    surface, peak = np.empty(f.n * f.n, np.float32), Peak()
    f.lib.hf_phasecorr_correlate(f._f, ptr(ref), ptr(cur), ptr(surface), subpixel, ctypes.byref(peak))
    return np.array(peak.d, float), float(peak.peak), float(peak.ratio)


def texture(rng, size):
    """A smooth random texture (blurred noise), in bytes: the kind of floor the visual yaw tracks."""
    import cv2
    noise = rng.uniform(0, 255, (size, size)).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), 2.0)
    smooth = (smooth - smooth.min()) / (smooth.max() - smooth.min()) * 255
    return smooth.astype(np.uint8)


def test_window_and_weight_equal_pyrefs(fft):
    """Hann: h h' is pyref's separable window; weight: the outer product g g' is the square root of pyref's spectral_weight."""
    hann, g = window_and_weight(fft)
    # the C's float cosine against numpy's double one rounded: measured 2.4e-7, a few float32 ulps at 1
    np.testing.assert_allclose(hann, np.hanning(fft.n).astype(np.float32), rtol=0, atol=1e-6)
    w = pc.spectral_weight(fft.n, SIGMA)
    outer = np.outer(g, g)[:, : fft.n // 2 + 1]
    np.testing.assert_allclose(outer, np.sqrt(w), rtol=2e-6, atol=0)  # float32 roundings of g: measured 3.5e-7


def test_features_are_pyrefs_whitened_spectrum_over_n(fft):
    """hf_phasecorr_features = whiten(spectrum(patch), lowpass) / n, bin for bin."""
    rng = np.random.default_rng(1)
    hann, g = window_and_weight(fft)
    patch = texture(rng, fft.n)
    want = pc.whiten(pc.spectrum(patch.astype(np.float32)), SIGMA) / fft.n
    got = features(fft, patch, hann, g)
    scale = np.abs(want).max()
    # whitening divides each bin by its magnitude, so the FFT's float roundings in the weakest bins grow:
    # measured 1.0e-4 to 4.9e-4 of the largest bin over seeds 0-4
    assert np.abs(got - want).max() <= 2e-3 * scale


@pytest.mark.parametrize("shift", [(3, -2), (-7, 5), (0, 0), (12, 9)])
def test_peak_of_a_shifted_patch_equals_pyrefs(fft, shift):
    """A patch and the same floor shifted by whole pixels: C and pyref give the same sub-pixel offset, peak
    height and peak ratio; the offset is the shift itself to the sub-pixel fit's error."""
    rng = np.random.default_rng(2)
    hann, g = window_and_weight(fft)
    n, (dx, dy) = fft.n, shift
    floor = texture(rng, 3 * n)
    prev = floor[n:2 * n, n:2 * n]
    cur = floor[n - dy:2 * n - dy, n - dx:2 * n - dx]  # content at x in prev is at x + d in cur
    d, peak, ratio = correlate(fft, features(fft, prev, hann, g), features(fft, cur, hann, g))
    F_prev, F_cur = pc.spectrum(prev.astype(np.float32)), pc.spectrum(cur.astype(np.float32))
    d_ref, peak_ref, ratio_ref = pc.phase_correlate_many(F_prev[None], F_cur[None], lowpass=SIGMA, with_ratio=True)
    # bounds 10x the largest gap measured over these shifts: offset 1.0e-6 px, height 1.6e-6, ratio 6.6e-5
    # (relative); a 10 % error in the sub-pixel fit moves the offset by 1e-2 px or more
    np.testing.assert_allclose(d, d_ref[0], rtol=0, atol=1e-5)
    assert abs(peak - peak_ref[0]) <= 2e-5 * peak_ref[0]
    assert abs(ratio - ratio_ref[0]) <= 7e-4 * ratio_ref[0]
    # the windowed, non-circular shift biases both toward zero: measured 0.20 px at (12, 9)
    np.testing.assert_allclose(d, [dx, dy], rtol=0, atol=0.25)


def test_integer_peak_without_subpixel(fft):
    """subpixel = 0 gives the integer peak, the shift itself."""
    rng = np.random.default_rng(3)
    hann, g = window_and_weight(fft)
    n = fft.n
    floor = texture(rng, 3 * n)
    prev, cur = floor[n:2 * n, n:2 * n], floor[n - 4:2 * n - 4, n + 6:2 * n + 6]
    d, _, _ = correlate(fft, features(fft, prev, hann, g), features(fft, cur, hann, g), subpixel=0)
    assert tuple(d) == (-6.0, 4.0)
