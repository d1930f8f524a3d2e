"""Inextensibility as a constraint: the segment tensions are Lagrange multipliers (the
``convergent`` preset; docs/model.md §8).

The literal model (docs/model.md §3) holds the segment lengths with the penalty K e_n; its
strain is O(1/K) only where the mobility resists a node-to-node sawtooth, which it stops
doing near the wall once eps >> ds. Here the lengths are held exactly, in the discrete
mobility form of Tornberg & Shelley (J. Comput. Phys. 196, 2004): the node forces are

    f = f_e + G T,

with f_e the bending and motor forces of docs/model.md §3 without the penalty (the same
recursion at K = 0: the moment balance fixes them up to tensions) and T (N,) the segment
tensions per filament. Tension T_j pulls the two nodes of segment j (r_j -> r_j+1, tangent
t_j) together:

    (G T)_n = T_n t_n - T_{n-1} t_{n-1}   (n = 1..N-1),   (G T)_N = -T_{N-1} t_{N-1}

(the base node is fixed; its reaction is not needed). Tensions carry no moment about any
joint, so f still satisfies the moment balance of §3 for every T. T is fixed by requiring
every segment length L_j = |r_{j+1} - r_j| to relax to ds:

    t_j . (u_{j+1} - u_j) = -(L_j - ds) / tau_c,   u = M (f_e + G T),  u_0 = 0.

With D = -G^T (the rows t_j . (u_{j+1} - u_j)) this is the N x N (F N x F N with coupled
filaments) symmetric system

    S T = (L - ds) / tau_c - G^T M f_e,          S = G^T M G,

positive definite wherever M is. The exact flow keeps L = ds for every tau_c (the
right-hand side is a drift correction for the integrator's error only), so tau_c is a
numerical constant, not a model parameter: :data:`RELAXATION_TIME`.

Jacobian for the W-methods: with the mobility frozen (as for the literal system) the rest
is exact,

    J = M J - M G S^{-1} [G^T M J + G^T / tau_c - dD[u]],      J = J_fe + J_GT,

J_fe the exact Jacobian of f_e (:func:`~.forces.planar_forces_jacobian` at K = 0), J_GT
that of G T at frozen T (the tangents turn), dD[u] that of D at frozen u (the same). It is
M_c J - M G S^{-1} G^T / tau_c plus those two small terms, with M_c = M - M G S^{-1} G^T M
the constrained mobility (M_c G = 0: tensions do not move anything).

State, switch and observables are those of the literal system: the state is the node
positions, and the switch reads the chord to the point at ``switch_position`` (the
chord-switch functions of :mod:`.chord_switch`; 1, node 1, is the literal switch).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from ..integrators.linalg import PIVOT_DTYPE, lu_factor, lu_solve
from ..kernels.mobility import planar_mobility_matrix
from .chord_switch import chord_switch_functions
from .system import (
    PlanarSystem,
    failure_reason,
    force_jacobians,
    jacobian_from_mobility,
    rhs_from_mobility,
    system_admissible,
    system_forces,
    system_mobility,
)

#: tau_c (T): the segment lengths relax to ds at this rate. The exact flow never leaves
#: L = ds, so it acts on the integrator's error only; it is short against the beat (period
#: ~1.5 T at M_b = 1) and the base segment's response to a switch (~1e-3 T at N = 80), so a
#: length error is removed before it changes the beat, and long against the explicit steps
#: a bending-limited run takes at N >= 20, so it does not restrict them. The W-methods carry
#: it in their Jacobian and take any step.
RELAXATION_TIME = 1e-3

#: :class:`~.system.PlanarSystem` (with stiffness 0: f_e has no penalty part) plus
#: switch_position (x* = s* / ds of the point whose chord angle the switch reads, as in
#: :mod:`.chord_switch`; 1 is the literal switch) and relaxation_time (tau_c)
ConstrainedPlanarSystem = NamedTuple(
    "ConstrainedPlanarSystem",
    [*PlanarSystem.__annotations__.items(), ("switch_position", "float"),
     ("relaxation_time", "float"), ("wall_damping", "bool"), ("motor_length", "float")])


class ConstrainedWork(NamedTuple):
    """Scratch arrays of the constrained RHS (F filaments, N segments, n = 2 F N)."""

    nodes: np.ndarray  # (F, N + 1, 2) nodes with the base prepended
    forces: np.ndarray  # (F * N, 2) f_e, then f_e + G T
    jac_forces: np.ndarray  # (F, 2N, 2N) J_fe + J_GT
    mobility: np.ndarray  # (n, n) M
    tangents: np.ndarray  # (F * N, 2) t_j of segment j of filament k at row k N + j
    lengths: np.ndarray  # (F * N,) L_j
    mob_g: np.ndarray  # (n, F N) M G
    schur: np.ndarray  # (F N, F N) S = G^T M G, then its LU factors
    pivots: np.ndarray  # (F N,) LU pivots
    tension: np.ndarray  # (F N,) T (units B / l^2)
    velocity: np.ndarray  # (n,) M f_e
    reduced: np.ndarray  # (n, F N) rows: columns of G^T M J + G^T / tau_c - dD[u]
    lifted: np.ndarray  # (F N, 2) node positions at the lifted heights (wall_damping)
    damping: np.ndarray  # (F N,) b_i of each node (wall_damping)


def make_constrained_work(system: ConstrainedPlanarSystem) -> ConstrainedWork:
    nf, n = system.n_filaments, system.n_segments
    m = nf * n
    return ConstrainedWork(
        nodes=np.zeros((nf, n + 1, 2)), forces=np.zeros((m, 2)),
        jac_forces=np.zeros((nf, 2 * n, 2 * n)), mobility=np.zeros((2 * m, 2 * m)),
        tangents=np.zeros((m, 2)), lengths=np.zeros(m), mob_g=np.zeros((2 * m, m)),
        schur=np.zeros((m, m)), pivots=np.zeros(m, dtype=PIVOT_DTYPE), tension=np.zeros(m),
        velocity=np.zeros(2 * m), reduced=np.zeros((2 * m, m)), lifted=np.zeros((m, 2)),
        damping=np.ones(m),
    )


@njit(cache=True)
def constrained_mobility(system, work, y):
    """work.mobility = M(y), or with wall_damping the damped near-wall mobility
    M_w = B M(lifted y) B: the image system evaluated at the lifted heights
    z~ = z + eps exp(-z / eps) (>= eps, increasing in z), node i's row and column scaled by
    b_i = 1 - exp(-z_i / eps) (module docstring)."""
    if not (system.wall and system.wall_damping):
        system_mobility(system, work, y)
        return
    m = system.n_filaments * system.n_segments
    eps = system.eps
    for i in range(m):
        decay = np.exp(-max(y[2 * i + 1], 0.0) / eps)
        work.lifted[i, 0] = y[2 * i]
        work.lifted[i, 1] = y[2 * i + 1] + eps * decay
        work.damping[i] = 1.0 - decay
    planar_mobility_matrix(system.kernel, system.coupling, work.lifted, eps, system.n_segments,
                           work.mobility)
    for i in range(2 * m):
        bi = work.damping[i // 2]
        for j in range(2 * m):
            work.mobility[i, j] *= bi * work.damping[j // 2]


@njit(cache=True)
def add_spread_motor_forces(system, work, alpha):
    """work.forces += the forces of the active moments alpha M_b w(s_n) at the joints
    n = 1..N-1, w(s) = max(0, 1 - s / s_m), s_m = motor_length (module docstring): the
    moment balance of docs/model.md §3 is linear in the joint moments, so these forces come
    from the same tip-down recursion with those moments alone. Nothing for s_m <= ds."""
    n = system.n_segments
    ds = system.ds
    for k in range(system.n_filaments):
        nodes = work.nodes[k]
        total_fx = 0.0
        total_fz = 0.0
        total_moment = 0.0
        for j in range(n, 0, -1):  # node j, lever from node j - 1
            s = (j - 1) * ds
            joint = 0.0
            if j >= 2 and s < system.motor_length:
                joint = alpha[k] * system.base_moment[k] * (1.0 - s / system.motor_length)
            ax = nodes[j - 1, 0]
            az = nodes[j - 1, 1]
            dx = nodes[j, 0] - ax
            dz = nodes[j, 1] - az
            above = total_moment - (az * total_fx - ax * total_fz)
            lever = (joint - above) / (dx * dx + dz * dz)
            fx = lever * dz
            fz = -lever * dx
            work.forces[k * n + j - 1, 0] += fx
            work.forces[k * n + j - 1, 1] += fz
            total_fx += fx
            total_fz += fz
            total_moment += nodes[j, 1] * fx - nodes[j, 0] * fz


@njit(cache=True)
def _fill_tangents(system, work):
    """work.tangents and work.lengths from work.nodes."""
    n = system.n_segments
    for k in range(system.n_filaments):
        for j in range(n):
            dx = work.nodes[k, j + 1, 0] - work.nodes[k, j, 0]
            dz = work.nodes[k, j + 1, 1] - work.nodes[k, j, 1]
            length = np.sqrt(dx * dx + dz * dz)
            work.lengths[k * n + j] = length
            work.tangents[k * n + j, 0] = dx / length
            work.tangents[k * n + j, 1] = dz / length


@njit(cache=True, inline="always")
def _apply_gt(n, a, tx, tz, v):
    """(G^T v)_a = t_a . v_lower - t_a . v_upper for segment a = k N + j of filament k:
    upper node j + 1 at entries 2a, 2a + 1 of v; lower node j (free when j >= 1) before."""
    out = -(tx * v[2 * a] + tz * v[2 * a + 1])
    if a % n != 0:
        out += tx * v[2 * a - 2] + tz * v[2 * a - 1]
    return out


@njit(cache=True)
def _solve_tensions(system, work):
    """From work.nodes (and so the tangents), work.mobility and work.forces = f_e: fill M G,
    S and its LU, M f_e and T. Returns False if S is singular or not finite."""
    n = system.n_segments
    m = system.n_filaments * n
    mob, mg, t = work.mobility, work.mob_g, work.tangents
    # M G: column a is -M[:, upper] t_a + M[:, lower] t_a
    for a in range(m):
        tx, tz = t[a, 0], t[a, 1]
        lower = a % n != 0
        for i in range(2 * m):
            v = -(mob[i, 2 * a] * tx + mob[i, 2 * a + 1] * tz)
            if lower:
                v += mob[i, 2 * a - 2] * tx + mob[i, 2 * a - 1] * tz
            mg[i, a] = v
    # S = G^T (M G), symmetric: S[a, b] = (G^T column b of M G)_a
    for a in range(m):
        tx, tz = t[a, 0], t[a, 1]
        for b in range(a, m):
            v = _apply_gt(n, a, tx, tz, mg[:, b])
            work.schur[a, b] = v
            work.schur[b, a] = v
    rhs_from_mobility(work, work.velocity)  # M f_e
    for a in range(m):
        work.tension[a] = ((work.lengths[a] - system.ds) / system.relaxation_time
                           - _apply_gt(n, a, t[a, 0], t[a, 1], work.velocity))
    if not lu_factor(work.schur, work.pivots):
        return False
    lu_solve(work.schur, work.pivots, work.tension)
    return True


@njit(cache=True)
def _velocity(system, work, out):
    """out = M f_e + (M G) T, and work.forces += G T (the total node forces)."""
    m = system.n_filaments * system.n_segments
    for i in range(2 * m):
        acc = work.velocity[i]
        for a in range(m):
            acc += work.mob_g[i, a] * work.tension[a]
        out[i] = acc
    n = system.n_segments
    for a in range(m):
        tx = work.tension[a] * work.tangents[a, 0]
        tz = work.tension[a] * work.tangents[a, 1]
        work.forces[a, 0] -= tx  # upper node j + 1 of segment a
        work.forces[a, 1] -= tz
        if a % n != 0:
            work.forces[a - 1, 0] += tx  # lower node j
            work.forces[a - 1, 1] += tz


@njit(cache=True)
def constrained_rhs(system, work, alpha, y, out):
    """out = dy/dt = M (f_e + G T) with T from the constraint (module docstring); shapes
    (F N 2,). NaN everywhere if the tension system is singular (the step is refused)."""
    system_forces(system, work, alpha, y)  # f_e (stiffness 0), fills work.nodes
    add_spread_motor_forces(system, work, alpha)
    _fill_tangents(system, work)
    constrained_mobility(system, work, y)
    if not _solve_tensions(system, work):
        out[:] = np.nan
        return
    _velocity(system, work, out)


@njit(cache=True)
def _add_tension_jacobian(system, work):
    """work.jac_forces += J_GT, the Jacobian of G T at frozen T: for segment a with lower
    node j and upper node j + 1, d(T_a t_a)/d(r_up - r_low) = T_a (I - t_a t_a^T) / L_a;
    the upper node's force is -T_a t_a and the lower node's +T_a t_a."""
    n = system.n_segments
    for k in range(system.n_filaments):
        jac = work.jac_forces[k]
        for j in range(n):
            a = k * n + j
            tx, tz = work.tangents[a, 0], work.tangents[a, 1]
            c = work.tension[a] / work.lengths[a]
            p = ((c * (1.0 - tx * tx), -c * tx * tz), (-c * tx * tz, c * (1.0 - tz * tz)))
            up = 2 * j  # columns of free node j + 1
            lo = 2 * (j - 1)
            for r in range(2):
                for s in range(2):
                    jac[up + r, up + s] -= p[r][s]
                    if j >= 1:
                        jac[up + r, lo + s] += p[r][s]
                        jac[lo + r, up + s] += p[r][s]
                        jac[lo + r, lo + s] -= p[r][s]


@njit(cache=True)
def constrained_rhs_and_jacobian(system, work, alpha, y, f_out, jac_out):
    """f_out = dy/dt and jac_out = its Jacobian with the mobility frozen (module docstring).
    NaN in both if the tension system is singular."""
    force_jacobians(system, work, alpha, y)  # f_e and J_fe, fills work.nodes
    add_spread_motor_forces(system, work, alpha)  # its Jacobian is left out
    _fill_tangents(system, work)
    constrained_mobility(system, work, y)
    if not _solve_tensions(system, work):
        f_out[:] = np.nan
        jac_out[:, :] = np.nan
        return
    _velocity(system, work, f_out)
    _add_tension_jacobian(system, work)
    jacobian_from_mobility(system, work, jac_out)  # M J
    n = system.n_segments
    m = system.n_filaments * n
    rt = work.reduced
    tau = system.relaxation_time
    t = work.tangents
    for c in range(2 * m):
        col = jac_out[:, c]  # a strided view: _apply_gt reads four entries of it
        for a in range(m):
            rt[c, a] = _apply_gt(n, a, t[a, 0], t[a, 1], col)
    for a in range(m):
        tx, tz = t[a, 0], t[a, 1]
        # G^T / tau_c: +t_a at the lower node's columns, -t_a at the upper node's
        rt[2 * a, a] -= tx / tau
        rt[2 * a + 1, a] -= tz / tau
        # - dD[u]: d(t_a . w)/d(r_up - r_low) = (I - t t^T) w / L_a, w = u_up - u_low
        wx, wz = f_out[2 * a], f_out[2 * a + 1]
        if a % n != 0:
            rt[2 * a - 2, a] += tx / tau
            rt[2 * a - 1, a] += tz / tau
            wx -= f_out[2 * a - 2]
            wz -= f_out[2 * a - 1]
        tw = tx * wx + tz * wz
        gx = (wx - tw * tx) / work.lengths[a]
        gz = (wz - tw * tz) / work.lengths[a]
        rt[2 * a, a] -= gx
        rt[2 * a + 1, a] -= gz
        if a % n != 0:
            rt[2 * a - 2, a] += gx
            rt[2 * a - 1, a] += gz
    for c in range(2 * m):
        lu_solve(work.schur, work.pivots, rt[c])
    jac_out -= np.dot(work.mob_g, np.ascontiguousarray(rt.T))


problem.register(ConstrainedPlanarSystem, problem.ProblemFunctions(
    rhs=constrained_rhs, rhs_and_jacobian=constrained_rhs_and_jacobian,
    switch_functions=chord_switch_functions, admissible=system_admissible,
    make_work=make_constrained_work, failure_reason=failure_reason,
))
