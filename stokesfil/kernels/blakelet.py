"""Regularized Stokeslet and regularized Blakelet (wall image system).

docs/model.md §4: the blob phi = 15 eps^4 / (8 pi (r^2 + eps^2)^{7/2}) and the
Ainley et al. (2008) image system for a no-slip plane z = 0, in the sign-corrected form of
Smith (2009). With mu = 1, the velocity at x due to a force f at y = (y1, y2, h) is
u_i(x) = S_ij(x, y) f_j, where 8 pi S_ij is

    [d_ij (r^2 + 2e^2) + r_i r_j] / re^3 - [d_ij (R^2 + 2e^2) + R_i R_j] / Re^3
    - 6 h^2 e^2 D_ij / Re^5 + 2 h^2 [D_ij / Re^3 - 3 R_i R_j D_jj / Re^5]
    + 2 h [d_i3 D_jj R_j (R^2 + 4e^2) / Re^5 - D_ij R_3 / Re^3 + d_j3 R_i / Re^3
           + 3 R_3 R_i R_j D_jj / Re^5]
    - (6 h e^2 / Re^5) (d_i3 R_j - d_ij R_3)

with r = x - y, R = x - (y1, y2, -h), re = sqrt(r^2 + e^2), Re = sqrt(R^2 + e^2) and
D = diag(1, 1, -1). The free-space regularized Stokeslet is the first bracket alone.

Two forms are compiled: the full 3x3 tensor (any geometry) and the planar x-z block, which is
exact when every source and target lies in the plane y = 0 (then the y row and column
decouple). Pair functions are scalar-argument numba kernels so that the mobility loops in
:mod:`stokesfil.kernels.mobility` inline them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below

INV_8PI = 1.0 / (8.0 * np.pi)
#: LLVM fast-math flags for the hot planar kernels: reassociation and contraction (about 1.7x
#: measured on the mobility product), but NaN and Inf keep their meaning so that divergence
#: is still detected downstream.
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


@njit(cache=True, inline="always")
def stokeslet_pair_3d(x1, x2, x3, y1, y2, y3, eps, out):
    """Free-space regularized Stokeslet S(x, y) (mu = 1) written into out, shape (3, 3)."""
    r1 = x1 - y1
    r2 = x2 - y2
    r3 = x3 - y3
    e2 = eps * eps
    rsq = r1 * r1 + r2 * r2 + r3 * r3
    re = np.sqrt(rsq + e2)
    inv3 = INV_8PI / (re * re * re)
    iso = (rsq + 2.0 * e2) * inv3
    r = (r1, r2, r3)
    for i in range(3):
        for j in range(3):
            out[i, j] = r[i] * r[j] * inv3
        out[i, i] += iso


@njit(cache=True, inline="always")
def blakelet_pair_3d(x1, x2, x3, y1, y2, y3, eps, out):
    """Regularized Blakelet S(x, y) (mu = 1, wall z = 0) written into out, shape (3, 3).

    Index form of docs/model.md §4; h = y3 is the source height.
    """
    h = y3
    r = (x1 - y1, x2 - y2, x3 - y3)
    R = (x1 - y1, x2 - y2, x3 + h)
    e2 = eps * eps
    rsq = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    Rsq = R[0] * R[0] + R[1] * R[1] + R[2] * R[2]
    re = np.sqrt(rsq + e2)
    Re = np.sqrt(Rsq + e2)
    ir3 = 1.0 / (re * re * re)
    iR3 = 1.0 / (Re * Re * Re)
    iR5 = iR3 / (Re * Re)
    D = (1.0, 1.0, -1.0)
    R3 = R[2]
    for i in range(3):
        for j in range(3):
            dij = 1.0 if i == j else 0.0
            di3 = 1.0 if i == 2 else 0.0
            dj3 = 1.0 if j == 2 else 0.0
            Dij = dij * D[i]
            s = (dij * (rsq + 2.0 * e2) + r[i] * r[j]) * ir3
            s -= (dij * (Rsq + 2.0 * e2) + R[i] * R[j]) * iR3
            s -= 6.0 * h * h * e2 * Dij * iR5
            s += 2.0 * h * h * (Dij * iR3 - 3.0 * R[i] * R[j] * D[j] * iR5)
            s += 2.0 * h * (
                di3 * D[j] * R[j] * (Rsq + 4.0 * e2) * iR5
                - Dij * R3 * iR3
                + dj3 * R[i] * iR3
                + 3.0 * R3 * R[i] * R[j] * D[j] * iR5
            )
            s -= 6.0 * h * e2 * iR5 * (di3 * R[j] - dij * R3)
            out[i, j] = s * INV_8PI


@njit(cache=True, inline="always", fastmath=FASTMATH)
def stokeslet_pair_planar(x1, x3, y1, y3, eps):
    """x-z block (S11, S13, S31, S33) of the free-space regularized Stokeslet (mu = 1)."""
    r1 = x1 - y1
    r3 = x3 - y3
    e2 = eps * eps
    rsq = r1 * r1 + r3 * r3
    re = np.sqrt(rsq + e2)
    inv3 = INV_8PI / (re * re * re)
    iso = (rsq + 2.0 * e2) * inv3
    off = r1 * r3 * inv3
    return iso + r1 * r1 * inv3, off, off, iso + r3 * r3 * inv3


@njit(cache=True, inline="always", fastmath=FASTMATH)
def blakelet_pair_planar(x1, x3, y1, y3, eps):
    """x-z block (S11, S13, S31, S33) of the regularized Blakelet (mu = 1, wall z = 0).

    The terms of docs/model.md §4 with every y-component zero, expanded by hand.
    """
    h = y3
    r1 = x1 - y1
    r3 = x3 - y3
    R1 = r1
    R3 = x3 + h
    e2 = eps * eps
    rsq = r1 * r1 + r3 * r3
    Rsq = R1 * R1 + R3 * R3
    ire = 1.0 / np.sqrt(rsq + e2)
    iRe = 1.0 / np.sqrt(Rsq + e2)
    ir3 = ire * ire * ire
    iR3 = iRe * iRe * iRe
    iR5 = iR3 * iRe * iRe
    hh = h * h
    # regularized Stokeslet minus its image
    s11 = (rsq + 2.0 * e2 + r1 * r1) * ir3 - (Rsq + 2.0 * e2 + R1 * R1) * iR3
    s13 = r1 * r3 * ir3 - R1 * R3 * iR3
    s31 = s13
    s33 = (rsq + 2.0 * e2 + r3 * r3) * ir3 - (Rsq + 2.0 * e2 + R3 * R3) * iR3
    # blob term -6 h^2 e^2 D_ij / Re^5
    blob = 6.0 * hh * e2 * iR5
    s11 -= blob
    s33 += blob
    # potential dipole 2 h^2 [D_ij / Re^3 - 3 R_i R_j D_jj / Re^5]
    s11 += 2.0 * hh * (iR3 - 3.0 * R1 * R1 * iR5)
    s13 += 6.0 * hh * R1 * R3 * iR5
    s31 -= 6.0 * hh * R1 * R3 * iR5
    s33 += 2.0 * hh * (-iR3 + 3.0 * R3 * R3 * iR5)
    # Stokes doublet
    q = (Rsq + 4.0 * e2) * iR5
    s11 += 2.0 * h * (-R3 * iR3 + 3.0 * R3 * R1 * R1 * iR5)
    s13 += 2.0 * h * (R1 * iR3 - 3.0 * R1 * R3 * R3 * iR5)
    s31 += 2.0 * h * (R1 * q + 3.0 * R1 * R3 * R3 * iR5)
    s33 += 2.0 * h * (-R3 * q + 2.0 * R3 * iR3 - 3.0 * R3 * R3 * R3 * iR5)
    # rotlet -(6 h e^2 / Re^5)(d_i3 R_j - d_ij R_3)
    rot = 6.0 * h * e2 * iR5
    s11 += rot * R3
    s31 -= rot * R1
    return s11 * INV_8PI, s13 * INV_8PI, s31 * INV_8PI, s33 * INV_8PI


@njit(cache=True)
def _tensor_field(x, y, eps, wall, out):
    tmp = np.empty((3, 3))
    for k in range(x.shape[0]):
        if wall:
            blakelet_pair_3d(x[k, 0], x[k, 1], x[k, 2], y[k, 0], y[k, 1], y[k, 2], eps, tmp)
        else:
            stokeslet_pair_3d(x[k, 0], x[k, 1], x[k, 2], y[k, 0], y[k, 1], y[k, 2], eps, tmp)
        out[k] = tmp


def _broadcast_tensor(x: np.ndarray, y: np.ndarray, eps: float, wall: bool) -> np.ndarray:
    if not np.isfinite(eps) or eps <= 0:
        raise ValueError(f"eps must be a finite number > 0, got {eps}")
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape[-1:] != (3,) or y.shape[-1:] != (3,):
        raise ValueError(f"x and y must have shape (..., 3), got {x.shape} and {y.shape}")
    xb, yb = np.broadcast_arrays(x, y)
    shape = xb.shape[:-1]
    out = np.empty((int(np.prod(shape, dtype=int)), 3, 3))
    _tensor_field(
        np.ascontiguousarray(xb.reshape(-1, 3)),
        np.ascontiguousarray(yb.reshape(-1, 3)),
        float(eps),
        wall,
        out,
    )
    return out.reshape(shape + (3, 3))


def regularized_blakelet(x: np.ndarray, y: np.ndarray, eps: float) -> np.ndarray:
    """Regularized Blakelet tensor S(x, y) near the no-slip wall z = 0 (mu = 1).

    Parameters
    ----------
    x : array, shape (..., 3)
        Target points (lengths in filament length l).
    y : array, shape (..., 3)
        Source points; y[..., 2] is the source height h. Broadcast against x.
    eps : float
        Regularization length, > 0.

    Returns
    -------
    S : array, shape (..., 3, 3)
        u(x) = S @ f is the velocity at x due to a force f at y (docs/model.md §4).
    """
    return _broadcast_tensor(x, y, eps, True)


def regularized_stokeslet(x: np.ndarray, y: np.ndarray, eps: float) -> np.ndarray:
    """Free-space regularized Stokeslet tensor, shapes as :func:`regularized_blakelet`."""
    return _broadcast_tensor(x, y, eps, False)
