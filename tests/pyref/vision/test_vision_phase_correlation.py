"""Phase correlation (Eqs. 9-13): sign conventions, integer and sub-pixel accuracy, peak strength."""
import cv2
import numpy as np
import pytest

from hoverfuse.pyref.vision.phase_correlation import (correlation_surface, hann_window, peak_ratio,
                                               phase_correlate, phase_correlate_many, rfft2, spectrum,
                                               whiten)
from hoverfuse.pyref.sim.render import load_texture

N = 64


@pytest.fixture(scope="module")
def gravel():
    return load_texture("gravel")


def fourier_shift(img, d):
    """img moved by d = (dx, dy): content at x goes to x + d (exact, band-limited, circular)."""
    F = np.fft.fft2(img)
    ky, kx = np.fft.fftfreq(img.shape[0])[:, None], np.fft.fftfreq(img.shape[1])[None, :]
    return np.real(np.fft.ifft2(F * np.exp(-2j * np.pi * (kx * d[0] + ky * d[1]))))


def patches(img, cur, x0=200, y0=180):
    return img[y0:y0 + N, x0:x0 + N], cur[y0:y0 + N, x0:x0 + N]


# ------------------------------------------------------------------------------------ conventions
def test_sign_conventions_numpy_opencv_and_ours(gravel):
    d = (5, -3)  # (dx, dy)
    prev = gravel[100:100 + N, 100:100 + N].astype(np.float64)
    cur = np.roll(prev, shift=(d[1], d[0]), axis=(0, 1))  # content at x in prev is at x + d in cur
    F, G = np.fft.fft2(prev), np.fft.fft2(cur)

    def peak(R):
        r = np.real(np.fft.ifft2(R / np.abs(R)))
        iy, ix = np.unravel_index(r.argmax(), r.shape)
        return (ix if ix < N // 2 else ix - N, iy if iy < N // 2 else iy - N)

    assert peak(F * np.conj(G)) == (-d[0], -d[1])        # numpy F G*: peak at -d
    assert peak(G * np.conj(F)) == d                      # G F*: peak at +d
    (cdx, cdy), _ = cv2.phaseCorrelate(prev, cur)         # OpenCV: +d
    assert abs(cdx - d[0]) < 0.05 and abs(cdy - d[1]) < 0.05
    dx, dy, strength = phase_correlate(spectrum(prev), spectrum(cur))  # ours: +d
    assert abs(dx - d[0]) < 0.05 and abs(dy - d[1]) < 0.05
    # non-circular (a real camera): cut the moved patch from a moved image
    big = gravel.astype(np.float64)
    moved = np.roll(big, shift=(d[1], d[0]), axis=(0, 1))
    a, b = patches(big, moved)
    (cdx, cdy), _ = cv2.phaseCorrelate(a, b, hann_window(N).astype(np.float64))
    dx, dy, _ = phase_correlate(spectrum(a), spectrum(b))
    assert np.sign(cdx) == np.sign(dx) == np.sign(d[0]) and np.sign(cdy) == np.sign(dy) == np.sign(d[1])


def test_rfft2_matches_numpy():
    x = np.random.default_rng(1).random((3, 2, N, N)).astype(np.float32)
    F = rfft2(x)
    assert F.shape == (3, 2, N, N // 2 + 1) and F.dtype == np.complex64
    np.testing.assert_allclose(F, np.fft.rfft2(x), atol=2e-3)


# --------------------------------------------------------------------------------------- accuracy
@pytest.mark.parametrize("d", [(0, 0), (1, 0), (-7, 4), (13, -11), (-20, -18), (25, 3)])
def test_integer_shifts_are_exact(gravel, d):
    a, b = patches(gravel, np.roll(gravel, shift=(d[1], d[0]), axis=(0, 1)))
    for lowpass in (None, 1 / 6):
        dx, dy, _ = phase_correlate(spectrum(a), spectrum(b), subpixel=False, lowpass=lowpass)
        assert (dx, dy) == d


def test_subpixel_shifts_of_a_textured_patch(gravel):
    rng = np.random.default_rng(2)
    err_default, err_paper = [], []
    for _ in range(30):
        d = rng.uniform(-1.5, 1.5, 2)
        x0, y0 = rng.integers(64, 384, 2)
        a, b = patches(gravel, fourier_shift(gravel, d), x0, y0)
        Fa, Fb = spectrum(a), spectrum(b)
        dx, dy, _ = phase_correlate(Fa, Fb)  # default: Gaussian-weighted, log-parabola fit
        err_default.append(np.hypot(dx - d[0], dy - d[1]))
        dx, dy, _ = phase_correlate(Fa, Fb, method="foroosh", lowpass=None)  # unweighted Eq. 11
        err_paper.append(np.hypot(dx - d[0], dy - d[1]))
    assert max(err_default) < 0.03 and max(err_paper) < 0.03
    # integer peaks only (paper-literal) are up to half a pixel off
    dx, dy, _ = phase_correlate(Fa, Fb, subpixel=False)
    assert dx == round(dx) and np.hypot(dx - d[0], dy - d[1]) <= 0.75


def test_subpixel_shifts_by_interpolation(gravel):
    """A camera-like (smooth, interpolated) shift: the spectral weight matters here."""
    smooth = cv2.GaussianBlur(gravel, (0, 0), 1.0)
    rng = np.random.default_rng(3)
    err_default, err_unweighted = [], []
    for _ in range(30):
        d = rng.uniform(-1.5, 1.5, 2)
        moved = cv2.warpAffine(smooth, np.float32([[1, 0, d[0]], [0, 1, d[1]]]), smooth.shape[::-1],
                               flags=cv2.INTER_CUBIC)
        x0, y0 = rng.integers(64, 384, 2)
        a, b = patches(smooth, moved, x0, y0)
        dx, dy, _ = phase_correlate(spectrum(a), spectrum(b))
        err_default.append(np.hypot(dx - d[0], dy - d[1]))
        dx, dy, _ = phase_correlate(spectrum(a), spectrum(b), method="foroosh", lowpass=None)
        err_unweighted.append(np.hypot(dx - d[0], dy - d[1]))
    assert max(err_default) < 0.05
    assert np.sqrt(np.mean(np.square(err_default))) < 0.5 * np.sqrt(np.mean(np.square(err_unweighted)))


def test_subpixel_method_ranking_documents_the_choice(gravel):
    """Unweighted spectrum, exact shifts: sinc-ratio beats the centroids and the parabola."""
    rng = np.random.default_rng(4)
    errs = {m: [] for m in ("foroosh", "centroid3", "centroid5", "parabola")}
    for _ in range(20):
        d = rng.uniform(-0.5, 0.5, 2)
        x0, y0 = rng.integers(64, 384, 2)
        Fa, Fb = (spectrum(p) for p in patches(gravel, fourier_shift(gravel, d), x0, y0))
        for m in errs:
            dx, dy, _ = phase_correlate(Fa, Fb, method=m, lowpass=None)
            errs[m].append(np.hypot(dx - d[0], dy - d[1]))
    rms = {m: np.sqrt(np.mean(np.square(e))) for m, e in errs.items()}
    assert rms["foroosh"] < 0.01
    assert rms["foroosh"] < rms["centroid3"] < rms["parabola"] < rms["centroid5"]
    with pytest.raises(ValueError, match="unknown sub-pixel method"):
        phase_correlate(Fa, Fb, method="nope")


# ---------------------------------------------------------------------------------- peak strength
def test_peak_strength_scale(gravel):
    a = gravel[0:N, 0:N]
    flat = np.ones((N, N))
    # an exact circular shift, no window: Eq. 12 is a pure phase ramp and the peak is 1
    _, _, p = phase_correlate(spectrum(a, window=flat), spectrum(np.roll(a, (3, -2), (0, 1)), window=flat),
                              lowpass=None)
    assert p == pytest.approx(1.0, abs=1e-3)
    _, _, p = phase_correlate(spectrum(a, window=flat), spectrum(np.roll(a, (3, -2), (0, 1)), window=flat))
    # the weight is normalized to keep that, less the DC bin the mean removal empties (W(0) / sum W)
    assert p == pytest.approx(1.0, abs=2e-3)
    # a real (windowed, non-circular) shift still peaks high; unrelated patches do not
    x, y = patches(gravel, fourier_shift(gravel, (2.0, 1.0)))
    _, _, p_shift = phase_correlate(spectrum(x), spectrum(y))
    rng = np.random.default_rng(5)
    noise = [phase_correlate(spectrum(rng.normal(size=(N, N))), spectrum(rng.normal(size=(N, N))))[2]
             for _ in range(50)]
    assert p_shift > 0.7 and max(noise) < 0.25 and np.median(noise) < 0.15
    # a flat patch has no spectrum: zero peak, no NaN
    dx, dy, p = phase_correlate(spectrum(np.full((N, N), 7.0)), spectrum(a))
    assert p == 0.0 and np.isfinite(dx) and np.isfinite(dy)


def test_peak_ratio_flags_ambiguous_patches(gravel):
    rng = np.random.default_rng(6)
    a, b = patches(gravel, fourier_shift(gravel, (3.3, -1.2)))
    tile = np.tile(rng.normal(size=(16, 16)), (4, 4))  # a repeating pattern: every period matches
    flat = np.ones((N, N))
    pairs = [(spectrum(a), spectrum(b)),
             (spectrum(tile, flat), spectrum(np.roll(tile, 3, axis=1), flat)),
             (spectrum(rng.normal(size=(N, N))), spectrum(rng.normal(size=(N, N))))]
    _, _, ratio = phase_correlate_many(np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs]),
                                       with_ratio=True)
    assert ratio[0] > 3.0 and ratio[1] < 1.05 and ratio[2] < 1.3
    r = np.zeros((1, 8, 8))
    r[0, 2, 2] = 1.0
    assert peak_ratio(r, np.array([2]), np.array([2])) == np.inf  # nothing else positive


# ------------------------------------------------------------------------ batch, whitened, errors
def test_batch_and_whitened_agree_with_single(gravel):
    rng = np.random.default_rng(7)
    shifts = rng.uniform(-1.2, 1.2, (5, 2))
    prev, cur = [], []
    for k, d in enumerate(shifts):
        a, b = patches(gravel, fourier_shift(gravel, d), 64 + 60 * k, 100)
        prev.append(spectrum(a))
        cur.append(spectrum(b))
    prev, cur = np.stack(prev), np.stack(cur)
    d_many, p_many = phase_correlate_many(prev, cur)
    for k in range(5):
        dx, dy, p = phase_correlate(prev[k], cur[k])
        assert (dx, dy, p) == pytest.approx((d_many[k, 0], d_many[k, 1], p_many[k]), abs=1e-9)
    np.testing.assert_allclose(d_many, shifts, atol=0.03)
    # pre-whitened spectra (a tracker's cache) give the same answer
    d_w, p_w = phase_correlate_many(whiten(prev, 1 / 6), whiten(cur, 1 / 6), whitened=True)
    np.testing.assert_allclose(d_w, d_many, atol=1e-6)
    np.testing.assert_allclose(correlation_surface(whiten(prev), whiten(cur), whitened=True),
                               correlation_surface(prev, cur), atol=1e-6)


def test_input_validation():
    with pytest.raises(ValueError, match="2\\^n"):
        spectrum(np.zeros((48, 48)))
    with pytest.raises(ValueError, match="2\\^n"):
        spectrum(np.zeros((64, 32)))
    with pytest.raises(ValueError, match="differ"):
        phase_correlate_many(np.zeros((2, 64, 33), complex), np.zeros((3, 64, 33), complex))
    with pytest.raises(ValueError, match="lowpass"):
        phase_correlate(spectrum(np.eye(64)), spectrum(np.eye(64)), lowpass=-1.0)
