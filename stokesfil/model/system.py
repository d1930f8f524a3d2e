"""The compiled planar system: dr/dt = M(r) f(r; alpha) for every free node of a scene.

State vector ``y`` (float64, shape (F * N * 2,)): filament k, free node n = 1..N, component
c in (x, z) sits at index (k * N + n - 1) * 2 + c. The discrete mode ``alpha`` (float64,
shape (F,), entries +-1) is the switch state of each filament; the right-hand side is smooth
for fixed alpha, and the switch is an event (docs/model.md §5):

    g_k(y, alpha) = alpha_k (theta_b,k - target_k),   target_k = theta_R if alpha_k > 0
                                                                 else theta_L,

which is negative between switches and reaches zero when filament k must flip.

``PlanarSystem`` carries only what the scene needs: ``wall`` selects the image system,
``coupled`` switches the inter-filament mobility on (it is off for one filament).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from ..kernels.arrays import copy_block
from ..kernels.mobility import planar_mobility_matrix, planar_mobility_product
from .forces import base_angle, planar_forces, planar_forces_jacobian

#: positions beyond this many filament lengths from the origin mean the run blew up
POSITION_BOUND = 50.0
#: segments of two filaments closer than this many eps stop a run: nothing in the model keeps
#: filaments apart, so below it they are about to pass through each other. The paper's
#: closest pair (d = 0.41, dphi(0) = 0.49, M_b = 1, T = 20) comes within 0.2 eps.
CONTACT_GAP_EPS = 0.1
#: codes of :func:`geometry_check`
GEOMETRY_OK, BELOW_WALL, CONTACT = 0, 1, 2


class PlanarSystem(NamedTuple):
    """Parameters of a planar scene, in the units of docs/model.md §1 (l = mu = B = 1).

    base : (F, 2) base node positions (x, z); base_moment, theta_left, theta_right : (F,)
    """

    n_filaments: int
    n_segments: int  # N: segments (and free nodes) per filament
    base: np.ndarray
    base_moment: np.ndarray
    theta_left: np.ndarray
    theta_right: np.ndarray
    stiffness: float  # K
    ds: float  # segment rest length
    eps: float  # Stokeslet regularization
    wall: bool
    coupled: bool
    #: the same two choices as types, which select the compiled mobility loop
    #: (:mod:`stokesfil.kernels.mobility`): Blakelet() or Stokeslet(), AllPairs() or
    #: WithinGroups()
    kernel: tuple
    coupling: tuple


class SystemWork(NamedTuple):
    """Scratch arrays for the RHS; allocated once per run."""

    nodes: np.ndarray  # (F, N + 1, 2) nodes with the base prepended
    forces: np.ndarray  # (F * N, 2)
    jac_forces: np.ndarray  # (F, 2N, 2N) block-diagonal elastic Jacobian
    mobility: np.ndarray  # (2FN, 2FN)
    filament_nodes: np.ndarray  # (N, 2) free nodes of one filament
    filament_mobility: np.ndarray  # (2N, 2N) its self-mobility M_kk


def make_system_work(system: PlanarSystem) -> SystemWork:
    nf, n = system.n_filaments, system.n_segments
    return SystemWork(
        nodes=np.zeros((nf, n + 1, 2)),
        forces=np.zeros((nf * n, 2)),
        jac_forces=np.zeros((nf, 2 * n, 2 * n)),
        mobility=np.zeros((2 * nf * n, 2 * nf * n)),
        filament_nodes=np.zeros((n, 2)),
        filament_mobility=np.zeros((2 * n, 2 * n)),
    )


def filament_blocks(system: PlanarSystem) -> np.ndarray:
    """Offsets (F + 1,) of each filament's unknowns: the Jacobian's diagonal blocks M_kk J_k
    (filament k's own mobility and elasticity) hold its stiff part; the blocks between
    filaments are hydrodynamic coupling only."""
    return np.arange(system.n_filaments + 1, dtype=np.int64) * 2 * system.n_segments


@njit(cache=True, inline="always")
def _fill_nodes(system, y, nodes):
    n = system.n_segments
    for k in range(system.n_filaments):
        nodes[k, 0, 0] = system.base[k, 0]
        nodes[k, 0, 1] = system.base[k, 1]
        for j in range(n):
            nodes[k, j + 1, 0] = y[2 * (k * n + j)]
            nodes[k, j + 1, 1] = y[2 * (k * n + j) + 1]


@njit(cache=True, inline="always")
def system_forces(system, work, alpha, y):
    """Fill work.forces (F * N, 2) with the node forces at state y."""
    n = system.n_segments
    _fill_nodes(system, y, work.nodes)
    for k in range(system.n_filaments):
        planar_forces(
            work.nodes[k], alpha[k], system.base_moment[k], system.stiffness, system.ds,
            work.forces[k * n:(k + 1) * n],
        )


@njit(cache=True, inline="always")
def _velocities(system, work, y, out):
    """out = M(y) f with the f already in work.forces; y and out shape (F * N * 2,)."""
    planar_mobility_product(system.kernel, system.coupling, y.reshape((-1, 2)), work.forces,
                            system.eps, system.n_segments, out.reshape((-1, 2)))


@njit(cache=True, inline="always")
def system_rhs(system, work, alpha, y, out):
    """out = dy/dt = M(y) f(y; alpha); y and out have shape (F * N * 2,)."""
    system_forces(system, work, alpha, y)
    _velocities(system, work, y, out)


# inlined (one compiled caller): a compiled level fewer, and numba emits every level with
# all its callees' code again (reports/compile_time.md)
@njit(cache=True, inline="always")
def system_mobility(system, work, y):
    """Fill work.mobility (2FN, 2FN) with M(y)."""
    pos = y.reshape((-1, 2))
    planar_mobility_matrix(system.kernel, system.coupling, pos, system.eps, system.n_segments,
                           work.mobility)


@njit(cache=True)
def force_jacobians(system, work, alpha, y):
    """Fill work.nodes, work.forces f(y) and work.jac_forces, the exact elastic Jacobian J_f
    of each filament (F, 2N, 2N), at y."""
    n = system.n_segments
    _fill_nodes(system, y, work.nodes)
    for k in range(system.n_filaments):
        planar_forces_jacobian(
            work.nodes[k], alpha[k], system.base_moment[k], system.stiffness, system.ds,
            work.forces[k * n:(k + 1) * n], work.jac_forces[k],
        )


# inlined (one compiled caller): a compiled level fewer, and numba emits every level with
# all its callees' code again (reports/compile_time.md)
@njit(cache=True, inline="always")
def jacobian_from_mobility(system, work, out):
    """out = M J_f (2FN, 2FN), block by filament, from the M in work.mobility and the J_f in
    work.jac_forces (J_f is block diagonal: one filament's forces depend on its nodes)."""
    m = 2 * system.n_segments
    for k in range(system.n_filaments):
        copy_block(out, 0, k * m, np.dot(
            np.ascontiguousarray(work.mobility[:, k * m:(k + 1) * m]), work.jac_forces[k]))


# inlined (one compiled caller): a compiled level fewer, and numba emits every level with
# all its callees' code again (reports/compile_time.md)
@njit(cache=True, inline="always")
def rhs_from_mobility(work, f_out):
    """f_out = M f from the M in work.mobility and the f in work.forces."""
    f = work.forces.reshape(-1)
    n = f_out.shape[0]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += work.mobility[i, j] * f[j]
        f_out[i] = acc


# inlined (one compiled caller): a compiled level fewer, and numba emits every level with
# all its callees' code again (reports/compile_time.md)
@njit(cache=True, inline="always")
def system_jacobian(system, work, alpha, y, out):
    """out = M(y) J_f(y), shape (2FN, 2FN): the RHS Jacobian with the mobility frozen.

    The neglected term (dM/dy) f is not stiff; the elastic part J_f is exact.
    Also leaves M(y) in work.mobility and f(y) in work.forces.
    """
    force_jacobians(system, work, alpha, y)
    system_mobility(system, work, y)
    jacobian_from_mobility(system, work, out)


@njit(cache=True)
def system_rhs_and_jacobian(system, work, alpha, y, f_out, jac_out):
    """f_out = M f and jac_out = M J_f at y (the problem contract, :mod:`stokesfil.problem`).

    F(y) comes from the M and f that the Jacobian forms anyway: one dense product instead
    of a second pass over the kernels.
    """
    system_jacobian(system, work, alpha, y, jac_out)
    rhs_from_mobility(work, f_out)


@njit(cache=True)
def blocks_are_per_filament(blocks, n_filaments, block_size):
    """Whether ``blocks`` (start offsets, (B + 1,)) are the filaments' own, one block of
    ``block_size`` = 2N unknowns each, for two or more filaments: the case the block
    Jacobians of the filament problems form directly (any other blocks take the dense A)."""
    if blocks.shape[0] != n_filaments + 1 or n_filaments < 2:
        return False
    for k in range(n_filaments + 1):
        if blocks[k] != k * block_size:
            return False
    return True


@njit(cache=True)
def system_rhs_and_block_jacobian(system, work, alpha, y, blocks, f_out, jac_out):
    """f_out = M f and, in jac_out, the filament blocks M_kk J_k of A (the rest untouched)
    when ``blocks`` are the filaments' (:func:`filament_blocks`); any other blocks get the
    dense A of :func:`system_rhs_and_jacobian`.

    Only the filaments' self-mobilities are formed: 2N x 2N each instead of the whole
    2FN x 2FN M, and F products of 2N-square blocks instead of F of 2FN x 2N.
    """
    nf = system.n_filaments
    m = 2 * system.n_segments
    if not blocks_are_per_filament(blocks, nf, m):
        system_rhs_and_jacobian(system, work, alpha, y, f_out, jac_out)
        return
    force_jacobians(system, work, alpha, y)
    n = system.n_segments
    nodes = work.filament_nodes
    for k in range(nf):
        for j in range(n):
            nodes[j, 0] = y[2 * (k * n + j)]
            nodes[j, 1] = y[2 * (k * n + j) + 1]
        # one group of n nodes: every pair interacts under either coupling (passing the
        # system's, not a constant, keeps one compiled copy of the matrix loop)
        planar_mobility_matrix(system.kernel, system.coupling, nodes, system.eps, n,
                               work.filament_mobility)
        copy_block(jac_out, k * m, k * m, np.dot(work.filament_mobility, work.jac_forces[k]))
    _velocities(system, work, y, f_out)


@njit(cache=True)
def positions_bounded(y, bound):
    """Every entry of y finite and |y_i| <= bound."""
    for i in range(y.shape[0]):
        if not (abs(y[i]) <= bound):  # also catches NaN
            return False
    return True


@njit(cache=True, inline="always")
def _node_xz(system, y, k, j):
    """Node j (0 = the base) of filament k."""
    if j == 0:
        return system.base[k, 0], system.base[k, 1]
    i = 2 * (k * system.n_segments + j - 1)
    return y[i], y[i + 1]


@njit(cache=True, inline="always")
def _point_segment_distance(px, pz, ax, az, bx, bz):
    ux = bx - ax
    uz = bz - az
    length2 = ux * ux + uz * uz
    s = 0.0 if length2 == 0.0 else ((px - ax) * ux + (pz - az) * uz) / length2
    s = min(1.0, max(0.0, s))
    return np.sqrt((ax + s * ux - px) ** 2 + (az + s * uz - pz) ** 2)


@njit(cache=True, inline="always")
def _segment_distance(ax, az, bx, bz, cx, cz, dx, dz):
    """Distance between the segments ab and cd in the plane (0 when they cross)."""
    d1 = (bx - ax) * (cz - az) - (bz - az) * (cx - ax)
    d2 = (bx - ax) * (dz - az) - (bz - az) * (dx - ax)
    d3 = (dx - cx) * (az - cz) - (dz - cz) * (ax - cx)
    d4 = (dx - cx) * (bz - cz) - (dz - cz) * (bx - cx)
    if d1 * d2 < 0.0 and d3 * d4 < 0.0:
        return 0.0
    return min(min(_point_segment_distance(ax, az, cx, cz, dx, dz),
                   _point_segment_distance(bx, bz, cx, cz, dx, dz)),
               min(_point_segment_distance(cx, cz, ax, az, bx, bz),
                   _point_segment_distance(dx, dz, ax, az, bx, bz)))


@njit(cache=True)
def geometry_check(system, y, min_gap):
    """Is y a possible configuration: every free node above the wall (with a wall) and the
    segments of different filaments at least min_gap apart?

    Returns (code, k, j, k2, j2, value): GEOMETRY_OK; BELOW_WALL with node j (1..N) of
    filament k at height value < 0; CONTACT with segment j of filament k and segment j2 of
    filament k2 (segment j joins nodes j and j + 1) value < min_gap apart. k, j are 0-based.
    """
    n = system.n_segments
    nf = system.n_filaments
    if system.wall:
        for k in range(nf):
            for j in range(n):
                z = y[2 * (k * n + j) + 1]
                if z < 0.0:
                    return BELOW_WALL, k, j + 1, -1, -1, z
    for k in range(nf):
        for k2 in range(k + 1, nf):
            # bounding box of filament k2, widened by the gap: most segments of k miss it
            lo_x = hi_x = system.base[k2, 0]
            lo_z = hi_z = system.base[k2, 1]
            for j2 in range(1, n + 1):
                x2, z2 = _node_xz(system, y, k2, j2)
                lo_x = min(lo_x, x2)
                hi_x = max(hi_x, x2)
                lo_z = min(lo_z, z2)
                hi_z = max(hi_z, z2)
            lo_x -= min_gap
            hi_x += min_gap
            lo_z -= min_gap
            hi_z += min_gap
            for j in range(n):
                ax, az = _node_xz(system, y, k, j)
                bx, bz = _node_xz(system, y, k, j + 1)
                if (max(ax, bx) < lo_x or min(ax, bx) > hi_x or max(az, bz) < lo_z
                        or min(az, bz) > hi_z):
                    continue
                for j2 in range(n):
                    cx, cz = _node_xz(system, y, k2, j2)
                    dx, dz = _node_xz(system, y, k2, j2 + 1)
                    gap = _segment_distance(ax, az, bx, bz, cx, cz, dx, dz)
                    if gap < min_gap:
                        return CONTACT, k, j, k2, j2, gap
    return GEOMETRY_OK, -1, -1, -1, -1, 0.0


@njit(cache=True)
def system_admissible(system, y, strain_bound):
    """A valid filament state: finite, within POSITION_BOUND, segment strain <= strain_bound,
    nodes above the wall and filaments apart (:func:`geometry_check`)."""
    if not (positions_bounded(y, POSITION_BOUND) and max_strain(system, y) <= strain_bound):
        return False
    return geometry_check(system, y, CONTACT_GAP_EPS * system.eps)[0] == GEOMETRY_OK


def contact_nodes_text(base: np.ndarray, y: np.ndarray, n_segments: int,
                       pairs: tuple[tuple[int, int], ...], axes: str) -> str:
    """Where two filaments touch: for each (filament k, segment j) of ``pairs`` (0-based)
    the positions of the segment's two nodes j and j + 1 (node 0 the base), e.g.
    "filament 1 nodes 4-5 at (0.1, 0.6)-(0.2, 0.7)". base : (F, dim) base positions, y the
    state (F N dim,), axes the coordinates' names ("x, z" or "x, y, z")."""
    dim = base.shape[1]
    nodes = y.reshape(-1, n_segments, dim)
    parts = []
    for k, j in pairs:
        ends = [base[k] if i == 0 else nodes[k, i - 1] for i in (j, j + 1)]
        text = "-".join("(" + ", ".join(f"{v:.4g}" for v in e) + ")" for e in ends)
        parts.append(f"filament {k + 1} nodes {j}-{j + 1} at {text}")
    return f"({axes}) of the segments: " + "; ".join(parts)


def failure_reason(system: PlanarSystem, y: np.ndarray, strain_bound: float) -> str:
    """Why :func:`system_admissible` refused y, in words (filaments and nodes 1-based)."""
    y = np.ascontiguousarray(y, dtype=float)
    strain = max_strain(system, y)
    if not (positions_bounded(y, POSITION_BOUND) and np.isfinite(strain)):
        return f"the state left |r| < {POSITION_BOUND:g} or stopped being finite"
    if strain > strain_bound:
        return f"segment strain reached {strain:.3g} (> max_strain={strain_bound:g})"
    gap = CONTACT_GAP_EPS * system.eps
    code, k, j, k2, j2, value = geometry_check(system, y, gap)
    if code == BELOW_WALL:
        x = y[2 * (k * system.n_segments + j - 1)]
        return (f"node {j} of filament {k + 1} is below the wall (z = {value:.3g} at "
                f"x = {x:.3g})")
    if code == CONTACT:
        i = 2 * (k * system.n_segments + j)  # node j + 1, the free end of segment j
        x, z = y[i], y[i + 1]
        return (f"filaments {k + 1} and {k2 + 1} touch or cross: segment {j + 1} of "
                f"filament {k + 1} and segment {j2 + 1} of filament {k2 + 1} are "
                f"{value:.4g} apart (< {CONTACT_GAP_EPS:g} eps = {gap:.4g}) near "
                f"(x, z) = ({x:.3g}, {z:.3g}); nodes "
                + contact_nodes_text(np.asarray(system.base), y, system.n_segments,
                                     ((k, j), (k2, j2)), "x, z"))
    return "the state is admissible"


@njit(cache=True)
def base_angles(system, y, out):
    """theta_b of every filament, out shape (F,)."""
    n = system.n_segments
    nodes = np.empty((2, 2))
    for k in range(system.n_filaments):
        nodes[0, 0] = system.base[k, 0]
        nodes[0, 1] = system.base[k, 1]
        nodes[1, 0] = y[2 * k * n]
        nodes[1, 1] = y[2 * k * n + 1]
        out[k] = base_angle(nodes)


@njit(cache=True)
def max_strain(system, y):
    """max over filaments and segments of | |dr_n| - ds | / ds (inf if y is not finite)."""
    n = system.n_segments
    worst = 0.0
    for k in range(system.n_filaments):
        px = system.base[k, 0]
        pz = system.base[k, 1]
        for j in range(n):
            qx = y[2 * (k * n + j)]
            qz = y[2 * (k * n + j) + 1]
            e = abs(np.sqrt((qx - px) ** 2 + (qz - pz) ** 2) - system.ds) / system.ds
            if not (e <= worst):  # also catches NaN
                worst = e if e == e else np.inf
            px = qx
            pz = qz
    return worst


@njit(cache=True)
def switch_functions(system, alpha, y, out):
    """g_k(y, alpha) (module docstring); filament k must flip when out[k] >= 0."""
    base_angles(system, y, out)
    for k in range(system.n_filaments):
        target = system.theta_right[k] if alpha[k] > 0 else system.theta_left[k]
        out[k] = alpha[k] * (out[k] - target)


problem.register(PlanarSystem, problem.ProblemFunctions(
    rhs=system_rhs, rhs_and_jacobian=system_rhs_and_jacobian,
    switch_functions=switch_functions, admissible=system_admissible,
    make_work=make_system_work, failure_reason=failure_reason,
    rhs_and_block_jacobian=system_rhs_and_block_jacobian, jacobian_blocks=filament_blocks,
))
