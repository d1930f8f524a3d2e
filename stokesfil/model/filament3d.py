"""The compiled three-dimensional filament problem (docs/model.md §10): dr/dt = M(r) f(r; alpha)
for every free node of a scene whose filaments leave the x-z plane.

State vector ``y`` (float64, shape (F * N * 3,)): filament k, free node n = 1..N, component
c in (x, y, z) sits at index (k * N + n - 1) * 3 + c. The mechanics are those of
docs/model.md §3 in vector form (B = 1):

  bending moment at joint j    M_j = -(phi_j / ds) b_j,  b_j phi_j = atan2(|c_j|, t_{j-1}.t_j)
                                                           c_j / |c_j|,  c_j = t_{j-1} x t_j
  motor at the base            M_0 = alpha M_b (a - (a . u) u / |u|^2)   (a: the filament's
                               drive axis, e2 by default; u = (3 t_0 - t_1) / 2 the tangent
                               at s = 0 to second order: the base holds the motor's part
                               along it, the twist; t_0 alone, the tangent at ds / 2, would
                               make the moment at s = 0 first order in N)
  tension                      as §3 (f_n^par along t_{n-1})
  moment balance               f_n^perp = [M_{n-1} - sum_{m>n} (r_m - r_{n-1}) x f_m]
                                          x dr_{n-1} / |dr_{n-1}|^2, from the tip down

For a state in the x-z plane with a = e2, M_j = -(theta_j - theta_{j-1}) / ds e2 exactly as
§3, and every y-component stays zero. The switch reads theta_b = arcsin(t_0 . b) with the beat
direction b = a x e3 (e1 for a = e2: today's theta_b); g_k as in :mod:`.system`.

The hydrodynamics is the full 3 x 3 regularized Stokeslet of docs/model.md §4 with the wall's
images (:func:`~stokesfil.kernels.mobility.mobility_product_3d`). The Jacobian for the
W-methods and bdf freezes the mobility, as the planar problem does: A = M J_f, with J_f the
exact Jacobian of the elastic forces, formed here by forward-mode differentiation of the
force recursion along each coordinate (:func:`forces_jacobian_3d`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from ..errors import ParameterError
from ..kernels.arrays import copy_block
from ..kernels.mobility import mobility_matrix_3d, mobility_product_3d
from .system import (
    BELOW_WALL,
    CONTACT,
    CONTACT_GAP_EPS,
    GEOMETRY_OK,
    POSITION_BOUND,
    blocks_are_per_filament,
    contact_nodes_text,
    positions_bounded,
)

#: below this |c| / (t_{j-1} . t_j) the bending factor's derivative uses its series
_SERIES_RATIO = 1e-2


class Filament3DSystem(NamedTuple):
    """Parameters of a three-dimensional scene (units of docs/model.md §1, l = mu = B = 1).

    base : (F, 3) base node positions; base_moment, theta_left, theta_right : (F,);
    drive_axis : (F, 3) unit axes a of the base motors; beat_direction : (F, 3) the unit
    b = a x e3 along which the switch reads the base angle
    """

    n_filaments: int
    n_segments: int
    base: np.ndarray
    base_moment: np.ndarray
    theta_left: np.ndarray
    theta_right: np.ndarray
    drive_axis: np.ndarray
    beat_direction: np.ndarray
    stiffness: float
    ds: float
    eps: float
    wall: bool
    coupled: bool
    kernel: tuple
    coupling: tuple


class Filament3DWork(NamedTuple):
    """Scratch arrays of the 3D RHS and Jacobian (F filaments, N segments)."""

    nodes: np.ndarray  # (F, N + 1, 3) nodes with the base prepended
    forces: np.ndarray  # (F * N, 3)
    jac_forces: np.ndarray  # (F, 3N, 3N) exact elastic Jacobian per filament
    mobility: np.ndarray  # (3FN, 3FN)
    filament_mobility: np.ndarray  # (3N, 3N) one filament's self-mobility M_kk
    seg: np.ndarray  # (N, 3) segment vectors of one filament
    length: np.ndarray  # (N,)
    tangent: np.ndarray  # (N, 3)
    moment: np.ndarray  # (N, 3) M_0 .. M_{N-1}
    d_nodes: np.ndarray  # (N + 1, 3) a direction of the forward-mode derivative
    d_seg: np.ndarray  # (N, 3)
    d_length: np.ndarray  # (N,)
    d_tangent: np.ndarray  # (N, 3)
    d_moment: np.ndarray  # (N, 3)
    d_forces: np.ndarray  # (N, 3)


def make_work_3d(system: Filament3DSystem) -> Filament3DWork:
    nf, n = system.n_filaments, system.n_segments
    return Filament3DWork(
        nodes=np.zeros((nf, n + 1, 3)), forces=np.zeros((nf * n, 3)),
        jac_forces=np.zeros((nf, 3 * n, 3 * n)), mobility=np.zeros((3 * nf * n, 3 * nf * n)),
        filament_mobility=np.zeros((3 * n, 3 * n)),
        seg=np.zeros((n, 3)), length=np.zeros(n), tangent=np.zeros((n, 3)),
        moment=np.zeros((n, 3)), d_nodes=np.zeros((n + 1, 3)), d_seg=np.zeros((n, 3)),
        d_length=np.zeros(n), d_tangent=np.zeros((n, 3)), d_moment=np.zeros((n, 3)),
        d_forces=np.zeros((n, 3)),
    )


def filament_blocks_3d(system: Filament3DSystem) -> np.ndarray:
    """Offsets (F + 1,) of each filament's unknowns (3N each): the Jacobian's diagonal
    blocks M_kk J_k."""
    return np.arange(system.n_filaments + 1, dtype=np.int64) * 3 * system.n_segments


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def bend_factor(s, co):
    """g = atan2(s, co) / s (the turning angle per |t_{j-1} x t_j|), 1 / co at s = 0."""
    if s > 0.0:
        return np.arctan2(s, co) / s
    return 1.0 / co


@njit(cache=True, inline="always")
def bend_factor_slope(s, co, g):
    """(h1, h2) with dg = h1 (c . dc) + h2 d(co): h1 = (dg/ds) / s, h2 = dg/dco; the series
    in w = s / co below :data:`_SERIES_RATIO` (the closed form cancels there)."""
    q = s * s + co * co
    h2 = -1.0 / q
    if co > 0.0 and s < _SERIES_RATIO * co:
        w2 = (s / co) ** 2
        h1 = (-2.0 / 3.0 + w2 * (4.0 / 5.0 - w2 * (6.0 / 7.0 - w2 * 8.0 / 9.0))) / co ** 3
    else:
        h1 = (co / q - g) / (s * s)
    return h1, h2


@njit(cache=True, inline="always")
def base_tangent_estimate(tan):
    """u = (3 t_0 - t_1) / 2 (t_0 with one segment): the tangent at s = 0 to second
    order (t_0 alone is the tangent at s = ds / 2), not normalized; tan (N, 3)."""
    if tan.shape[0] < 2:
        return tan[0, 0], tan[0, 1], tan[0, 2]
    return (1.5 * tan[0, 0] - 0.5 * tan[1, 0], 1.5 * tan[0, 1] - 0.5 * tan[1, 1],
            1.5 * tan[0, 2] - 0.5 * tan[1, 2])


@njit(cache=True, inline="always")
def base_motor_moment(motor, axis, tan, mom):
    """mom[0] = M_0 = motor (a - (a . u) u / |u|^2): the motor moment alpha M_b a less its
    part along the base tangent u of :func:`base_tangent_estimate`, the twist the base
    holds (module docstring). Projecting on t_0 instead would read the tangent at ds / 2: an
    O(ds) error of the bending moment at s = 0, a spurious O(1) force on node 1 and first
    order in N off the plane (docs/model.md §10)."""
    u0, u1, u2 = base_tangent_estimate(tan)
    k = (axis[0] * u0 + axis[1] * u1 + axis[2] * u2) / (u0 * u0 + u1 * u1 + u2 * u2)
    mom[0, 0] = motor * (axis[0] - k * u0)
    mom[0, 1] = motor * (axis[1] - k * u1)
    mom[0, 2] = motor * (axis[2] - k * u2)


@njit(cache=True)
def forces_3d(nodes, alpha, base_moment, axis, stiffness, ds, work, out):
    """Forces exerted on the fluid by nodes 1..N of one filament (module docstring).

    nodes : (N + 1, 3), nodes[0] the base; axis : (3,) the unit drive axis a
    out : (N, 3), out[n - 1] = f_n. Leaves the segment geometry and the moments in work.
    """
    n_seg = nodes.shape[0] - 1
    seg, length, tan, mom = work.seg, work.length, work.tangent, work.moment
    for n in range(n_seg):
        for c in range(3):
            seg[n, c] = nodes[n + 1, c] - nodes[n, c]
        length[n] = np.sqrt(seg[n, 0] ** 2 + seg[n, 1] ** 2 + seg[n, 2] ** 2)
        for c in range(3):
            tan[n, c] = seg[n, c] / length[n]
    base_motor_moment(alpha * base_moment, axis, tan, mom)
    for j in range(1, n_seg):
        c0, c1, c2 = _cross(tan[j - 1, 0], tan[j - 1, 1], tan[j - 1, 2],
                            tan[j, 0], tan[j, 1], tan[j, 2])
        co = tan[j - 1, 0] * tan[j, 0] + tan[j - 1, 1] * tan[j, 1] + tan[j - 1, 2] * tan[j, 2]
        g = bend_factor(np.sqrt(c0 * c0 + c1 * c1 + c2 * c2), co) / ds
        mom[j, 0] = -g * c0
        mom[j, 1] = -g * c1
        mom[j, 2] = -g * c2
    # tension part
    for n in range(1, n_seg + 1):
        p = n - 1
        strain_p = (length[p] - ds) / ds
        if n < n_seg:
            cos_joint = tan[n, 0] * tan[p, 0] + tan[n, 1] * tan[p, 1] + tan[n, 2] * tan[p, 2]
            coef = -stiffness * (-((length[n] - ds) / ds) * cos_joint + strain_p)
        else:
            coef = -stiffness * strain_p
        for c in range(3):
            out[p, c] = coef * tan[p, c]
    # moment balance from the tip down: running total force F and moment G about the origin
    f_0 = f_1 = f_2 = 0.0
    g_0 = g_1 = g_2 = 0.0
    for n in range(n_seg, 0, -1):
        p = n - 1
        a0, a1, a2 = nodes[p, 0], nodes[p, 1], nodes[p, 2]
        x0, x1, x2 = _cross(a0, a1, a2, f_0, f_1, f_2)
        w0 = mom[p, 0] - (g_0 - x0)
        w1 = mom[p, 1] - (g_1 - x1)
        w2 = mom[p, 2] - (g_2 - x2)
        l2 = length[p] * length[p]
        q0, q1, q2 = _cross(w0, w1, w2, seg[p, 0], seg[p, 1], seg[p, 2])
        out[p, 0] += q0 / l2
        out[p, 1] += q1 / l2
        out[p, 2] += q2 / l2
        f_0 += out[p, 0]
        f_1 += out[p, 1]
        f_2 += out[p, 2]
        m0, m1, m2 = _cross(nodes[n, 0], nodes[n, 1], nodes[n, 2], out[p, 0], out[p, 1],
                            out[p, 2])
        g_0 += m0
        g_1 += m1
        g_2 += m2


@njit(cache=True)
def forces_direction_3d(nodes, forces, motor, axis, stiffness, ds, top, work):
    """work.d_forces = the derivative of the forces along the node direction work.d_nodes
    ((N + 1, 3), row 0 zero: the base is fixed), with the geometry, moments and ``forces``
    of :func:`forces_3d` at ``nodes``; motor = alpha M_b and axis (3,) the drive axis a.
    Rows above ``top`` (1-based node) are taken as zero: a direction at node j changes the
    forces of nodes 1 .. min(N, j + 2) only (M_0 reads t_0 and t_1: it moves with nodes 1,
    2 and acts on node 1).
    """
    n_seg = nodes.shape[0] - 1
    seg, length, tan, mom = work.seg, work.length, work.tangent, work.moment
    dn, dseg, dlen, dtan, dmom, dout = (work.d_nodes, work.d_seg, work.d_length,
                                         work.d_tangent, work.d_moment, work.d_forces)
    last = min(n_seg, top + 1)  # segments and joints beyond it see no change
    for n in range(last):
        for c in range(3):
            dseg[n, c] = dn[n + 1, c] - dn[n, c]
        dlen[n] = tan[n, 0] * dseg[n, 0] + tan[n, 1] * dseg[n, 1] + tan[n, 2] * dseg[n, 2]
        for c in range(3):
            dtan[n, c] = (dseg[n, c] - tan[n, c] * dlen[n]) / length[n]
    # M_0 = m (a - (a . u) u / |u|^2), u = (3 t_0 - t_1) / 2: dM_0 along du
    u0, u1, u2 = base_tangent_estimate(tan)
    du0, du1, du2 = base_tangent_estimate(dtan)
    uu = u0 * u0 + u1 * u1 + u2 * u2
    au = (axis[0] * u0 + axis[1] * u1 + axis[2] * u2) / uu
    dau = ((axis[0] * du0 + axis[1] * du1 + axis[2] * du2)
           - 2.0 * au * (u0 * du0 + u1 * du1 + u2 * du2)) / uu
    dmom[0, 0] = -motor * (dau * u0 + au * du0)
    dmom[0, 1] = -motor * (dau * u1 + au * du1)
    dmom[0, 2] = -motor * (dau * u2 + au * du2)
    for j in range(1, last):
        u0, u1, u2 = tan[j - 1, 0], tan[j - 1, 1], tan[j - 1, 2]
        v0, v1, v2 = tan[j, 0], tan[j, 1], tan[j, 2]
        du0, du1, du2 = dtan[j - 1, 0], dtan[j - 1, 1], dtan[j - 1, 2]
        dv0, dv1, dv2 = dtan[j, 0], dtan[j, 1], dtan[j, 2]
        c0, c1, c2 = _cross(u0, u1, u2, v0, v1, v2)
        a0, a1, a2 = _cross(du0, du1, du2, v0, v1, v2)
        b0, b1, b2 = _cross(u0, u1, u2, dv0, dv1, dv2)
        dc0, dc1, dc2 = a0 + b0, a1 + b1, a2 + b2
        co = u0 * v0 + u1 * v1 + u2 * v2
        dco = du0 * v0 + du1 * v1 + du2 * v2 + u0 * dv0 + u1 * dv1 + u2 * dv2
        s = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        g = bend_factor(s, co)
        h1, h2 = bend_factor_slope(s, co, g)
        dg = h1 * (c0 * dc0 + c1 * dc1 + c2 * dc2) + h2 * dco
        dmom[j, 0] = -(g * dc0 + dg * c0) / ds
        dmom[j, 1] = -(g * dc1 + dg * c1) / ds
        dmom[j, 2] = -(g * dc2 + dg * c2) / ds
    top = min(top, n_seg)
    # tension part of rows 1 .. top
    for n in range(1, top + 1):
        p = n - 1
        strain_p = (length[p] - ds) / ds
        if n < n_seg:
            cos_joint = tan[n, 0] * tan[p, 0] + tan[n, 1] * tan[p, 1] + tan[n, 2] * tan[p, 2]
            dcos = (dtan[n, 0] * tan[p, 0] + dtan[n, 1] * tan[p, 1] + dtan[n, 2] * tan[p, 2]
                    + tan[n, 0] * dtan[p, 0] + tan[n, 1] * dtan[p, 1] + tan[n, 2] * dtan[p, 2])
            strain_n = (length[n] - ds) / ds
            coef = -stiffness * (-strain_n * cos_joint + strain_p)
            dcoef = -stiffness * (-(dlen[n] / ds) * cos_joint - strain_n * dcos
                                  + dlen[p] / ds)
        else:
            coef = -stiffness * strain_p
            dcoef = -stiffness * dlen[p] / ds
        for c in range(3):
            dout[p, c] = dcoef * tan[p, c] + coef * dtan[p, c]
    # the tip-down sweep, differentiated; the totals of the rows above top do not move
    f_0 = f_1 = f_2 = 0.0
    g_0 = g_1 = g_2 = 0.0
    for n in range(n_seg, top, -1):
        p = n - 1
        f_0 += forces[p, 0]
        f_1 += forces[p, 1]
        f_2 += forces[p, 2]
        m0, m1, m2 = _cross(nodes[n, 0], nodes[n, 1], nodes[n, 2], forces[p, 0],
                            forces[p, 1], forces[p, 2])
        g_0 += m0
        g_1 += m1
        g_2 += m2
    df_0 = df_1 = df_2 = 0.0
    dg_0 = dg_1 = dg_2 = 0.0
    for n in range(top, 0, -1):
        p = n - 1
        a0, a1, a2 = nodes[p, 0], nodes[p, 1], nodes[p, 2]
        da0, da1, da2 = dn[p, 0], dn[p, 1], dn[p, 2]
        x0, x1, x2 = _cross(a0, a1, a2, f_0, f_1, f_2)
        w0 = mom[p, 0] - (g_0 - x0)
        w1 = mom[p, 1] - (g_1 - x1)
        w2 = mom[p, 2] - (g_2 - x2)
        y0, y1, y2 = _cross(da0, da1, da2, f_0, f_1, f_2)
        z0, z1, z2 = _cross(a0, a1, a2, df_0, df_1, df_2)
        dw0 = dmom[p, 0] - (dg_0 - y0 - z0)
        dw1 = dmom[p, 1] - (dg_1 - y1 - z1)
        dw2 = dmom[p, 2] - (dg_2 - y2 - z2)
        l2 = length[p] * length[p]
        q0, q1, q2 = _cross(w0, w1, w2, seg[p, 0], seg[p, 1], seg[p, 2])
        e0, e1, e2 = _cross(dw0, dw1, dw2, seg[p, 0], seg[p, 1], seg[p, 2])
        k0, k1, k2 = _cross(w0, w1, w2, dseg[p, 0], dseg[p, 1], dseg[p, 2])
        shrink = 2.0 * dlen[p] / (length[p] * l2)
        dout[p, 0] += (e0 + k0) / l2 - q0 * shrink
        dout[p, 1] += (e1 + k1) / l2 - q1 * shrink
        dout[p, 2] += (e2 + k2) / l2 - q2 * shrink
        fp0, fp1, fp2 = forces[p, 0], forces[p, 1], forces[p, 2]
        f_0 += fp0
        f_1 += fp1
        f_2 += fp2
        df_0 += dout[p, 0]
        df_1 += dout[p, 1]
        df_2 += dout[p, 2]
        m0, m1, m2 = _cross(nodes[n, 0], nodes[n, 1], nodes[n, 2], fp0, fp1, fp2)
        g_0 += m0
        g_1 += m1
        g_2 += m2
        r0, r1, r2 = _cross(dn[n, 0], dn[n, 1], dn[n, 2], fp0, fp1, fp2)
        s0, s1, s2 = _cross(nodes[n, 0], nodes[n, 1], nodes[n, 2], dout[p, 0], dout[p, 1],
                            dout[p, 2])
        dg_0 += r0 + s0
        dg_1 += r1 + s1
        dg_2 += r2 + s2


@njit(cache=True)
def forces_jacobian_3d(nodes, alpha, base_moment, axis, stiffness, ds, work, forces, jac):
    """Forces (as :func:`forces_3d`) and their exact Jacobian for the free nodes.

    jac : (3N, 3N); jac[3(n-1) + c, 3(m-1) + d] = d f_n[c] / d r_m[d], n, m = 1..N.
    Column by column: the forward-mode derivative along each coordinate of each free node
    (:func:`forces_direction_3d`), O(N) each, so O(N^2) in all.
    """
    n_seg = nodes.shape[0] - 1
    forces_3d(nodes, alpha, base_moment, axis, stiffness, ds, work, forces)
    jac[:, :] = 0.0
    work.d_nodes[:, :] = 0.0
    for m in range(1, n_seg + 1):
        top = min(n_seg, m + 2)
        for d in range(3):
            work.d_nodes[m, d] = 1.0
            forces_direction_3d(nodes, forces, alpha * base_moment, axis, stiffness, ds,
                                top, work)
            work.d_nodes[m, d] = 0.0
            col = 3 * (m - 1) + d
            for p in range(top):
                for c in range(3):
                    jac[3 * p + c, col] = work.d_forces[p, c]


@njit(cache=True, inline="always")
def _fill_nodes(system, y, nodes):
    n = system.n_segments
    for k in range(system.n_filaments):
        for c in range(3):
            nodes[k, 0, c] = system.base[k, c]
        for j in range(n):
            for c in range(3):
                nodes[k, j + 1, c] = y[3 * (k * n + j) + c]


@njit(cache=True)
def system_forces_3d(system, work, alpha, y):
    """work.forces (F * N, 3) = the node forces at state y."""
    n = system.n_segments
    _fill_nodes(system, y, work.nodes)
    for k in range(system.n_filaments):
        forces_3d(work.nodes[k], alpha[k], system.base_moment[k], system.drive_axis[k],
                  system.stiffness, system.ds, work, work.forces[k * n:(k + 1) * n])


@njit(cache=True)
def rhs_3d(system, work, alpha, y, out):
    """out = dy/dt = M(y) f(y; alpha); y and out shape (F * N * 3,)."""
    system_forces_3d(system, work, alpha, y)
    mobility_product_3d(system.kernel, system.coupling, y.reshape((-1, 3)), work.forces,
                        system.eps, system.n_segments, out.reshape((-1, 3)))


@njit(cache=True)
def force_jacobians_3d(system, work, alpha, y):
    """work.nodes, work.forces f(y) and work.jac_forces (F, 3N, 3N), the exact J_f."""
    n = system.n_segments
    _fill_nodes(system, y, work.nodes)
    for k in range(system.n_filaments):
        forces_jacobian_3d(work.nodes[k], alpha[k], system.base_moment[k],
                           system.drive_axis[k], system.stiffness, system.ds, work,
                           work.forces[k * n:(k + 1) * n], work.jac_forces[k])


@njit(cache=True)
def rhs_and_jacobian_3d(system, work, alpha, y, f_out, jac_out):
    """f_out = M f and jac_out = M J_f (3FN, 3FN) at y: the mobility frozen, J_f exact."""
    force_jacobians_3d(system, work, alpha, y)
    mobility_matrix_3d(system.kernel, system.coupling, y.reshape((-1, 3)), system.eps,
                       system.n_segments, work.mobility)
    apply_mobility_3d(system, work, f_out, jac_out)


@njit(cache=True)
def apply_mobility_3d(system, work, f_out, jac_out):
    """jac_out = M J_f and f_out = M f from the M in work.mobility and the f, J_f in
    work.forces, work.jac_forces (J_f block diagonal by filament)."""
    m = 3 * system.n_segments
    for k in range(system.n_filaments):
        copy_block(jac_out, 0, k * m, np.dot(
            np.ascontiguousarray(work.mobility[:, k * m:(k + 1) * m]), work.jac_forces[k]))
    f = work.forces.reshape(-1)
    for i in range(f_out.shape[0]):
        acc = 0.0
        for j in range(f.shape[0]):
            acc += work.mobility[i, j] * f[j]
        f_out[i] = acc


@njit(cache=True)
def rhs_and_block_jacobian_3d(system, work, alpha, y, blocks, f_out, jac_out):
    """f_out = M f and the filament blocks M_kk J_k of A (the rest of jac_out untouched)
    when ``blocks`` are the filaments' (:func:`filament_blocks_3d`); other blocks get the
    dense A of :func:`rhs_and_jacobian_3d`."""
    nf = system.n_filaments
    n = system.n_segments
    m = 3 * n
    if not blocks_are_per_filament(blocks, nf, m):
        rhs_and_jacobian_3d(system, work, alpha, y, f_out, jac_out)
        return
    force_jacobians_3d(system, work, alpha, y)
    pos = y.reshape((-1, 3))
    for k in range(nf):
        mobility_matrix_3d(system.kernel, system.coupling, pos[k * n:(k + 1) * n],
                           system.eps, n, work.filament_mobility)
        copy_block(jac_out, k * m, k * m, np.dot(work.filament_mobility, work.jac_forces[k]))
    mobility_product_3d(system.kernel, system.coupling, pos, work.forces, system.eps, n,
                        f_out.reshape((-1, 3)))


@njit(cache=True, inline="always")
def _node(system, y, k, j):
    """Node j (0 = the base) of filament k as (x, y, z)."""
    if j == 0:
        return system.base[k, 0], system.base[k, 1], system.base[k, 2]
    i = 3 * (k * system.n_segments + j - 1)
    return y[i], y[i + 1], y[i + 2]


@njit(cache=True, inline="always")
def _clamp01(v):
    return min(1.0, max(0.0, v))


@njit(cache=True)
def segment_distance_3d(p0, p1, p2, q0, q1, q2, r0, r1, r2, s0, s1, s2):
    """Distance between the segments pq and rs in 3D (closest points, clamped)."""
    d1 = (q0 - p0, q1 - p1, q2 - p2)
    d2 = (s0 - r0, s1 - r1, s2 - r2)
    w = (p0 - r0, p1 - r1, p2 - r2)
    a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
    e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
    f = d2[0] * w[0] + d2[1] * w[1] + d2[2] * w[2]
    c = d1[0] * w[0] + d1[1] * w[1] + d1[2] * w[2]
    b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
    denom = a * e - b * b
    s = _clamp01((b * f - c * e) / denom) if denom > 1e-14 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = _clamp01(-c / a)
    elif t > 1.0:
        t = 1.0
        s = _clamp01((b - c) / a)
    return np.sqrt((w[0] + s * d1[0] - t * d2[0]) ** 2 + (w[1] + s * d1[1] - t * d2[1]) ** 2
                   + (w[2] + s * d1[2] - t * d2[2]) ** 2)


@njit(cache=True)
def geometry_check_3d(system, y, min_gap):
    """(code, k, j, k2, j2, value) as :func:`.system.geometry_check`, in 3D."""
    n = system.n_segments
    nf = system.n_filaments
    if system.wall:
        for k in range(nf):
            for j in range(n):
                z = y[3 * (k * n + j) + 2]
                if z < 0.0:
                    return BELOW_WALL, k, j + 1, -1, -1, z
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(nf):
        for k2 in range(k + 1, nf):
            for c in range(3):
                lo[c] = hi[c] = system.base[k2, c]
            for j2 in range(1, n + 1):
                pt = _node(system, y, k2, j2)
                for c in range(3):
                    lo[c] = min(lo[c], pt[c])
                    hi[c] = max(hi[c], pt[c])
            for j in range(n):
                a = _node(system, y, k, j)
                b = _node(system, y, k, j + 1)
                outside = False
                for c in range(3):
                    if (max(a[c], b[c]) < lo[c] - min_gap
                            or min(a[c], b[c]) > hi[c] + min_gap):
                        outside = True
                if outside:
                    continue
                for j2 in range(n):
                    r = _node(system, y, k2, j2)
                    s = _node(system, y, k2, j2 + 1)
                    gap = segment_distance_3d(a[0], a[1], a[2], b[0], b[1], b[2],
                                              r[0], r[1], r[2], s[0], s[1], s[2])
                    if gap < min_gap:
                        return CONTACT, k, j, k2, j2, gap
    return GEOMETRY_OK, -1, -1, -1, -1, 0.0


@njit(cache=True)
def max_strain_3d(system, y):
    """max over filaments and segments of | |dr_n| - ds | / ds (inf if y is not finite)."""
    n = system.n_segments
    worst = 0.0
    for k in range(system.n_filaments):
        for j in range(n):
            a = _node(system, y, k, j)
            b = _node(system, y, k, j + 1)
            length = np.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 + (b[2] - a[2]) ** 2)
            e = abs(length - system.ds) / system.ds
            if not (e <= worst):  # also catches NaN
                worst = e if e == e else np.inf
    return worst


@njit(cache=True)
def admissible_3d(system, y, strain_bound):
    """A valid state: finite, bounded, strain <= strain_bound, above the wall, apart."""
    if not (positions_bounded(y, POSITION_BOUND) and max_strain_3d(system, y) <= strain_bound):
        return False
    return geometry_check_3d(system, y, CONTACT_GAP_EPS * system.eps)[0] == GEOMETRY_OK


def failure_reason_3d(system: Filament3DSystem, y: np.ndarray, strain_bound: float) -> str:
    """Why :func:`admissible_3d` refused y, in words (filaments and nodes 1-based)."""
    y = np.ascontiguousarray(y, dtype=float)
    strain = max_strain_3d(system, y)
    if not (positions_bounded(y, POSITION_BOUND) and np.isfinite(strain)):
        return f"the state left |r| < {POSITION_BOUND:g} or stopped being finite"
    if strain > strain_bound:
        return f"segment strain reached {strain:.3g} (> max_strain={strain_bound:g})"
    gap = CONTACT_GAP_EPS * system.eps
    code, k, j, k2, j2, value = geometry_check_3d(system, y, gap)
    if code == BELOW_WALL:
        i = 3 * (k * system.n_segments + j - 1)
        return (f"node {j} of filament {k + 1} is below the wall (z = {value:.3g} at "
                f"(x, y) = ({y[i]:.3g}, {y[i + 1]:.3g}))")
    if code == CONTACT:
        i = 3 * (k * system.n_segments + j)
        return (f"filaments {k + 1} and {k2 + 1} touch or cross: segment {j + 1} of "
                f"filament {k + 1} and segment {j2 + 1} of filament {k2 + 1} are "
                f"{value:.4g} apart (< {CONTACT_GAP_EPS:g} eps = {gap:.4g}) near "
                f"(x, y, z) = ({y[i]:.3g}, {y[i + 1]:.3g}, {y[i + 2]:.3g}); nodes "
                + contact_nodes_text(np.asarray(system.base), y, system.n_segments,
                                     ((k, j), (k2, j2)), "x, y, z"))
    return "the state is admissible"


@njit(cache=True)
def base_angles_3d(system, y, out):
    """theta_b = arcsin(t_0 . b) of every filament, out shape (F,)."""
    n = system.n_segments
    for k in range(system.n_filaments):
        d0 = y[3 * k * n] - system.base[k, 0]
        d1 = y[3 * k * n + 1] - system.base[k, 1]
        d2 = y[3 * k * n + 2] - system.base[k, 2]
        b = system.beat_direction[k]
        out[k] = np.arcsin((d0 * b[0] + d1 * b[1] + d2 * b[2])
                           / np.sqrt(d0 * d0 + d1 * d1 + d2 * d2))


@njit(cache=True)
def switch_functions_3d(system, alpha, y, out):
    """g_k(y, alpha) = alpha_k (theta_b,k - target_k); filament k flips when out[k] >= 0."""
    base_angles_3d(system, y, out)
    for k in range(system.n_filaments):
        target = system.theta_right[k] if alpha[k] > 0 else system.theta_left[k]
        out[k] = alpha[k] * (out[k] - target)


def node_forces_3d(system: Filament3DSystem, y: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """The node forces f (F * N, 3) on the fluid at state y (F N 3,) and mode alpha (F,)."""
    work = make_work_3d(system)
    system_forces_3d(system, work, np.ascontiguousarray(alpha, dtype=float),
                     np.ascontiguousarray(y, dtype=float))
    return work.forces.copy()


def mobility_3d(system: Filament3DSystem, y: np.ndarray) -> np.ndarray:
    """The dense mobility M(y) (3FN, 3FN) the problem applies (unknowns as y)."""
    out = np.empty((y.size, y.size))
    mobility_matrix_3d(system.kernel, system.coupling,
                       np.ascontiguousarray(y, dtype=float).reshape(-1, 3), system.eps,
                       system.n_segments, out)
    return out


problem.register(Filament3DSystem, problem.ProblemFunctions(
    rhs=rhs_3d, rhs_and_jacobian=rhs_and_jacobian_3d,
    switch_functions=switch_functions_3d, admissible=admissible_3d,
    make_work=make_work_3d, failure_reason=failure_reason_3d,
    rhs_and_block_jacobian=rhs_and_block_jacobian_3d, jacobian_blocks=filament_blocks_3d,
))


def check(scene) -> None:
    """ParameterError (one line) for a scene the 3D problem cannot represent: it has the
    literal model's mechanics and node Stokeslets only (docs/model.md §10)."""
    if (scene.stokeslets != "nodes" or scene.tension != "penalty"
            or scene.switch_arclength is not None or scene.wall_mobility != "images"
            or scene.motor_length > 0):
        raise ParameterError("the 3D filament problem works with stokeslets = nodes, tension "
                             "= penalty, wall mobility = images, no switch arclength and no "
                             "motor length (the literal preset's mechanics)")


def build_system(scene) -> Filament3DSystem:
    """The compiled-system parameters of a validated scene in 3D."""
    fields = scene.planar_fields()
    fs = scene.filaments
    axes = np.array([drive_axis_unit(f.drive_axis) for f in fs], dtype=float)
    beat = np.cross(axes, [0.0, 0.0, 1.0])
    fields["base"] = np.array([[f.base_x, f.base_y, scene.base_height] for f in fs],
                              dtype=float)
    return Filament3DSystem(**fields, drive_axis=axes,
                            beat_direction=beat / np.linalg.norm(beat, axis=1)[:, None])


def drive_axis_unit(axis) -> np.ndarray:
    """The unit drive axis (3,) of a filament's ``drive_axis`` (ParameterError unless it is
    three finite numbers, not all zero, parallel to the wall)."""
    a = np.asarray(axis, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or a[2] != 0.0 or not np.any(a):
        raise ParameterError(f"drive axis must be three finite numbers (ax, ay, 0) parallel "
                             f"to the wall and not all zero, got {axis!r}")
    return a / np.linalg.norm(a)


def start_nodes(scene) -> tuple[np.ndarray, np.ndarray]:
    """(y0 (F N 3,), alpha0 (F,)): each filament as in :meth:`Scene.initial_state`, its
    segments turned out of the beat plane towards the drive axis a by its ``lean``:
    t_j = cos(lean) (sin theta_j b + cos theta_j e3) + sin(lean) a."""
    n, ds = scene.n_segments, scene.ds
    y = np.empty((scene.n_filaments, n, 3))
    alpha = np.empty(scene.n_filaments)
    e3 = np.array([0.0, 0.0, 1.0])
    for k, f in enumerate(scene.filaments):
        tilt, a = f.initial_tilt_alpha()
        angles = tilt + f.curvature * ds * np.arange(n)
        if f.segment_angles is not None:
            angles = np.asarray(f.segment_angles, dtype=float)
        axis = drive_axis_unit(f.drive_axis)
        beat = np.cross(axis, e3)
        beat /= np.linalg.norm(beat)
        t = (math.cos(f.lean) * (np.sin(angles)[:, None] * beat + np.cos(angles)[:, None] * e3)
             + math.sin(f.lean) * axis)
        base = np.array([f.base_x, f.base_y, scene.base_height])
        y[k] = base + ds * np.cumsum(t, axis=0)
        alpha[k] = a
    return y.ravel(), alpha
