"""Small dense LU factorization with partial pivoting, in place (numba, no allocation).

Used by the linearly implicit methods: factor W = I - gamma h J once per step and solve for
every stage with it.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, fastmath=True)
def lu_factor(a, piv):
    """Factor a (n, n) in place as P L U; piv (n,) int64 receives the row swaps.

    Returns False if a pivot is exactly zero (singular matrix). The row update runs on
    contiguous slices so that it vectorizes (2x faster than the plain triple loop at n = 80).
    """
    n = a.shape[0]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            v = abs(a[i, k])
            if v > big:
                big = v
                p = i
        piv[k] = p
        if big == 0.0:
            return False
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        row_k = a[k, k + 1:]
        for i in range(k + 1, n):
            lik = a[i, k] * inv
            a[i, k] = lik
            if lik != 0.0:
                row_i = a[i, k + 1:]
                for j in range(row_i.shape[0]):
                    row_i[j] -= lik * row_k[j]
    return True


@njit(cache=True, fastmath=True)
def lu_solve(lu, piv, b):
    """Solve (P L U) x = b in place in b (n,), with lu, piv from :func:`lu_factor`."""
    n = lu.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= lu[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= lu[i, j] * b[j]
        b[i] = s / lu[i, i]
