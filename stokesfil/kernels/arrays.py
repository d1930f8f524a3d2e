"""Compiled block copies shared by the models and the driver.

An array-to-array slice assignment (``out[a:b, c:d] = src``) makes numba compile a
shape-mismatch error path with string formatting for every such line, which cost about ten
seconds of the first run's compile time; these loops copy the same elements and compile in
a fraction of that (the caller's shapes are right by construction).
"""

from __future__ import annotations

from numba import njit

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below


@njit(cache=True)
def copy_block(dst, row0, col0, src):
    """dst[row0:row0 + p, col0:col0 + q] = src (p, q)."""
    for i in range(src.shape[0]):
        d = dst[row0 + i]
        s = src[i]
        for j in range(src.shape[1]):
            d[col0 + j] = s[j]


@njit(cache=True)
def copy_row(dst, row, src):
    """dst[row, :] = src (1D, length dst.shape[1])."""
    d = dst[row]
    for j in range(src.shape[0]):
        d[j] = src[j]
