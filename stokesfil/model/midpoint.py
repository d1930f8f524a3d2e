"""Stokeslets at the segment midpoints (the ``midpoint-stokeslets`` preset).

The paper places its spheres "at the center r_n of each segment". The literal model
(docs/model.md §4) puts the force f_n of node n, and the velocity it moves with, at the node.
This reading keeps the node forces f_n (n = 1..N, docs/model.md §3, unchanged) and the node
state, but applies f_n at the midpoint of segment n,

    c_n = (r_{n-1} + r_n) / 2,          n = 1..N (c_1 is half a segment above the base),

and moves node n with the fluid velocity there:

    dr_n/dt = sum_m S(c_n, c_m) f_m.

Why this pairing: the rate of work of the forces is then sum_n f_n . dr_n/dt = f^T M(c) f
with the same symmetric mobility matrix M as the literal model evaluated at the points c, so
the elastic energy still decreases for fixed alpha wherever M(c) is positive definite, and
the RHS Jacobian keeps its form M(c) J_f. Pairing f_n at c_n with the velocity at r_n would
give a non-symmetric operator S(r, c) with no such guarantee; interpolating node velocities
from midpoint velocities would need the inverse of the averaging map c = A r, which
amplifies the sawtooth mode by 2^N. Each midpoint also sits at least ds/2 sin(theta) off
the wall when the base segment tilts, and at ds/2 for the straight start.

The system class carries the same fields as :class:`~.system.PlanarSystem`; the switch,
admissibility and failure functions of the literal system apply to it unchanged (they read
the nodes), only the RHS and its Jacobian differ.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from ..kernels.mobility import planar_mobility_matrix, planar_mobility_product
from .system import (
    PlanarSystem,
    failure_reason,
    force_jacobians,
    jacobian_from_mobility,
    rhs_from_mobility,
    switch_functions,
    system_admissible,
    system_forces,
)

#: :class:`~.system.PlanarSystem` with the Stokeslets at the segment midpoints (the same
#: fields; a distinct type, so that the problem contract dispatches to the functions below)
MidpointPlanarSystem = NamedTuple("MidpointPlanarSystem",
                                  list(PlanarSystem.__annotations__.items()))


class MidpointWork(NamedTuple):
    """Scratch arrays: those of the literal system plus the midpoints."""

    nodes: np.ndarray  # (F, N + 1, 2)
    forces: np.ndarray  # (F * N, 2)
    jac_forces: np.ndarray  # (F, 2N, 2N)
    mobility: np.ndarray  # (2FN, 2FN)
    midpoints: np.ndarray  # (F * N, 2): c_n of segment n (ending at node n) of each filament


def make_midpoint_work(system: MidpointPlanarSystem) -> MidpointWork:
    nf, n = system.n_filaments, system.n_segments
    return MidpointWork(
        nodes=np.zeros((nf, n + 1, 2)), forces=np.zeros((nf * n, 2)),
        jac_forces=np.zeros((nf, 2 * n, 2 * n)), mobility=np.zeros((2 * nf * n, 2 * nf * n)),
        midpoints=np.zeros((nf * n, 2)),
    )


@njit(cache=True)
def fill_midpoints(system, nodes, out):
    """out[k N + n - 1] = (r_{n-1} + r_n) / 2 of filament k from nodes (F, N + 1, 2)."""
    n = system.n_segments
    for k in range(system.n_filaments):
        for j in range(n):
            out[k * n + j, 0] = 0.5 * (nodes[k, j, 0] + nodes[k, j + 1, 0])
            out[k * n + j, 1] = 0.5 * (nodes[k, j, 1] + nodes[k, j + 1, 1])


@njit(cache=True)
def midpoint_rhs(system, work, alpha, y, out):
    """out = dy/dt = M(c(y)) f(y; alpha), shapes (F * N * 2,)."""
    system_forces(system, work, alpha, y)  # also fills work.nodes
    fill_midpoints(system, work.nodes, work.midpoints)
    planar_mobility_product(system.kernel, system.coupling, work.midpoints, work.forces,
                            system.eps, system.n_segments, out.reshape((-1, 2)))


@njit(cache=True)
def midpoint_rhs_and_jacobian(system, work, alpha, y, f_out, jac_out):
    """f_out = M(c) f and jac_out = M(c) J_f (the midpoint mobility frozen, as for the
    literal system: the neglected (dM/dy) f is not stiff)."""
    force_jacobians(system, work, alpha, y)
    fill_midpoints(system, work.nodes, work.midpoints)
    planar_mobility_matrix(system.kernel, system.coupling, work.midpoints, system.eps,
                           system.n_segments, work.mobility)
    jacobian_from_mobility(system, work, jac_out)
    rhs_from_mobility(work, f_out)


problem.register(MidpointPlanarSystem, problem.ProblemFunctions(
    rhs=midpoint_rhs, rhs_and_jacobian=midpoint_rhs_and_jacobian,
    switch_functions=switch_functions, admissible=system_admissible,
    make_work=make_midpoint_work, failure_reason=failure_reason,
))
