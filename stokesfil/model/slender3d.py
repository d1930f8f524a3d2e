"""The slender-body models of docs/model.md §9 (``rft``, ``sbt``) in three dimensions
(docs/model.md §10).

Node n (1..N) of a filament moves with

    dr_n/dt = L_n f_n + [nonlocal]  sum_m S_delta(r_n, r_m) f_m,
    L_n = p_n (I - t_n t_n) + q_n t_n t_n   (3 x 3),

f_n the 3D node forces of :mod:`.filament3d`, t_n the unit tangent at the node (the
normalized mean of its two segments' tangents; the last segment's at the tip), p_n, q_n the
model's local mobilities per unit node force (``rft.local_mobilities``,
``sbt.local_mobilities``: the same arrays as the planar problem's), and the nonlocal sum the
3 x 3 regularized Blakelet at blob delta (:mod:`stokesfil.kernels.mobility`). In the x-z
plane it is the planar slender problem of :mod:`.slender` with zero y-components. The switch
reads theta_b at s = 0 to second order, (3 theta_1 - theta_2) / 2 with theta_j =
arcsin(t_{j-1} . b) (the planar slender switch in the plane). The Jacobian freezes the
mobility: A = (M_nonlocal + L) J_f, J_f exact (:func:`.filament3d.forces_jacobian_3d`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from ..kernels.arrays import copy_block
from ..kernels.mobility import mobility_matrix_3d, mobility_product_3d, pair_coupling, pair_kernel
from . import filament3d, rft, sbt
from .filament3d import (
    Filament3DSystem,
    Filament3DWork,
    admissible_3d,
    apply_mobility_3d,
    failure_reason_3d,
    filament_blocks_3d,
    force_jacobians_3d,
    system_forces_3d,
)
from .system import blocks_are_per_filament

#: :class:`~.filament3d.Filament3DSystem` (eps: the blob delta, or the radius of a local
#: model) plus local_perp, local_par (F * N,) and the nonlocal flag
Slender3DSystem = NamedTuple(
    "Slender3DSystem",
    [*Filament3DSystem.__annotations__.items(), ("local_perp", "np.ndarray"),
     ("local_par", "np.ndarray"), ("nonlocal_part", "bool")])

#: :class:`~.filament3d.Filament3DWork` plus local (F * N, 6): L_n as (xx, xy, xz, yy, yz, zz)
Slender3DWork = NamedTuple(
    "Slender3DWork", [*Filament3DWork.__annotations__.items(), ("local", "np.ndarray")])


def make_slender_work_3d(system: Slender3DSystem) -> Slender3DWork:
    base = filament3d.make_work_3d(system)
    return Slender3DWork(*base, local=np.zeros((system.n_filaments * system.n_segments, 6)))


@njit(cache=True)
def fill_local_blocks_3d(system, nodes, out):
    """out[k N + n - 1] = the six entries of L_n (module docstring), nodes (F, N + 1, 3)."""
    n = system.n_segments
    t = np.empty(3)
    for k in range(system.n_filaments):
        for j in range(1, n + 1):
            length = 0.0
            for c in range(3):
                t[c] = nodes[k, j, c] - nodes[k, j - 1, c]
                length += t[c] * t[c]
            length = np.sqrt(length)
            for c in range(3):
                t[c] /= length
            if j < n:
                nxt = 0.0
                for c in range(3):
                    nxt += (nodes[k, j + 1, c] - nodes[k, j, c]) ** 2
                nxt = np.sqrt(nxt)
                length = 0.0
                for c in range(3):
                    t[c] += (nodes[k, j + 1, c] - nodes[k, j, c]) / nxt
                    length += t[c] * t[c]
                length = np.sqrt(length)
                for c in range(3):
                    t[c] /= length
            i = k * n + j - 1
            p = system.local_perp[i]
            dq = system.local_par[i] - p
            out[i, 0] = p + dq * t[0] * t[0]
            out[i, 1] = dq * t[0] * t[1]
            out[i, 2] = dq * t[0] * t[2]
            out[i, 3] = p + dq * t[1] * t[1]
            out[i, 4] = dq * t[1] * t[2]
            out[i, 5] = p + dq * t[2] * t[2]


@njit(cache=True, inline="always")
def _local_entry(loc, i, a, b):
    """Entry (a, b) of the symmetric block L stored as (xx, xy, xz, yy, yz, zz) in loc[i]."""
    if a > b:
        a, b = b, a
    return loc[i, 3 * a - (a * (a - 1)) // 2 + b - a]


@njit(cache=True)
def _velocities(system, work, y, out):
    """out = M f with work.nodes and work.forces filled; y, out (F N 3,)."""
    fill_local_blocks_3d(system, work.nodes, work.local)
    if system.nonlocal_part:
        mobility_product_3d(system.kernel, system.coupling, y.reshape((-1, 3)), work.forces,
                            system.eps, system.n_segments, out.reshape((-1, 3)))
    else:
        out[:] = 0.0
    f = work.forces
    for i in range(f.shape[0]):
        for a in range(3):
            acc = 0.0
            for b in range(3):
                acc += _local_entry(work.local, i, a, b) * f[i, b]
            out[3 * i + a] += acc


@njit(cache=True)
def slender_rhs_3d(system, work, alpha, y, out):
    """out = dy/dt = M(y) f(y; alpha) (module docstring); y, out (F N 3,)."""
    system_forces_3d(system, work, alpha, y)
    _velocities(system, work, y, out)


@njit(cache=True)
def _add_local_blocks(work, first_node, count, mobility):
    """mobility[3r:3r+3, 3r:3r+3] += L of nodes first_node .. first_node + count - 1."""
    for r in range(count):
        for a in range(3):
            for b in range(3):
                mobility[3 * r + a, 3 * r + b] += _local_entry(work.local, first_node + r, a, b)


@njit(cache=True)
def _filament_mobility(system, work, y, k, out):
    """out (3N, 3N) = filament k's self-mobility: nonlocal block plus its local blocks."""
    n = system.n_segments
    if system.nonlocal_part:
        mobility_matrix_3d(system.kernel, system.coupling,
                           y.reshape((-1, 3))[k * n:(k + 1) * n], system.eps, n, out)
    else:
        out[:, :] = 0.0
    _add_local_blocks(work, k * n, n, out)


@njit(cache=True)
def slender_rhs_and_jacobian_3d(system, work, alpha, y, f_out, jac_out):
    """f_out = M f and jac_out = M J_f (3FN, 3FN) at y: the mobility frozen, J_f exact."""
    force_jacobians_3d(system, work, alpha, y)
    fill_local_blocks_3d(system, work.nodes, work.local)
    if system.nonlocal_part:
        mobility_matrix_3d(system.kernel, system.coupling, y.reshape((-1, 3)), system.eps,
                           system.n_segments, work.mobility)
    else:
        work.mobility[:, :] = 0.0
    _add_local_blocks(work, 0, system.n_filaments * system.n_segments, work.mobility)
    apply_mobility_3d(system, work, f_out, jac_out)


@njit(cache=True)
def slender_rhs_and_block_jacobian_3d(system, work, alpha, y, blocks, f_out, jac_out):
    """f_out = M f and the filament blocks M_kk J_k of A (the rest untouched) when
    ``blocks`` are the filaments'; other blocks get the dense A."""
    nf = system.n_filaments
    m = 3 * system.n_segments
    if not blocks_are_per_filament(blocks, nf, m):
        slender_rhs_and_jacobian_3d(system, work, alpha, y, f_out, jac_out)
        return
    force_jacobians_3d(system, work, alpha, y)
    fill_local_blocks_3d(system, work.nodes, work.local)
    for k in range(nf):
        _filament_mobility(system, work, y, k, work.filament_mobility)
        copy_block(jac_out, k * m, k * m, np.dot(work.filament_mobility, work.jac_forces[k]))
    _velocities(system, work, y, f_out)


@njit(cache=True)
def slender_switch_functions_3d(system, alpha, y, out):
    """g_k with theta_b = (3 theta_1 - theta_2) / 2, theta_j = arcsin(t_{j-1} . b)."""
    n = system.n_segments
    for k in range(system.n_filaments):
        b = system.beat_direction[k]
        i = 3 * k * n
        d0 = y[i] - system.base[k, 0]
        d1 = y[i + 1] - system.base[k, 1]
        d2 = y[i + 2] - system.base[k, 2]
        theta = np.arcsin((d0 * b[0] + d1 * b[1] + d2 * b[2])
                          / np.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
        if n >= 2:
            e0 = y[i + 3] - y[i]
            e1 = y[i + 4] - y[i + 1]
            e2 = y[i + 5] - y[i + 2]
            theta = 1.5 * theta - 0.5 * np.arcsin((e0 * b[0] + e1 * b[1] + e2 * b[2])
                                                  / np.sqrt(e0 * e0 + e1 * e1 + e2 * e2))
        target = system.theta_right[k] if alpha[k] > 0 else system.theta_left[k]
        out[k] = alpha[k] * (theta - target)


class Slender3DModel:
    """The entry of ``scene.THREE_D_MODELS`` for a slender model: ``check(scene)`` is the
    planar model's own (the same options are refused), ``build_system(scene)`` the 3D
    system with the planar model's local mobilities and blob."""

    def __init__(self, model: Any):
        self.model = model

    def check(self, scene) -> None:
        self.model.check(scene)

    def build_system(self, scene) -> Slender3DSystem:
        perp, par, eps, nonlocal_part = self.model.local_mobilities(scene)
        base = filament3d.build_system(scene)._asdict()
        base["eps"] = eps
        if not nonlocal_part:  # the markers of the nonlocal model: one compiled problem
            base.update(kernel=pair_kernel(True), coupling=pair_coupling(True))
        return Slender3DSystem(**base, local_perp=np.ascontiguousarray(perp, float),
                               local_par=np.ascontiguousarray(par, float),
                               nonlocal_part=bool(nonlocal_part))


RFT_3D = Slender3DModel(rft)
SBT_3D = Slender3DModel(sbt)


problem.register(Slender3DSystem, problem.ProblemFunctions(
    rhs=slender_rhs_3d, rhs_and_jacobian=slender_rhs_and_jacobian_3d,
    switch_functions=slender_switch_functions_3d, admissible=admissible_3d,
    make_work=make_slender_work_3d, failure_reason=failure_reason_3d,
    rhs_and_block_jacobian=slender_rhs_and_block_jacobian_3d,
    jacobian_blocks=filament_blocks_3d,
))
