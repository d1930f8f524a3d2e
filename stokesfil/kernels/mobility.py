"""Mobility products and matrices for many regularized-Stokeslet nodes.

Nodes are grouped into filaments of ``nodes_per_group`` consecutive nodes. What interacts
is given by two markers whose *types* select the compiled loop, so a scene compiles only
the loop it uses (a run-time flag compiled all four variants into every caller, several
seconds of the first run's compile time):

``kernel``
    :class:`Blakelet` (the no-slip wall at z = 0 through its images) or :class:`Stokeslet`
    (free space); :func:`pair_kernel` makes one from a scene's ``wall`` flag.
``coupling``
    :class:`AllPairs` (every node moves every node) or :class:`WithinGroups` (only nodes
    of one group: a scene that switches hydrodynamic coupling off, or one filament);
    :func:`pair_coupling` makes one from a scene's ``coupled`` flag.

Every ordered pair is evaluated: reciprocity S(x, y) = S(y, x)^T (docs/model.md §4) would
halve the kernel calls, but the loops that use it do not vectorize, and the vectorized ones
are faster (tests check reciprocity). Arrays are preallocated by the caller; nothing here
allocates.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange
from numba.extending import overload

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below
from .blakelet import (
    FASTMATH,
    blakelet_pair_3d,
    blakelet_pair_planar,
    stokeslet_pair_3d,
    stokeslet_pair_planar,
)


class Blakelet(NamedTuple):
    """Pair kernel: the regularized Stokeslet with the image system of a wall at z = 0."""


class Stokeslet(NamedTuple):
    """Pair kernel: the free-space regularized Stokeslet."""


class AllPairs(NamedTuple):
    """Coupling: every node's force moves every node."""


class WithinGroups(NamedTuple):
    """Coupling: only the nodes of one group (filament) move each other."""


class ThreadedPairs(NamedTuple):
    """Coupling: every node moves every node, the product's target nodes split over
    ``threads`` threads (numba's ``prange``; each node's sum runs over the same j as in
    the serial loop, but the two compiled loops may vectorize it differently, so the
    product agrees with the serial one to round-off)."""

    threads: int


def pair_kernel(wall: bool) -> Blakelet | Stokeslet:
    """The kernel marker of a scene with (True) or without a wall."""
    return Blakelet() if wall else Stokeslet()


def pair_coupling(coupled: bool, threads: int = 1) -> AllPairs | WithinGroups | ThreadedPairs:
    """The coupling marker of a scene whose filaments interact (True) or not; threads > 1
    splits an interacting product over that many threads."""
    if not coupled:
        return WithinGroups()
    return ThreadedPairs(int(threads)) if threads > 1 else AllPairs()


_PLANAR_PAIRS = {Blakelet: blakelet_pair_planar, Stokeslet: stokeslet_pair_planar}


def _all_pairs(coupling, i, n, nodes_per_group):
    return 0, n


def _within_groups(coupling, i, n, nodes_per_group):
    first = (i // nodes_per_group) * nodes_per_group
    return first, first + nodes_per_group


_PARTNERS = {AllPairs: _all_pairs, WithinGroups: _within_groups, ThreadedPairs: _all_pairs}


# Compiled callers get the overloads below, which pick the function by the marker's type
# at compile time; the Python bodies pick the same one at run time (NUMBA_DISABLE_JIT).

def planar_pair(kernel, x1, x3, y1, y3, eps):
    """(S11, S13, S31, S33) of the kernel for a target (x1, x3) and source (y1, y3)."""
    return _PLANAR_PAIRS[type(kernel)](x1, x3, y1, y3, eps)


def partners(coupling, i, n, nodes_per_group):
    """(first, stop): the nodes j whose forces move node i of n."""
    return _PARTNERS[type(coupling)](coupling, i, n, nodes_per_group)


@overload(planar_pair, inline="always")
def _planar_pair(kernel, x1, x3, y1, y3, eps):
    fn = _PLANAR_PAIRS.get(getattr(kernel, "instance_class", None))
    if fn is not None:
        return lambda kernel, x1, x3, y1, y3, eps: fn(x1, x3, y1, y3, eps)


@overload(partners, inline="always")
def _partners(coupling, i, n, nodes_per_group):
    return _PARTNERS.get(getattr(coupling, "instance_class", None))


# error_model="numpy": a float division raises no Python exception, so the loops over j have
# no branch and LLVM vectorizes them (AVX2: 2.2x on the product, 1.6x on the matrix at 40
# nodes, reports/benchmarks.md). No division here can be by zero (every distance is
# regularized by eps > 0), so the only change is that nothing is checked that cannot happen.
_VECTOR = dict(cache=True, fastmath=FASTMATH, error_model="numpy")


@njit(**_VECTOR, inline="always")
def _product_row(kernel, coupling, xz, f, eps, nodes_per_group, u, i, n):
    """u at node i of the product (the sum over its partners j, vectorized over j)."""
    xi = xz[2 * i]
    zi = xz[2 * i + 1]
    first, stop = partners(coupling, i, n, nodes_per_group)
    ux = 0.0
    uz = 0.0
    for j in range(first, stop):
        s11, s13, s31, s33 = planar_pair(kernel, xi, zi, xz[2 * j], xz[2 * j + 1], eps)
        ux += s11 * f[2 * j] + s13 * f[2 * j + 1]
        uz += s31 * f[2 * j] + s33 * f[2 * j + 1]
    u[2 * i] = ux
    u[2 * i + 1] = uz


@njit(**_VECTOR)
def _serial_product(kernel, coupling, pos, force, eps, nodes_per_group, out):
    # flat (2P,) arrays: LLVM vectorizes the j loop over them (not over (P, 2) views).
    # Reciprocity would halve the kernel calls, but its scatter to node j keeps the loop
    # scalar, which costs more than the second kernel call saves.
    xz = pos.reshape(-1)
    f = force.reshape(-1)
    u = out.reshape(-1)
    n = xz.shape[0] // 2
    for i in range(n):
        _product_row(kernel, coupling, xz, f, eps, nodes_per_group, u, i, n)


# _serial_product's body with prange. Not one Python function compiled twice: numba keys
# its on-disk cache by the function's name, line and signature, not by parallel=, so the
# two compiled versions would overwrite each other's cache entries.
@njit(**_VECTOR, parallel=True)
def _threaded_product(kernel, coupling, pos, force, eps, nodes_per_group, out):
    xz = pos.reshape(-1)
    f = force.reshape(-1)
    u = out.reshape(-1)
    n = xz.shape[0] // 2
    for i in prange(n):
        _product_row(kernel, coupling, xz, f, eps, nodes_per_group, u, i, n)


_PRODUCTS = {AllPairs: _serial_product, WithinGroups: _serial_product,
             ThreadedPairs: _threaded_product}


def planar_mobility_product(kernel, coupling, pos, force, eps, nodes_per_group, out):
    """out = M(pos) force for planar nodes.

    kernel, coupling : markers (module docstring); a ThreadedPairs coupling runs the loop
        over target nodes on its threads (numba's thread count is the caller's to set)
    pos, force, out : float64 arrays, shape (P, 2), columns (x, z), C-contiguous
    """
    _PRODUCTS[type(coupling)](kernel, coupling, pos, force, eps, nodes_per_group, out)


@overload(planar_mobility_product, inline="always")
def _planar_mobility_product(kernel, coupling, pos, force, eps, nodes_per_group, out):
    fn = _PRODUCTS.get(getattr(coupling, "instance_class", None))
    if fn is not None:
        return lambda kernel, coupling, pos, force, eps, nodes_per_group, out: fn(
            kernel, coupling, pos, force, eps, nodes_per_group, out)


@njit(**_VECTOR)
def planar_mobility_matrix(kernel, coupling, pos, eps, nodes_per_group, out):
    """Dense mobility M(pos), shape (2P, 2P), unknowns ordered (x_0, z_0, x_1, z_1, ...);
    pos (P, 2) C-contiguous. Exactly symmetric; uncoupled groups leave zeros between them."""
    xz = pos.reshape(-1)
    n = xz.shape[0] // 2
    if partners(coupling, 0, n, nodes_per_group)[1] < n:  # groups: zeros between them
        out[:, :] = 0.0
    # the upper block triangle, vectorized over j; the lower one is its mirror, so that M
    # is exactly symmetric (its reciprocity, not just to round-off)
    for i in range(n):
        xi = xz[2 * i]
        zi = xz[2 * i + 1]
        row_x = out[2 * i]
        row_z = out[2 * i + 1]
        stop = partners(coupling, i, n, nodes_per_group)[1]
        for j in range(i, stop):
            s11, s13, s31, s33 = planar_pair(kernel, xi, zi, xz[2 * j], xz[2 * j + 1], eps)
            row_x[2 * j] = s11
            row_x[2 * j + 1] = s13
            row_z[2 * j] = s31
            row_z[2 * j + 1] = s33
    for i in range(n):
        stop = partners(coupling, i, n, nodes_per_group)[1]
        for j in range(i + 1, stop):
            out[2 * j, 2 * i] = out[2 * i, 2 * j]
            out[2 * j, 2 * i + 1] = out[2 * i + 1, 2 * j]
            out[2 * j + 1, 2 * i] = out[2 * i, 2 * j + 1]
            out[2 * j + 1, 2 * i + 1] = out[2 * i + 1, 2 * j + 1]


_PAIRS_3D = {Blakelet: blakelet_pair_3d, Stokeslet: stokeslet_pair_3d}


def pair_tensor_3d(kernel, x1, x2, x3, y1, y2, y3, eps, out):
    """out (3, 3) = the kernel's tensor S(x, y) for a target x and a source y in 3D."""
    _PAIRS_3D[type(kernel)](x1, x2, x3, y1, y2, y3, eps, out)


@overload(pair_tensor_3d, inline="always")
def _pair_tensor_3d(kernel, x1, x2, x3, y1, y2, y3, eps, out):
    fn = _PAIRS_3D.get(getattr(kernel, "instance_class", None))
    if fn is not None:
        return lambda kernel, x1, x2, x3, y1, y2, y3, eps, out: fn(x1, x2, x3, y1, y2, y3,
                                                                   eps, out)


@njit(cache=True)
def mobility_product_3d(kernel, coupling, pos, force, eps, nodes_per_group, out):
    """out = M(pos) force for nodes anywhere in 3D: pos, force, out (P, 3) C-contiguous,
    kernel and coupling markers (module docstring; a ThreadedPairs coupling runs serially
    here: all pairs)."""
    n = pos.shape[0]
    tmp = np.empty((3, 3))
    for i in range(n):
        first, stop = partners(coupling, i, n, nodes_per_group)
        u0 = 0.0
        u1 = 0.0
        u2 = 0.0
        for j in range(first, stop):
            pair_tensor_3d(kernel, pos[i, 0], pos[i, 1], pos[i, 2], pos[j, 0], pos[j, 1],
                           pos[j, 2], eps, tmp)
            f0 = force[j, 0]
            f1 = force[j, 1]
            f2 = force[j, 2]
            u0 += tmp[0, 0] * f0 + tmp[0, 1] * f1 + tmp[0, 2] * f2
            u1 += tmp[1, 0] * f0 + tmp[1, 1] * f1 + tmp[1, 2] * f2
            u2 += tmp[2, 0] * f0 + tmp[2, 1] * f1 + tmp[2, 2] * f2
        out[i, 0] = u0
        out[i, 1] = u1
        out[i, 2] = u2


@njit(cache=True)
def mobility_matrix_3d(kernel, coupling, pos, eps, nodes_per_group, out):
    """Dense mobility M(pos), shape (3P, 3P), for nodes anywhere in 3D (pos shape (P, 3)),
    unknowns node-major (x_0, y_0, z_0, x_1, ...); kernel and coupling markers. Exactly
    symmetric (the upper block triangle mirrored); uncoupled groups leave zeros between
    them."""
    n = pos.shape[0]
    out[:, :] = 0.0
    tmp = np.empty((3, 3))
    for i in range(n):
        for j in range(i, partners(coupling, i, n, nodes_per_group)[1]):
            pair_tensor_3d(kernel, pos[i, 0], pos[i, 1], pos[i, 2], pos[j, 0], pos[j, 1],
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
    link = pair_coupling(coupled or group >= n)
    if dim == 2:
        planar_mobility_matrix(pair_kernel(wall), link, pos, float(eps), group, out)
    elif dim == 3:
        mobility_matrix_3d(pair_kernel(wall), link, pos, float(eps), group, out)
    else:
        raise ValueError(f"pos must have shape (P, 2) or (P, 3), got {pos.shape}")
    return out
