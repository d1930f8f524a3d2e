"""Planar filament forces of MODEL.md section 3, and their exact Jacobian.

A filament has nodes r_0 .. r_N in the x-z plane (columns (x, z)); r_0 is the fixed base.
Segment n joins r_n to r_{n+1}; theta_n = atan2(dx_n, dz_n) is its angle from the wall normal
(positive towards +x). With B = 1 (units of MODEL.md section 1):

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


@njit(cache=True)
def planar_forces(nodes, alpha, base_moment, stiffness, ds, out):
    """Forces exerted on the fluid by nodes 1..N of one filament.

    nodes : float64 array, shape (N + 1, 2); nodes[0] is the base
    alpha : +1.0 or -1.0, the switch state; base_moment : M_b
    out   : float64 array, shape (N, 2); out[n - 1] is f_n
    """
    n_seg = nodes.shape[0] - 1
    # segment geometry, reused by the backward sweep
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


@njit(cache=True)
def planar_forces_jacobian(nodes, alpha, base_moment, stiffness, ds, forces, jac):
    """Forces (as :func:`planar_forces`) and their Jacobian with respect to free nodes.

    jac : float64 array, shape (2N, 2N); jac[2(n-1) + c, 2(m-1) + d] = d f_n[c] / d r_m[d]
    for n, m = 1..N and c, d in (x, z).
    """
    n_seg = nodes.shape[0] - 1
    nv = 2 * n_seg
    dx = np.empty(n_seg)
    dz = np.empty(n_seg)
    length = np.empty(n_seg)
    strain = np.empty(n_seg)
    theta = np.empty(n_seg)
    # gradients with respect to the 2N free coordinates
    g_dx = np.zeros((n_seg, nv))
    g_dz = np.zeros((n_seg, nv))
    g_len = np.empty((n_seg, nv))
    g_theta = np.empty((n_seg, nv))
    for n in range(n_seg):
        dx[n] = nodes[n + 1, 0] - nodes[n, 0]
        dz[n] = nodes[n + 1, 1] - nodes[n, 1]
        length[n] = np.sqrt(dx[n] * dx[n] + dz[n] * dz[n])
        strain[n] = (length[n] - ds) / ds
        theta[n] = np.arctan2(dx[n], dz[n])
        # d_n = r_{n+1} - r_n; free node k sits at columns 2(k-1), 2(k-1)+1
        g_dx[n, 2 * n] = 1.0
        g_dz[n, 2 * n + 1] = 1.0
        if n >= 1:
            g_dx[n, 2 * (n - 1)] = -1.0
            g_dz[n, 2 * (n - 1) + 1] = -1.0
        l2 = length[n] * length[n]
        for v in range(nv):
            g_len[n, v] = (dx[n] * g_dx[n, v] + dz[n] * g_dz[n, v]) / length[n]
            g_theta[n, v] = (dz[n] * g_dx[n, v] - dx[n] * g_dz[n, v]) / l2
    g_fx = np.empty(nv)
    g_fz = np.empty(nv)
    g_tpx = np.empty(nv)
    g_tpz = np.empty(nv)
    g_coef = np.empty(nv)
    # tension part
    for n in range(1, n_seg + 1):
        lp = length[n - 1]
        tpx = dx[n - 1] / lp
        tpz = dz[n - 1] / lp
        for v in range(nv):
            g_tpx[v] = (g_dx[n - 1, v] - tpx * g_len[n - 1, v]) / lp
            g_tpz[v] = (g_dz[n - 1, v] - tpz * g_len[n - 1, v]) / lp
        if n < n_seg:
            ln = length[n]
            tnx = dx[n] / ln
            tnz = dz[n] / ln
            cos_joint = tnx * tpx + tnz * tpz
            coef = -stiffness * (-strain[n] * cos_joint + strain[n - 1])
            for v in range(nv):
                g_tnx = (g_dx[n, v] - tnx * g_len[n, v]) / ln
                g_tnz = (g_dz[n, v] - tnz * g_len[n, v]) / ln
                g_cos = g_tnx * tpx + tnx * g_tpx[v] + g_tnz * tpz + tnz * g_tpz[v]
                g_coef[v] = -stiffness * (
                    -(g_len[n, v] / ds) * cos_joint - strain[n] * g_cos + g_len[n - 1, v] / ds
                )
        else:
            coef = -stiffness * strain[n - 1]
            for v in range(nv):
                g_coef[v] = -stiffness * g_len[n - 1, v] / ds
        forces[n - 1, 0] = coef * tpx
        forces[n - 1, 1] = coef * tpz
        for v in range(nv):
            jac[2 * (n - 1), v] = g_coef[v] * tpx + coef * g_tpx[v]
            jac[2 * (n - 1) + 1, v] = g_coef[v] * tpz + coef * g_tpz[v]
    # moment balance from the tip down, with its tangent
    total_fx = 0.0
    total_fz = 0.0
    total_moment = 0.0
    g_total_fx = np.zeros(nv)
    g_total_fz = np.zeros(nv)
    g_total_moment = np.zeros(nv)
    for n in range(n_seg, 0, -1):
        if n == 1:
            joint_moment = alpha * base_moment
        else:
            joint_moment = -(theta[n - 1] - theta[n - 2]) / ds
        ax = nodes[n - 1, 0]
        az = nodes[n - 1, 1]
        above = total_moment - (az * total_fx - ax * total_fz)
        l2 = length[n - 1] * length[n - 1]
        lever = (joint_moment - above) / l2
        fx = forces[n - 1, 0] + lever * dz[n - 1]
        fz = forces[n - 1, 1] - lever * dx[n - 1]
        for v in range(nv):
            g_joint = 0.0 if n == 1 else -(g_theta[n - 1, v] - g_theta[n - 2, v]) / ds
            # r_{n-1} is free only for n >= 2
            g_ax = 1.0 if (n >= 2 and v == 2 * (n - 2)) else 0.0
            g_az = 1.0 if (n >= 2 and v == 2 * (n - 2) + 1) else 0.0
            g_above = g_total_moment[v] - (
                g_az * total_fx + az * g_total_fx[v] - g_ax * total_fz - ax * g_total_fz[v]
            )
            g_lever = (g_joint - g_above) / l2 - 2.0 * lever * g_len[n - 1, v] / length[n - 1]
            g_fx[v] = jac[2 * (n - 1), v] + g_lever * dz[n - 1] + lever * g_dz[n - 1, v]
            g_fz[v] = jac[2 * (n - 1) + 1, v] - g_lever * dx[n - 1] - lever * g_dx[n - 1, v]
        forces[n - 1, 0] = fx
        forces[n - 1, 1] = fz
        rx = nodes[n, 0]
        rz = nodes[n, 1]
        for v in range(nv):
            jac[2 * (n - 1), v] = g_fx[v]
            jac[2 * (n - 1) + 1, v] = g_fz[v]
            g_rx = 1.0 if v == 2 * (n - 1) else 0.0
            g_rz = 1.0 if v == 2 * (n - 1) + 1 else 0.0
            g_total_moment[v] += g_rz * fx + rz * g_fx[v] - g_rx * fz - rx * g_fz[v]
            g_total_fx[v] += g_fx[v]
            g_total_fz[v] += g_fz[v]
        total_fx += fx
        total_fz += fz
        total_moment += rz * fx - rx * fz


@njit(cache=True)
def base_angle(nodes):
    """theta_b = arcsin(t_0 . e1) of MODEL.md section 2, nodes shape (N + 1, 2)."""
    dx = nodes[1, 0] - nodes[0, 0]
    dz = nodes[1, 1] - nodes[0, 1]
    return np.arcsin(dx / np.sqrt(dx * dx + dz * dz))


def bending_energy(nodes: np.ndarray, ds: float) -> float:
    """Discrete bending energy sum_n (theta_n - theta_{n-1})^2 / (2 ds) (B = 1)."""
    d = np.diff(np.asarray(nodes, dtype=float), axis=0)
    theta = np.arctan2(d[:, 0], d[:, 1])
    return float(np.sum(np.diff(theta) ** 2) / (2.0 * ds))
