"""The C visual module's real 2-D FFT (firmware_c/visual/hf_fft.c) against numpy.fft, every supported size."""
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


def bit_reversal(n):
    bits = n.bit_length() - 1
    return np.array([int(format(k, f"0{bits}b")[::-1], 2) for k in range(n)])


def call(f, name, *arrays, extra=()):
    import ctypes
    getattr(f.lib, name)(f._f, *(a.ctypes.data_as(ctypes.c_void_p) for a in arrays), *extra)


@pytest.mark.parametrize("log2n", SIZES)
def test_phasor_path_transforms_match_numpy(ffts, log2n):
    """The visual yaw's own entries: hf_fft_rfft2_packed_brev (decimation-in-frequency columns) gives twice numpy's
    spectrum with its rows in bit-reversed order, and hf_fft_irfft2_spread takes such a spectrum (re and im
    swapped) to n^2 irfft2 in its spread layout."""
    f, rng = ffts[log2n], np.random.default_rng(20 + log2n)
    n, rev = f.n, bit_reversal(f.n)
    for name, x in inputs(n, rng).items():
        x32 = x.astype(np.float32)
        packed = np.empty(n * n // 2, np.complex64)
        out = np.empty((n, n // 2 + 1), np.complex64)
        call(f, "hf_fft_rfft2_pack", x32, packed)
        call(f, "hf_fft_rfft2_packed_brev", packed, out, extra=(0,))
        ref = np.fft.rfft2(x32.astype(np.float64))
        assert np.abs(out - 2 * ref[rev]).max() / np.abs(2 * ref).max() < TOL, name
        prepared = np.ascontiguousarray(ref[rev].astype(np.complex64))
        prepared = (prepared.imag + 1j * prepared.real).astype(np.complex64)  # re and im swapped
        scratch = np.empty(n * n // 2, np.complex64)
        call(f, "hf_fft_irfft2_spread", prepared, scratch)
        spread = scratch.view(np.float32)
        want = np.fft.irfft2(ref, s=(n, n)) * n * n
        y, xx = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        got = spread[2 * ((xx >> 1) * n + y) + 1 - (xx & 1)]  # HF_FFT_SPREAD(n, y, x)
        assert np.abs(got - want).max() / np.abs(want).max() < TOL, name
