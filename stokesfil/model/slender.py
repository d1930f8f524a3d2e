"""The compiled problem of the slender-body hydrodynamic models (docs/model.md §9): a local
drag law per node plus, optionally, a nonlocal operator of regularized Stokeslets.

Both ``rft`` (:mod:`.rft`) and ``sbt`` (:mod:`.sbt`) move node n (1..N) of a filament with

    dr_n/dt = L_n f_n + [nonlocal]  sum_m S_delta(r_n, r_m) f_m,
    L_n = p_n (I - t_n t_n) + q_n t_n t_n,

where f_n is the node force of docs/model.md §3 (a force density g_n times the node's
quadrature weight w_n: ds inside, ds/2 at the tip), t_n the unit tangent at the node (the
normalized mean of its two segments' tangents; the last segment's at the tip), and p_n, q_n
the model's perpendicular and parallel local mobilities per unit node force (the mobility
per unit force density divided by w_n; units 1 / (mu l)). The models
differ only in the arrays p, q and in whether the nonlocal sum (the regularized Stokeslet or
Blakelet of :mod:`stokesfil.kernels`, blob ``eps`` = delta, the wall through ``wall``,
other filaments through ``coupled``) is on: one compiled problem type serves both, so a
new model costs no new specialization of the driver.

The mobility is symmetric: L_n is a symmetric 2 x 2 block and the Stokeslet matrix is
(its reciprocity); it is positive definite where both parts are (docs/model.md §9).

State, mechanics, switch, admissibility and failure messages are those of the literal
system (:mod:`.system`): the fields of :class:`~.system.PlanarSystem` come first, and this
module adds the local mobilities and the nonlocal flag. The Jacobian for the W-methods
freezes the mobility, as the literal system does: A = M J_f, J_f exact.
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
from ..kernels.mobility import (
    pair_coupling,
    pair_kernel,
    planar_mobility_matrix,
    planar_mobility_product,
)
from .system import (
    PlanarSystem,
    blocks_are_per_filament,
    failure_reason,
    filament_blocks,
    force_jacobians,
    jacobian_from_mobility,
    rhs_from_mobility,
    system_admissible,
    system_forces,
)

#: :class:`~.system.PlanarSystem` (eps: the blob delta of the nonlocal operator; for a
#: local model the filament radius, which only sets the contact gap) plus
#: local_perp, local_par (F * N,): p_n and q_n of filament k's node n at row k N + n - 1
#: (velocity per unit node force), and nonlocal (the Stokeslet sum on or off)
SlenderPlanarSystem = NamedTuple(
    "SlenderPlanarSystem",
    [*PlanarSystem.__annotations__.items(), ("local_perp", "np.ndarray"),
     ("local_par", "np.ndarray"), ("nonlocal_part", "bool")])


class SlenderWork(NamedTuple):
    """Scratch arrays of the slender RHS (F filaments, N segments, n = 2 F N)."""

    nodes: np.ndarray  # (F, N + 1, 2) nodes with the base prepended
    forces: np.ndarray  # (F * N, 2) node forces f_n
    jac_forces: np.ndarray  # (F, 2N, 2N) exact elastic Jacobian
    mobility: np.ndarray  # (n, n) M (dense Jacobian path)
    filament_nodes: np.ndarray  # (N, 2) free nodes of one filament
    filament_mobility: np.ndarray  # (2N, 2N) its self-mobility M_kk
    local: np.ndarray  # (F * N, 3) L_n as (xx, xz, zz)


def make_slender_work(system: SlenderPlanarSystem) -> SlenderWork:
    nf, n = system.n_filaments, system.n_segments
    return SlenderWork(
        nodes=np.zeros((nf, n + 1, 2)), forces=np.zeros((nf * n, 2)),
        jac_forces=np.zeros((nf, 2 * n, 2 * n)), mobility=np.zeros((2 * nf * n, 2 * nf * n)),
        filament_nodes=np.zeros((n, 2)), filament_mobility=np.zeros((2 * n, 2 * n)),
        local=np.zeros((nf * n, 3)),
    )


@njit(cache=True)
def fill_local_blocks(system, nodes, out):
    """out[k N + n - 1] = (xx, xz, zz) of L_n (module docstring) from nodes (F, N + 1, 2)."""
    n = system.n_segments
    for k in range(system.n_filaments):
        for j in range(1, n + 1):
            tx = nodes[k, j, 0] - nodes[k, j - 1, 0]
            tz = nodes[k, j, 1] - nodes[k, j - 1, 1]
            length = np.sqrt(tx * tx + tz * tz)
            tx /= length
            tz /= length
            if j < n:
                ux = nodes[k, j + 1, 0] - nodes[k, j, 0]
                uz = nodes[k, j + 1, 1] - nodes[k, j, 1]
                length = np.sqrt(ux * ux + uz * uz)
                tx += ux / length
                tz += uz / length
                length = np.sqrt(tx * tx + tz * tz)
                tx /= length
                tz /= length
            i = k * n + j - 1
            p = system.local_perp[i]
            q = system.local_par[i]
            out[i, 0] = p + (q - p) * tx * tx
            out[i, 1] = (q - p) * tx * tz
            out[i, 2] = p + (q - p) * tz * tz


@njit(cache=True)
def slender_switch_functions(system, alpha, y, out):
    """g_k(y, alpha) of docs/model.md §5 with theta_b the tangent angle at s = 0 to second
    order, theta_b = (3 theta_1 - theta_2) / 2 from the first two segments' angles (the
    first segment alone reads the angle at s = ds / 2, a first-order error that would cap
    the convergence in N); filament k must flip when out[k] >= 0. out shape (F,)."""
    n = system.n_segments
    for k in range(system.n_filaments):
        x0, z0 = system.base[k, 0], system.base[k, 1]
        x1, z1 = y[2 * k * n], y[2 * k * n + 1]
        theta = np.arctan2(x1 - x0, z1 - z0)
        if n >= 2:
            x2, z2 = y[2 * k * n + 2], y[2 * k * n + 3]
            theta = 1.5 * theta - 0.5 * np.arctan2(x2 - x1, z2 - z1)
        target = system.theta_right[k] if alpha[k] > 0 else system.theta_left[k]
        out[k] = alpha[k] * (theta - target)


@njit(cache=True)
def _velocities(system, work, y, out):
    """out = M f with work.nodes and work.forces filled; y, out shape (F N 2,)."""
    fill_local_blocks(system, work.nodes, work.local)
    if system.nonlocal_part:
        planar_mobility_product(system.kernel, system.coupling, y.reshape((-1, 2)),
                                work.forces, system.eps, system.n_segments,
                                out.reshape((-1, 2)))
    else:
        out[:] = 0.0
    loc = work.local
    f = work.forces
    for i in range(f.shape[0]):
        out[2 * i] += loc[i, 0] * f[i, 0] + loc[i, 1] * f[i, 1]
        out[2 * i + 1] += loc[i, 1] * f[i, 0] + loc[i, 2] * f[i, 1]


@njit(cache=True)
def slender_rhs(system, work, alpha, y, out):
    """out = dy/dt = M(y) f(y; alpha) (module docstring); y, out shape (F N 2,)."""
    system_forces(system, work, alpha, y)
    _velocities(system, work, y, out)


@njit(cache=True)
def _local_times_jacobian(system, work, k, out, row0, col0):
    """out[row0 + 2j + c, col0 + :2N] = (L_j J_k)[2j + c] for the free nodes j of filament k
    (L block diagonal: row pair j of J_k mixed by the 2 x 2 block L_j)."""
    n = system.n_segments
    jac = work.jac_forces[k]
    loc = work.local
    for j in range(n):
        i = k * n + j
        a, b, c = loc[i, 0], loc[i, 1], loc[i, 2]
        for v in range(2 * n):
            jx = jac[2 * j, v]
            jz = jac[2 * j + 1, v]
            out[row0 + 2 * j, col0 + v] = a * jx + b * jz
            out[row0 + 2 * j + 1, col0 + v] = b * jx + c * jz


@njit(cache=True)
def _add_local_blocks(system, work, k0, count, mobility):
    """mobility[2i:2i+2, 2i:2i+2] += L for the nodes k0 N .. (k0 + count) N - 1."""
    n = system.n_segments
    loc = work.local
    for r in range(count * n):
        i = k0 * n + r
        mobility[2 * r, 2 * r] += loc[i, 0]
        mobility[2 * r, 2 * r + 1] += loc[i, 1]
        mobility[2 * r + 1, 2 * r] += loc[i, 1]
        mobility[2 * r + 1, 2 * r + 1] += loc[i, 2]


@njit(cache=True)
def slender_mobility(system, work, y):
    """work.mobility = M(y) (2FN, 2FN), with work.nodes filled."""
    fill_local_blocks(system, work.nodes, work.local)
    if system.nonlocal_part:
        planar_mobility_matrix(system.kernel, system.coupling, y.reshape((-1, 2)),
                               system.eps, system.n_segments, work.mobility)
    else:
        work.mobility[:, :] = 0.0
    _add_local_blocks(system, work, 0, system.n_filaments, work.mobility)


@njit(cache=True)
def slender_rhs_and_jacobian(system, work, alpha, y, f_out, jac_out):
    """f_out = M f and jac_out = M J_f (2FN, 2FN) at y: the mobility frozen, J_f exact.
    Without the nonlocal part M is block diagonal and M J_f costs O(N^2) per filament."""
    force_jacobians(system, work, alpha, y)  # fills work.nodes, work.forces, J_f
    if system.nonlocal_part:
        slender_mobility(system, work, y)
        jacobian_from_mobility(system, work, jac_out)
        rhs_from_mobility(work, f_out)
        return
    fill_local_blocks(system, work.nodes, work.local)
    jac_out[:, :] = 0.0
    m = 2 * system.n_segments
    for k in range(system.n_filaments):
        _local_times_jacobian(system, work, k, jac_out, k * m, k * m)
    _velocities(system, work, y, f_out)


@njit(cache=True)
def slender_rhs_and_block_jacobian(system, work, alpha, y, blocks, f_out, jac_out):
    """f_out = M f and the filament blocks M_kk J_k of A in jac_out (the rest untouched)
    when ``blocks`` are the filaments' (:func:`~.system.filament_blocks`); any other blocks
    get the dense A of :func:`slender_rhs_and_jacobian`."""
    nf = system.n_filaments
    n = system.n_segments
    m = 2 * n
    if not blocks_are_per_filament(blocks, nf, m):
        slender_rhs_and_jacobian(system, work, alpha, y, f_out, jac_out)
        return
    force_jacobians(system, work, alpha, y)
    fill_local_blocks(system, work.nodes, work.local)
    for k in range(nf):
        if system.nonlocal_part:
            nodes = work.filament_nodes
            for j in range(n):
                nodes[j, 0] = y[2 * (k * n + j)]
                nodes[j, 1] = y[2 * (k * n + j) + 1]
            # one group of n nodes: all pairs interact under either coupling
            planar_mobility_matrix(system.kernel, system.coupling, nodes, system.eps, n,
                                   work.filament_mobility)
            _add_local_blocks(system, work, k, 1, work.filament_mobility)
            copy_block(jac_out, k * m, k * m, np.dot(work.filament_mobility,
                                                     work.jac_forces[k]))
        else:
            _local_times_jacobian(system, work, k, jac_out, k * m, k * m)
    _velocities(system, work, y, f_out)


def node_weights(n_segments: int) -> np.ndarray:
    """Quadrature weights w_n (N,) of the free nodes n = 1..N in l: ds inside, ds / 2 at the
    tip (the trapezoid rule; the base node's half cell carries the base reaction, which
    does not act on the fluid: docs/model.md §9)."""
    w = np.full(n_segments, 1.0 / n_segments)
    w[-1] *= 0.5
    return w


def common_checks(scene, model: str) -> None:
    """The scene options a slender model does not combine with (ParameterError, one line):
    it moves the nodes of docs/model.md §3 with its own mobility, so the options that
    replace the node Stokeslets, the penalty or the first-segment switch are refused."""
    from ..errors import ParameterError

    if (scene.stokeslets != "nodes" or scene.tension != "penalty"
            or scene.switch_arclength is not None or scene.wall_mobility != "images"
            or scene.motor_length > 0):
        raise ParameterError(f"hydrodynamics = {model} works with stokeslets = nodes, tension "
                             "= penalty, wall mobility = images, no switch arclength and no "
                             "motor length (the literal preset's mechanics)")


def slender_system(fields: dict, local_perp: np.ndarray, local_par: np.ndarray,
                   nonlocal_part: bool) -> SlenderPlanarSystem:
    """The system from the PlanarSystem ``fields`` of a scene (Scene.planar_fields) and the
    per-node local mobilities p, q (F * N,) in 1 / (mu l) per unit node force."""
    if not nonlocal_part:
        # a local law never calls the mobility loops: give it the markers of the nonlocal
        # model, so rft runs the compiled code of sbt instead of a specialization of its own
        fields = {**fields, "kernel": pair_kernel(True), "coupling": pair_coupling(True)}
    return SlenderPlanarSystem(**fields, local_perp=np.ascontiguousarray(local_perp, float),
                               local_par=np.ascontiguousarray(local_par, float),
                               nonlocal_part=bool(nonlocal_part))


def mobility(system: SlenderPlanarSystem, y: np.ndarray) -> np.ndarray:
    """The dense mobility M(y), shape (2FN, 2FN) (unknowns as the state y, (F N 2,)):
    velocity per unit node force, for tests and reports."""
    work = make_slender_work(system)
    y = np.ascontiguousarray(y, dtype=float)
    _fill_nodes_py(system, y, work.nodes)
    slender_mobility(system, work, y)
    return work.mobility.copy()


def node_forces(system: SlenderPlanarSystem, y: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """The node forces f (F * N, 2) on the fluid at state y (F N 2,) and mode alpha (F,)."""
    work = make_slender_work(system)
    system_forces(system, work, np.ascontiguousarray(alpha, dtype=float),
                  np.ascontiguousarray(y, dtype=float))
    return work.forces.copy()


def induced_flow(system: SlenderPlanarSystem, y: np.ndarray, alpha: np.ndarray,
                 points: np.ndarray) -> np.ndarray:
    """The fluid velocity (P, 3) at points (P, 3) (l) off the filaments: the nonlocal
    operator's kernel (blob eps, the wall's images with ``wall``) applied to the node forces
    at state y. A local model has no flow field: ValueError."""
    from ..kernels import regularized_blakelet, regularized_stokeslet

    if not system.nonlocal_part:
        raise ValueError("a local drag law (nonlocal_part = False) defines no flow field")
    f = node_forces(system, y, alpha)
    src = np.zeros((f.shape[0], 3))
    src[:, 0] = y[0::2]
    src[:, 2] = y[1::2]
    force3 = np.zeros((f.shape[0], 3))
    force3[:, 0] = f[:, 0]
    force3[:, 2] = f[:, 1]
    kernel = regularized_blakelet if system.wall else regularized_stokeslet
    tensors = kernel(np.asarray(points, float)[:, None, :], src[None, :, :], system.eps)
    return np.einsum("pmij,mj->pi", tensors, force3)


def _fill_nodes_py(system: SlenderPlanarSystem, y: np.ndarray, nodes: np.ndarray) -> None:
    nf, n = system.n_filaments, system.n_segments
    nodes[:, 0, :] = system.base
    nodes[:, 1:, :] = y.reshape(nf, n, 2)


problem.register(SlenderPlanarSystem, problem.ProblemFunctions(
    rhs=slender_rhs, rhs_and_jacobian=slender_rhs_and_jacobian,
    switch_functions=slender_switch_functions, admissible=system_admissible,
    make_work=make_slender_work, failure_reason=failure_reason,
    rhs_and_block_jacobian=slender_rhs_and_block_jacobian, jacobian_blocks=filament_blocks,
))
