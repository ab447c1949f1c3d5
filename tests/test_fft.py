"""The C visual module's real 2-D FFT (firmware_c/hf_fft.c) against numpy.fft, every supported size."""
import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import CFft

SIZES = (5, 6, 7)  # 32, 64, 128
TOL = 1e-6         # relative to the largest bin / sample: a few float roundings per stage


def inputs(n, rng):
    impulse = np.zeros((n, n))
    impulse[3, n - 5] = 1.0
    return {"random": rng.uniform(-128, 128, (n, n)), "constant": np.full((n, n), 77.0), "impulse": impulse,
            "bytes": rng.integers(0, 256, (n, n)).astype(float)}


@pytest.fixture(scope="module")
def ffts():
    return {L: CFft(L) for L in SIZES}


@pytest.mark.parametrize("log2n", SIZES)
def test_forward_matches_numpy(ffts, log2n):
    f, rng = ffts[log2n], np.random.default_rng(log2n)
    for name, x in inputs(f.n, rng).items():
        x32 = x.astype(np.float32)
        ref = np.fft.rfft2(x32.astype(np.float64))
        got = f.rfft2(x32)
        assert got.shape == (f.n, f.n // 2 + 1)
        err = np.abs(got - ref).max() / np.abs(ref).max()
        assert err < TOL, (name, err)


@pytest.mark.parametrize("log2n", SIZES)
def test_inverse_matches_numpy(ffts, log2n):
    f, rng = ffts[log2n], np.random.default_rng(10 + log2n)
    n = f.n
    for name, x in inputs(n, rng).items():
        spec = np.fft.rfft2(x).astype(np.complex64)
        ref = np.fft.irfft2(spec.astype(np.complex128), s=(n, n))
        assert np.abs(f.irfft2(spec) - ref).max() / np.abs(ref).max() < TOL, name
    # any half spectrum, not only a real array's: the imaginary parts numpy ignores are ignored
    spec = (rng.normal(size=(n, n // 2 + 1)) + 1j * rng.normal(size=(n, n // 2 + 1))).astype(np.complex64)
    ref = np.fft.irfft2(spec.astype(np.complex128), s=(n, n))
    assert np.abs(f.irfft2(spec) - ref).max() / np.abs(ref).max() < TOL
    # and a round trip
    x = rng.uniform(0, 255, (n, n)).astype(np.float32)
    assert np.abs(f.irfft2(f.rfft2(x)) - x).max() < 255 * TOL


@pytest.mark.parametrize("log2n", [0, 4, 8, -1])
def test_unsupported_sizes_are_rejected(log2n):
    with pytest.raises(ValueError):
        CFft(log2n)
