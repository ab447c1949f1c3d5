"""The host FFT's vector butterflies give the portable C's bits (HF_FFT_PORTABLE), signs of zero included: on
patches whose sums cancel exactly (repeated integer values, zeros), where -(a - b) and b - a differ."""
import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import CFft, build


def patches(n):
    rng = np.random.default_rng(12)
    yield np.zeros((n, n), np.float32)
    minus_zero = rng.integers(0, 2, (n, n)) == 1
    yield np.where(minus_zero, np.float32(-0.0), np.float32(0.0))  # signed zeros (the old vectors' -0 showed here)
    yield np.where(minus_zero, np.float32(-0.0), rng.integers(-1, 2, (n, n)).astype(np.float32))
    yield np.ones((n, n), np.float32)
    yield rng.integers(0, 2, (n, n)).astype(np.float32)          # exact ties everywhere
    yield np.tile(rng.integers(-2, 3, (1, n)), (n, 1)).astype(np.float32)  # equal rows
    yield rng.standard_normal((n, n)).astype(np.float32)


@pytest.mark.parametrize("log2n", [5, 6, 7])
def test_vector_fft_bits_equal_portable_c(log2n):
    fast, portable = CFft(log2n), CFft(log2n, build(("-DHF_FFT_PORTABLE",)))
    for a in patches(1 << log2n):
        f, p = fast.rfft2(a), portable.rfft2(a)
        assert f.view(np.uint32).tobytes() == p.view(np.uint32).tobytes()
        assert fast.irfft2(f).view(np.uint32).tobytes() == portable.irfft2(p).view(np.uint32).tobytes()
