"""Dense LU factorization with partial pivoting (LAPACK dgetrf) and its solve, for numba.

Used by the linearly implicit methods: factor W = I - gamma h A once per step (or once per
several steps) and solve for every stage with it; BDF's block-Jacobi matrix factors one
block per filament with them (:func:`stokesfil.integrators.base.factor_iteration_matrix`).

The factorization is LAPACK's dgetrf, the one scipy ships in ``scipy.linalg.cython_lapack``,
reached through numba's own LAPACK binding (``numba_xxgetrf``, the entry numba's
``np.linalg`` uses): it is a named external symbol, so the functions calling it stay in
numba's on-disk cache (a ctypes or cffi function pointer would be baked into the compiled
code as an address and disable the cache for the whole driver). At n = 80 it is 2.6x faster
than the hand-written LU it replaces (reports/benchmarks.md, "LU").

LAPACK is column-major: a row-major (n, n) array ``a`` holding W is read as W^T, so dgetrf
returns W^T = P L U and W = U^T L^T P^T. The solve is then a forward sweep with the lower
triangle of ``a`` (U^T, diagonal included), a backward sweep with its strict upper triangle
(L^T, unit diagonal) and the row interchanges applied in reverse order; every sweep runs
along contiguous rows. This is LAPACK's dgetrs with trans = 'T'.

Floating-point policy: only value-safe fastmath flags (contraction, reassociation,
reciprocal, signed zeros), never ``nnan``/``ninf``, so a NaN or Inf in W is seen and
reported (``lu_factor`` returns False) instead of being optimized away.
"""

from __future__ import annotations

import numpy as np
from numba import config, njit, types
from numba.np.linalg import _LAPACK, F_INT_nptype

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below
from ..blas import load_cython_linalg

#: numba fastmath flags that keep NaN and Inf semantics
SAFE_FASTMATH = {"contract", "arcp", "reassoc", "nsz"}
#: dtype of the pivot array (LAPACK's integer width)
PIVOT_DTYPE = F_INT_nptype

_KIND_DOUBLE = 100  # ord("d"): the LAPACK kind letter of float64
if config.DISABLE_JIT:
    def _getrf(a, piv):
        """dgetrf of a (n, n) in place, pivots to piv; LAPACK's info. Through scipy when
        nothing is compiled (NUMBA_DISABLE_JIT): numba's binding is callable only from
        compiled code."""
        from scipy.linalg import lapack  # only uncompiled: compiled code calls LAPACK itself

        lu, p, info = lapack.dgetrf(a.T)  # a.T: the column-major view LAPACK reads
        a.T[:] = lu
        piv[:] = p + 1  # LAPACK's 1-based pivots
        return info
else:
    load_cython_linalg()
    _dgetrf = _LAPACK().numba_xxgetrf(types.float64)

    @njit(cache=True)
    def _getrf(a, piv):
        """dgetrf of a (n, n) in place, pivots to piv; LAPACK's info."""
        n = a.shape[0]
        return _dgetrf(_KIND_DOUBLE, n, n, a.ctypes, n, piv.ctypes)


@njit(cache=True, fastmath=SAFE_FASTMATH)
def lu_factor(a, piv):
    """Factor a (n, n), C-contiguous, in place; piv (n,) of PIVOT_DTYPE receives the pivots.

    Returns False if the matrix is singular (an exactly zero pivot) or the factors are not
    finite (a NaN or Inf in a); the contents of a are then unusable.
    """
    n = a.shape[0]
    if _getrf(a, piv) != 0:
        return False
    # x * 0.0 is 0.0 for every finite x and NaN for NaN and +-Inf (no nnan/ninf flags here)
    probe = 0.0
    for i in range(n):
        row = a[i]
        for j in range(n):
            probe += row[j] * 0.0
    return probe == 0.0


@njit(cache=True, fastmath=SAFE_FASTMATH)
def lu_solve(lu, piv, b):
    """Solve W x = b in place in b (n,), with lu, piv from :func:`lu_factor` of W."""
    n = lu.shape[0]
    # U^T z = b: U^T is the lower triangle of lu, diagonal included
    for i in range(n):
        row = lu[i]
        s = b[i]
        for j in range(i):
            s -= row[j] * b[j]
        b[i] = s / row[i]
    # L^T w = z: L^T is the strict upper triangle of lu, unit diagonal
    for i in range(n - 1, -1, -1):
        row = lu[i]
        s = b[i]
        for j in range(i + 1, n):
            s -= row[j] * b[j]
        b[i] = s
    # x = P w: LAPACK's 1-based interchanges, last first
    for k in range(n - 1, -1, -1):
        p = piv[k] - 1
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp


def solve(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """x with matrix x = rhs (numpy convenience over :func:`lu_factor` / :func:`lu_solve`).

    matrix (n, n), rhs (n,); raises ValueError when the matrix is singular or not finite.
    """
    lu = np.array(matrix, dtype=float, order="C")
    x = np.array(rhs, dtype=float)
    piv = np.zeros(lu.shape[0], dtype=PIVOT_DTYPE)
    if not lu_factor(lu, piv):
        raise ValueError("matrix is singular or has non-finite entries")
    lu_solve(lu, piv, x)
    return x
