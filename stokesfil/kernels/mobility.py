"""Mobility products and matrices for many regularized-Stokeslet nodes.

Nodes are grouped into filaments of ``nodes_per_group`` consecutive nodes. With
``coupled=False`` only pairs inside one group interact (a scene that switches off
hydrodynamic coupling, or one filament). Every ordered pair is evaluated: reciprocity
S(x, y) = S(y, x)^T (docs/model.md §4) would halve the kernel calls, but the loops that
use it do not vectorize, and the vectorized ones are faster (tests check reciprocity).

``wall`` selects the pair kernel (``blakelet_pair_planar`` with the wall,
``stokeslet_pair_planar`` without) inside one loop; the branch is the same for every pair, so
it costs nothing measurable. Arrays are preallocated by the caller; nothing here allocates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below
from .blakelet import (
    FASTMATH,
    blakelet_pair_3d,
    blakelet_pair_planar,
    stokeslet_pair_3d,
    stokeslet_pair_planar,
)


@njit(cache=True, inline="always")
def _planar_pair(wall, x1, x3, y1, y3, eps):
    if wall:
        return blakelet_pair_planar(x1, x3, y1, y3, eps)
    return stokeslet_pair_planar(x1, x3, y1, y3, eps)


@njit(cache=True, inline="always")
def _partners(i, n, nodes_per_group, coupled):
    """The nodes j whose forces move node i: all of them, or node i's own group."""
    if coupled:
        return 0, n
    first = (i // nodes_per_group) * nodes_per_group
    return first, first + nodes_per_group


# error_model="numpy": a float division raises no Python exception, so the loops over j have
# no branch and LLVM vectorizes them (AVX2: 2.2x on the product, 1.6x on the matrix at 40
# nodes, reports/benchmarks.md). No division here can be by zero (every distance is
# regularized by eps > 0), so the only change is that nothing is checked that cannot happen.
_VECTOR = dict(cache=True, fastmath=FASTMATH, error_model="numpy")


@njit(inline="always", **_VECTOR)
def _product_loop(wall, xz, force, eps, nodes_per_group, coupled, out):
    # flat (2P,) arrays: LLVM vectorizes the j loop over them (not over (P, 2) views).
    # Reciprocity would halve the kernel calls, but its scatter to node j keeps the loop
    # scalar, which costs more than the second kernel call saves.
    n = xz.shape[0] // 2
    for i in range(n):
        xi = xz[2 * i]
        zi = xz[2 * i + 1]
        first, stop = _partners(i, n, nodes_per_group, coupled)
        ux = 0.0
        uz = 0.0
        for j in range(first, stop):
            s11, s13, s31, s33 = _planar_pair(wall, xi, zi, xz[2 * j], xz[2 * j + 1], eps)
            ux += s11 * force[2 * j] + s13 * force[2 * j + 1]
            uz += s31 * force[2 * j] + s33 * force[2 * j + 1]
        out[2 * i] = ux
        out[2 * i + 1] = uz


@njit(**_VECTOR)
def planar_mobility_product(wall, pos, force, eps, nodes_per_group, coupled, out):
    """out = M(pos) force for planar nodes.

    wall : bool, image system on (True) or free space
    pos, force, out : float64 arrays, shape (P, 2), columns (x, z), C-contiguous
    """
    xz = pos.reshape(-1)
    f = force.reshape(-1)
    u = out.reshape(-1)
    coupled = coupled or nodes_per_group >= pos.shape[0]  # one group: every pair interacts
    # constant arguments let the compiler drop the kernel and coupling branches from the
    # inner loop (a run-time coupling flag alone keeps it scalar: 8.2 us against 5.3 us)
    if wall and coupled:
        _product_loop(True, xz, f, eps, nodes_per_group, True, u)
    elif wall:
        _product_loop(True, xz, f, eps, nodes_per_group, False, u)
    elif coupled:
        _product_loop(False, xz, f, eps, nodes_per_group, True, u)
    else:
        _product_loop(False, xz, f, eps, nodes_per_group, False, u)


@njit(inline="always", **_VECTOR)
def _matrix_loop(wall, xz, eps, nodes_per_group, coupled, out):
    # the upper block triangle, vectorized over j; the lower one is its mirror, so that M
    # is exactly symmetric (its reciprocity, not just to round-off)
    n = xz.shape[0] // 2
    for i in range(n):
        xi = xz[2 * i]
        zi = xz[2 * i + 1]
        row_x = out[2 * i]
        row_z = out[2 * i + 1]
        stop = _partners(i, n, nodes_per_group, coupled)[1]
        for j in range(i, stop):
            s11, s13, s31, s33 = _planar_pair(wall, xi, zi, xz[2 * j], xz[2 * j + 1], eps)
            row_x[2 * j] = s11
            row_x[2 * j + 1] = s13
            row_z[2 * j] = s31
            row_z[2 * j + 1] = s33
    for i in range(n):
        stop = _partners(i, n, nodes_per_group, coupled)[1]
        for j in range(i + 1, stop):
            out[2 * j, 2 * i] = out[2 * i, 2 * j]
            out[2 * j, 2 * i + 1] = out[2 * i + 1, 2 * j]
            out[2 * j + 1, 2 * i] = out[2 * i, 2 * j + 1]
            out[2 * j + 1, 2 * i + 1] = out[2 * i + 1, 2 * j + 1]


@njit(**_VECTOR)
def planar_mobility_matrix(wall, pos, eps, nodes_per_group, coupled, out):
    """Dense mobility M(pos), shape (2P, 2P), unknowns ordered (x_0, z_0, x_1, z_1, ...);
    pos (P, 2) C-contiguous. Exactly symmetric; uncoupled groups leave zeros between them."""
    coupled = coupled or nodes_per_group >= pos.shape[0]  # one group: every pair interacts
    if not coupled:
        out[:, :] = 0.0
    xz = pos.reshape(-1)
    if wall and coupled:
        _matrix_loop(True, xz, eps, nodes_per_group, True, out)
    elif wall:
        _matrix_loop(True, xz, eps, nodes_per_group, False, out)
    elif coupled:
        _matrix_loop(False, xz, eps, nodes_per_group, True, out)
    else:
        _matrix_loop(False, xz, eps, nodes_per_group, False, out)


@njit(cache=True)
def mobility_matrix_3d(wall, pos, eps, nodes_per_group, coupled, out):
    """Dense mobility M(pos), shape (3P, 3P), for nodes anywhere in 3D (pos shape (P, 3))."""
    n = pos.shape[0]
    out[:, :] = 0.0
    tmp = np.empty((3, 3))
    for i in range(n):
        for j in range(i, _partners(i, n, nodes_per_group, coupled)[1]):
            if wall:
                blakelet_pair_3d(pos[i, 0], pos[i, 1], pos[i, 2], pos[j, 0], pos[j, 1],
                                 pos[j, 2], eps, tmp)
            else:
                stokeslet_pair_3d(pos[i, 0], pos[i, 1], pos[i, 2], pos[j, 0], pos[j, 1],
                                  pos[j, 2], eps, tmp)
            for a in range(3):
                for b in range(3):
                    out[3 * i + a, 3 * j + b] = tmp[a, b]
                    out[3 * j + b, 3 * i + a] = tmp[a, b]


def mobility_matrix(
    pos: np.ndarray, eps: float, wall: bool = True, nodes_per_group: int | None = None,
    coupled: bool = True,
) -> np.ndarray:
    """Dense mobility matrix for node positions ``pos`` of shape (P, 2) (x-z) or (P, 3).

    Returns shape (2P, 2P) or (3P, 3P); u = M f with unknowns node-major.
    """
    pos = np.ascontiguousarray(pos, dtype=float)
    n, dim = pos.shape
    group = n if nodes_per_group is None else int(nodes_per_group)
    out = np.empty((dim * n, dim * n))
    if dim == 2:
        planar_mobility_matrix(bool(wall), pos, float(eps), group, coupled, out)
    elif dim == 3:
        mobility_matrix_3d(bool(wall), pos, float(eps), group, coupled, out)
    else:
        raise ValueError(f"pos must have shape (P, 2) or (P, 3), got {pos.shape}")
    return out
