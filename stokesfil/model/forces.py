"""Planar filament forces of docs/model.md §3, and their exact Jacobian.

A filament has nodes r_0 .. r_N in the x-z plane (columns (x, z)); r_0 is the fixed base.
Segment n joins r_n to r_{n+1}; theta_n = atan2(dx_n, dz_n) is its angle from the wall normal
(positive towards +x). With B = 1 (units of docs/model.md §1):

  moments (y-components)   M_0 = alpha M_b,  M_n = -(theta_n - theta_{n-1}) / ds
  tension, n < N           f_n^par = -K [-e_n (t_n . t_{n-1}) + e_{n-1}] t_{n-1}
  tension, n = N           f_N^par = -K e_{N-1} t_{N-1}
  moment balance           f_n^perp = [M_{n-1} - sum_{m>n} (r_m - r_{n-1}) x f_m] x dr_{n-1}
                                       / |dr_{n-1}|^2, from the tip down

with e_n = (|dr_n| - ds)/ds. For planar vectors (M e2) x (dx, dz) = M (dz, -dx) and
(a x f) . e2 = a_z f_x - a_x f_z. The sum over m > n is carried as a running total force and a
running moment about the origin, so the whole force evaluation is O(N).

``planar_forces_jacobian`` differentiates the same recursion exactly (forward-mode, line by
line), so semi-implicit integrators get the true elastic Jacobian, not a finite difference.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below


@njit(cache=True, inline="always")
def _segment_geometry(nodes, ds):
    """(dx, dz, length, strain, theta) of the N segments, each shape (N,)."""
    n_seg = nodes.shape[0] - 1
    dx = np.empty(n_seg)
    dz = np.empty(n_seg)
    length = np.empty(n_seg)
    strain = np.empty(n_seg)
    theta = np.empty(n_seg)
    for n in range(n_seg):
        dx[n] = nodes[n + 1, 0] - nodes[n, 0]
        dz[n] = nodes[n + 1, 1] - nodes[n, 1]
        length[n] = np.sqrt(dx[n] * dx[n] + dz[n] * dz[n])
        strain[n] = (length[n] - ds) / ds
        theta[n] = np.arctan2(dx[n], dz[n])
    return dx, dz, length, strain, theta


@njit(cache=True)
def planar_forces(nodes, alpha, base_moment, stiffness, ds, out):
    """Forces exerted on the fluid by nodes 1..N of one filament.

    nodes : float64 array, shape (N + 1, 2); nodes[0] is the base
    alpha : +1.0 or -1.0, the switch state; base_moment : M_b
    out   : float64 array, shape (N, 2); out[n - 1] is f_n
    """
    n_seg = nodes.shape[0] - 1
    # segment geometry, reused by the backward sweep
    dx, dz, length, strain, theta = _segment_geometry(nodes, ds)
    # tension part
    for n in range(1, n_seg + 1):
        tpx = dx[n - 1] / length[n - 1]
        tpz = dz[n - 1] / length[n - 1]
        if n < n_seg:
            cos_joint = (dx[n] * tpx + dz[n] * tpz) / length[n]
            coef = -stiffness * (-strain[n] * cos_joint + strain[n - 1])
        else:
            coef = -stiffness * strain[n - 1]
        out[n - 1, 0] = coef * tpx
        out[n - 1, 1] = coef * tpz
    # moment balance from the tip down
    total_fx = 0.0
    total_fz = 0.0
    total_moment = 0.0  # sum_{m>n} r_m x f_m (y-component)
    for n in range(n_seg, 0, -1):
        if n == 1:
            joint_moment = alpha * base_moment
        else:
            joint_moment = -(theta[n - 1] - theta[n - 2]) / ds
        ax = nodes[n - 1, 0]
        az = nodes[n - 1, 1]
        # sum_{m>n} (r_m - r_{n-1}) x f_m
        above = total_moment - (az * total_fx - ax * total_fz)
        lever = (joint_moment - above) / (length[n - 1] * length[n - 1])
        fx = out[n - 1, 0] + lever * dz[n - 1]
        fz = out[n - 1, 1] - lever * dx[n - 1]
        out[n - 1, 0] = fx
        out[n - 1, 1] = fz
        total_fx += fx
        total_fz += fz
        total_moment += nodes[n, 1] * fx - nodes[n, 0] * fz


@njit(cache=True, inline="always")
def _scatter_segment(row, seg, cx, cz):
    """Add d(row quantity)/d(d_seg) = (cx, cz) to the free-node columns of segment seg.

    d_seg = r_{seg+1} - r_seg: + at node seg + 1, - at node seg (the base, seg = 0, is fixed).
    Free node k sits at columns 2(k-1), 2(k-1)+1.
    """
    row[2 * seg] += cx
    row[2 * seg + 1] += cz
    if seg >= 1:
        row[2 * seg - 2] -= cx
        row[2 * seg - 1] -= cz


@njit(cache=True)
def planar_forces_jacobian(nodes, alpha, base_moment, stiffness, ds, forces, jac):
    """Forces (as :func:`planar_forces`) and their exact Jacobian for the free nodes.

    jac : float64 array, shape (2N, 2N); jac[2(n-1) + c, 2(m-1) + d] = d f_n[c] / d r_m[d]
    for n, m = 1..N and c, d in (x, z).

    Forward-mode differentiation of the same recursion, line by line. Segment quantities
    depend on two nodes only, so their derivatives are scattered as 2-vectors; only the
    running totals of the tip-down sweep are dense, and row n of them is non-zero from node
    n - 2 on, so the cost is about N^2 / 2 per total instead of N x 2N per quantity.
    """
    n_seg = nodes.shape[0] - 1
    nv = 2 * n_seg
    dx, dz, length, strain, theta = _segment_geometry(nodes, ds)
    tx = dx / length
    tz = dz / length
    jac[:, :] = 0.0
    # tension part: row n depends on segments n - 1 and n
    for n in range(1, n_seg + 1):
        p = n - 1
        lp = length[p]
        tpx, tpz = tx[p], tz[p]
        # d t_p / d d_p as rows (d/d dx, d/d dz)
        dtpx_x, dtpx_z = (1.0 - tpx * tpx) / lp, -tpx * tpz / lp
        dtpz_x, dtpz_z = -tpx * tpz / lp, (1.0 - tpz * tpz) / lp
        rx = jac[2 * p]
        rz = jac[2 * p + 1]
        if n < n_seg:
            ln = length[n]
            tnx, tnz = tx[n], tz[n]
            cos_joint = tnx * tpx + tnz * tpz
            coef = -stiffness * (-strain[n] * cos_joint + strain[p])
            # d cos / d d_n and d cos / d d_p
            dtnx_x, dtnx_z = (1.0 - tnx * tnx) / ln, -tnx * tnz / ln
            dtnz_x, dtnz_z = -tnx * tnz / ln, (1.0 - tnz * tnz) / ln
            dcn_x = dtnx_x * tpx + dtnz_x * tpz
            dcn_z = dtnx_z * tpx + dtnz_z * tpz
            dcp_x = tnx * dtpx_x + tnz * dtpz_x
            dcp_z = tnx * dtpx_z + tnz * dtpz_z
            # d coef / d d_n and d coef / d d_p (d strain / d d = t / ds)
            kn_x = -stiffness * (-(tnx / ds) * cos_joint - strain[n] * dcn_x)
            kn_z = -stiffness * (-(tnz / ds) * cos_joint - strain[n] * dcn_z)
            kp_x = -stiffness * (-strain[n] * dcp_x + tpx / ds)
            kp_z = -stiffness * (-strain[n] * dcp_z + tpz / ds)
            _scatter_segment(rx, n, kn_x * tpx, kn_z * tpx)
            _scatter_segment(rz, n, kn_x * tpz, kn_z * tpz)
        else:
            coef = -stiffness * strain[p]
            kp_x = -stiffness * tpx / ds
            kp_z = -stiffness * tpz / ds
        _scatter_segment(rx, p, kp_x * tpx + coef * dtpx_x, kp_z * tpx + coef * dtpx_z)
        _scatter_segment(rz, p, kp_x * tpz + coef * dtpz_x, kp_z * tpz + coef * dtpz_z)
        forces[p, 0] = coef * tpx
        forces[p, 1] = coef * tpz
    # moment balance from the tip down, with dense tangents of the running totals
    total_fx = 0.0
    total_fz = 0.0
    total_moment = 0.0
    g_total_fx = np.zeros(nv)
    g_total_fz = np.zeros(nv)
    g_total_moment = np.zeros(nv)
    g_lever = np.zeros(nv)
    for n in range(n_seg, 0, -1):
        p = n - 1  # the segment r_{n-1} -> r_n
        first = max(0, 2 * (n - 3))  # row n is zero left of node n - 2
        if n == 1:
            joint_moment = alpha * base_moment
        else:
            joint_moment = -(theta[p] - theta[p - 1]) / ds
        ax = nodes[p, 0]
        az = nodes[p, 1]
        above = total_moment - (az * total_fx - ax * total_fz)
        l2 = length[p] * length[p]
        lever = (joint_moment - above) / l2
        fx = forces[p, 0] + lever * dz[p]
        fz = forces[p, 1] - lever * dx[p]
        # g_lever = (g_joint - g_above) / l2 - 2 lever g_len / length
        for v in range(first, nv):
            g_above = g_total_moment[v] - az * g_total_fx[v] + ax * g_total_fz[v]
            g_lever[v] = -g_above / l2
        if n >= 2:
            # d above / d r_{n-1} (the lever arm origin): x -> +F_z, z -> -F_x
            g_lever[2 * (n - 2)] -= total_fz / l2
            g_lever[2 * (n - 2) + 1] += total_fx / l2
            # joint moment -(theta_p - theta_{p-1}) / ds; d theta / d d = (t_z, -t_x) / length
            _scatter_segment(g_lever, p, -tz[p] / (length[p] * ds * l2),
                             tx[p] / (length[p] * ds * l2))
            _scatter_segment(g_lever, p - 1, tz[p - 1] / (length[p - 1] * ds * l2),
                             -tx[p - 1] / (length[p - 1] * ds * l2))
        c = -2.0 * lever / length[p]
        _scatter_segment(g_lever, p, c * tx[p], c * tz[p])
        rx = jac[2 * p]
        rz = jac[2 * p + 1]
        for v in range(first, nv):
            rx[v] += g_lever[v] * dz[p]
            rz[v] -= g_lever[v] * dx[p]
            g_lever[v] = 0.0
        # lever * (d dz, -d dx) / d d_p
        _scatter_segment(rx, p, 0.0, lever)
        _scatter_segment(rz, p, -lever, 0.0)
        forces[p, 0] = fx
        forces[p, 1] = fz
        rnx = nodes[n, 0]
        rnz = nodes[n, 1]
        for v in range(first, nv):
            g_total_fx[v] += rx[v]
            g_total_fz[v] += rz[v]
            g_total_moment[v] += rnz * rx[v] - rnx * rz[v]
        # d (r_n x f_n) / d r_n: x -> -f_z, z -> +f_x
        g_total_moment[2 * p] -= fz
        g_total_moment[2 * p + 1] += fx
        total_fx += fx
        total_fz += fz
        total_moment += rnz * fx - rnx * fz


@njit(cache=True)
def base_angle(nodes):
    """theta_b = arcsin(t_0 . e1) of docs/model.md §2, nodes shape (N + 1, 2)."""
    dx = nodes[1, 0] - nodes[0, 0]
    dz = nodes[1, 1] - nodes[0, 1]
    return np.arcsin(dx / np.sqrt(dx * dx + dz * dz))


def bending_energy(nodes: np.ndarray, ds: float) -> float:
    """Discrete bending energy sum_n (theta_n - theta_{n-1})^2 / (2 ds) (B = 1)."""
    d = np.diff(np.asarray(nodes, dtype=float), axis=0)
    theta = np.arctan2(d[:, 0], d[:, 1])
    return float(np.sum(np.diff(theta) ** 2) / (2.0 * ds))
