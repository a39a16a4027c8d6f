"""The plane kernel's launch index, split into a pixel by multiplications with magic numbers."""

import numpy as np
import pytest


def test_index_split_by_multiplication_is_exact():
    """The plane kernel splits its launch index by multiplying with precomputed magic numbers
    (fogvol.render.divisor, udiv): against Python's integer division, for divisors of every size
    and the dividends where a rounding error would show first (next to multiples, and 2^31 - 1)."""
    import warp as wp

    from fogvol.render import divisor, udiv

    @wp.kernel
    def split(n: wp.array(dtype=int), m: wp.int64, s: int, out: wp.array(dtype=int)):
        i = wp.tid()
        out[i] = udiv(n[i], m, s)

    rng = np.random.default_rng(7)
    ds = list(range(1, 70)) + [127, 128, 129, 184, 640, 1080, 1920, 4097, 65535, 65536, 1_000_003, 2**30 + 1,
                                2**31 - 1]
    for d in ds:
        q = np.unique(np.concatenate([np.arange(0, 40), rng.integers(0, (2**31 - 1) // d, 200)]))
        n = np.concatenate([q * d - 1, q * d, q * d + d - 1, [2**31 - 1, 2**31 - 2]])
        n = n[(n >= 0) & (n < 2**31)].astype(np.int64)
        m, s = divisor(d)
        assert m < 2**33
        out = wp.empty(len(n), dtype=int)
        wp.launch(split, dim=len(n), inputs=[wp.array(n.astype(np.int32), dtype=int), wp.int64(m), s, out])
        assert np.array_equal(out.numpy(), n // d), d
    with pytest.raises(ValueError):
        divisor(0)
