"""A multirate remedy for the switch events of many filaments: ROS2 with local step
refinement (Savcenco, Hundsdorfer & Verwer, BIT 47, 2007), single-rate against multirate.

Why: on rows and carpets the switch events dominate the steps (91 % of bdf's steps on a
row of 16): after a filament flips, its own base transient needs small steps for a while,
and a single-rate method takes them for every filament. Keeping bdf's history across the
event did not help (reports/rows/restart.md): the small steps are set by the switched
filament's transient, not by the history. A multirate scheme lets the others keep their
step.

The scheme (one time slab [t, t + H] at a time):

1. A global ROS2 step of size H for every filament (the W-method of Verwer et al. 1999,
   gamma = 1 + 1/sqrt(2), order 2 for any W; W = I - gamma H A with A the filaments'
   diagonal blocks M_kk J_k, the block-Jacobi matrix bdf uses), with the embedded
   first-order estimate, scaled error per filament.
2. The filaments whose error exceeds 1 are *active*: the slab is recomputed for them alone
   with their own adaptive ROS2 sub-steps, the others (*inactive*) keeping the global
   result, their positions and forces linearly interpolated in time over the slab for the
   active filaments' mobility product (forces, not positions, are interpolated: the
   tension forces are stiff in the positions). A sub-step costs the active filaments' rows
   of the product (their nodes' velocities from every node's force) and their own blocks.
3. H is controlled by the inactive filaments' errors; when more than half of the filaments
   are active the slab is rejected as a single-rate step would be.

Switch events are located on the slab: a switch function that crossed zero at the slab's
end sends the slab back to the crossing time (regula falsi on g over the slab length, each
trial the whole slab with its refinement), and the filament flips at the slab's end; the
next slab starts with the step the smooth beat had. ``--single-rate`` runs the same code
with refinement off (every slab a global step, rejected when any filament's error
exceeds 1): the single-rate run the multirate one is measured against, with the same
callbacks and the same Python driver.

Work is counted in the units of the compiled single-rate methods: a full RHS (every node's
velocity), filament rows of the product (counted as |active| / n of a RHS), Jacobian blocks
and LUs of one filament block. The driver is Python (a few hundred us a slab on top of the
compiled kernels), so its wall times compare the two modes with each other, not with the
compiled integrators.

    python benchmarks/experiments/multirate.py --n 8 --T 3 --t-from 1.5 \
        --rtols 1e-3 3.16e-4 1e-4 3.16e-5 1e-5 --out reports/rows/multirate
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from numba import njit

from stokesfil.integrators import integrate
from stokesfil.integrators.linalg import PIVOT_DTYPE, lu_factor, lu_solve
from stokesfil.kernels.mobility import _product_row, planar_mobility_matrix
from stokesfil.model.forces import planar_forces
from stokesfil.model.scene import row_scene
from stokesfil.model.system import (
    force_jacobians,
    make_system_work,
    switch_functions,
    system_forces,
    system_rhs,
)

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 2.0


@njit(cache=True)
def _nodes_of(system, y, k, nodes):
    n = system.n_segments
    nodes[0, 0] = system.base[k, 0]
    nodes[0, 1] = system.base[k, 1]
    for j in range(n):
        nodes[j + 1, 0] = y[2 * (k * n + j)]
        nodes[j + 1, 1] = y[2 * (k * n + j) + 1]


@njit(cache=True)
def partial_rhs(system, work, alpha, y, given_forces, active, out):
    """out[rows of the active filaments] = their nodes' velocities: the active filaments'
    forces from y, every other filament's from given_forces (F N, 2); rows of inactive
    filaments untouched. y, out (2 F N,)."""
    n = system.n_segments
    nodes = work.nodes[0]
    forces = work.forces
    for k in range(system.n_filaments):
        if active[k]:
            _nodes_of(system, y, k, nodes)
            planar_forces(nodes, alpha[k], system.base_moment[k], system.stiffness, system.ds,
                          forces[k * n:(k + 1) * n])
        else:
            forces[k * n:(k + 1) * n] = given_forces[k * n:(k + 1) * n]
    f = forces.reshape(-1)
    total = y.shape[0] // 2
    for k in range(system.n_filaments):
        if active[k]:
            for i in range(k * n, (k + 1) * n):
                _product_row(system.kernel, system.coupling, y, f, system.eps, n, out, i, total)


@njit(cache=True)
def factor_blocks(system, work, alpha, y, active, gamma_h, lus, pivots):
    """LU of W_k = I - gamma_h M_kk J_k for every active filament k, at y (the forces of
    every filament are recomputed on the way: O(F N), negligible). Returns False on a
    singular block."""
    force_jacobians(system, work, alpha, y)
    n = system.n_segments
    m = 2 * n
    nodes = work.filament_nodes
    ok = True
    for k in range(system.n_filaments):
        if not active[k]:
            continue
        for j in range(n):
            nodes[j, 0] = y[2 * (k * n + j)]
            nodes[j, 1] = y[2 * (k * n + j) + 1]
        planar_mobility_matrix(system.kernel, system.coupling, nodes, system.eps, n,
                               work.filament_mobility)
        block = np.dot(work.filament_mobility, work.jac_forces[k])
        w = lus[k]
        for a in range(m):
            for b in range(m):
                w[a, b] = -gamma_h * block[a, b]
            w[a, a] += 1.0
        ok = ok and lu_factor(w, pivots[k])
    return ok


@njit(cache=True)
def solve_blocks(lus, pivots, active, m, rhs):
    """rhs <- W^-1 rhs on the active filaments' blocks (in place)."""
    for k in range(active.shape[0]):
        if active[k]:
            lu_solve(lus[k], pivots[k], rhs[k * m:(k + 1) * m])


class Counts:
    def __init__(self):
        self.slabs = self.rejected_slabs = self.substeps = self.rejected_substeps = 0
        self.rhs = 0.0  # full RHS equivalents
        self.blocks = 0  # Jacobian blocks formed (= LUs of one filament block)
        self.active_slabs = 0

    def as_dict(self):
        return {k: (round(float(v), 1) if isinstance(v, float) else int(v))
                for k, v in vars(self).items()}


class MultirateROS2:
    """The driver of the module docstring on a planar row scene."""

    def __init__(self, scene, rtol: float, atol: float, multirate: bool = True,
                 second_pass: bool = True):
        self.system = scene.system()
        self.work = make_system_work(self.system)
        y0, alpha0 = scene.initial_state()
        self.y, self.alpha = y0.copy(), alpha0.copy()
        self.nf, self.n = self.system.n_filaments, self.system.n_segments
        self.m = 2 * self.n
        self.rtol, self.atol, self.multirate = rtol, atol, multirate
        self.second_pass = second_pass
        self.lus = np.zeros((self.nf, self.m, self.m))
        self.pivots = np.zeros((self.nf, self.m), dtype=PIVOT_DTYPE)
        self.all = np.ones(self.nf, dtype=np.bool_)
        self.counts = Counts()
        self.events: list[tuple[float, int, float]] = []
        self.g = np.empty(self.nf)

    # -- pieces -------------------------------------------------------------------------
    def _full_rhs(self, y):
        out = np.empty_like(y)
        system_rhs(self.system, self.work, self.alpha, y, out)
        self.counts.rhs += 1.0
        return out, self.work.forces.copy()

    def _errors(self, err, y_old, y_new):
        scale = self.atol + self.rtol * np.maximum(np.abs(y_old), np.abs(y_new))
        e = (err / scale).reshape(self.nf, self.m)
        return np.sqrt(np.mean(e * e, axis=1))

    def _factor(self, y, active, h):
        ok = factor_blocks(self.system, self.work, self.alpha, y, active, GAMMA * h,
                           self.lus, self.pivots)
        self.counts.blocks += int(active.sum())
        if not ok:
            raise FloatingPointError("singular W block")

    def _global_step(self, t, y, h):
        """ROS2 over [t, t + h] for every filament: (y_new, per-filament errors, forces at
        the start)."""
        self._factor(y, self.all, h)
        f0, forces0 = self._full_rhs(y)
        k1 = f0.copy()
        solve_blocks(self.lus, self.pivots, self.all, self.m, k1)
        f1, _ = self._full_rhs(y + h * k1)
        k2 = f1 - 2.0 * k1
        solve_blocks(self.lus, self.pivots, self.all, self.m, k2)
        y_new = y + 1.5 * h * k1 + 0.5 * h * k2
        return y_new, self._errors(0.5 * h * (k1 + k2), y, y_new), forces0, k1

    def _refine(self, t, h_slab, y, y_glob, forces0, forces1, active, h_sub):
        """The active filaments recomputed over the slab with their own ROS2 sub-steps, the
        inactive ones linearly interpolated (positions and forces) between y, forces0 at t
        and y_glob, forces1 at t + h_slab. Returns (y_end, last accepted sub-step)."""
        frac_cost = active.sum() / self.nf
        idx = np.repeat(active, self.m)  # unknowns of the active filaments
        ya = y.copy()
        s, t_end = t, t + h_slab
        h = min(h_sub, h_slab)
        last_ok = h
        while s < t_end - 1e-14 * max(1.0, abs(t_end)):
            h = min(h, t_end - s)

            def state_at(tau, active_part):
                w = (tau - t) / h_slab
                full = (1.0 - w) * y + w * y_glob
                full[idx] = active_part
                return full, (1.0 - w) * forces0 + w * forces1

            y_s, f_s = state_at(s, ya[idx])
            self._factor(y_s, active, h)
            k1 = np.zeros_like(y)
            partial_rhs(self.system, self.work, self.alpha, y_s, f_s, active, k1)
            solve_blocks(self.lus, self.pivots, active, self.m, k1)
            y_2, f_2 = state_at(s + h, ya[idx] + h * k1[idx])
            f1 = np.zeros_like(y)
            partial_rhs(self.system, self.work, self.alpha, y_2, f_2, active, f1)
            self.counts.rhs += 2.0 * frac_cost
            k2 = f1 - 2.0 * k1
            solve_blocks(self.lus, self.pivots, active, self.m, k2)
            new_a = ya[idx] + 1.5 * h * k1[idx] + 0.5 * h * k2[idx]
            err = np.zeros_like(y)
            err[idx] = 0.5 * h * (k1[idx] + k2[idx])
            trial = ya.copy()
            trial[idx] = new_a
            e = self._errors(err, ya, trial)[active].max()
            fac = min(MAX_FACTOR, max(MIN_FACTOR, SAFETY * e ** -0.5)) if e > 0 else MAX_FACTOR
            if e <= 1.0:
                self.counts.substeps += 1
                ya = trial
                s += h
                last_ok = h
            else:
                self.counts.rejected_substeps += 1
            h *= fac
        out = y_glob.copy()
        out[idx] = ya[idx]
        return out, last_ok

    def _refine_fixed(self, t, h_slab, y, y_glob, forces0, forces1, active, substeps):
        """_refine with ``substeps`` equal sub-steps, none rejected (the order test)."""
        rtol, atol = self.rtol, self.atol
        self.rtol = self.atol = 1e300  # every sub-step accepted
        saved = (MAX_FACTOR, MIN_FACTOR)
        try:
            globals()["MAX_FACTOR"] = globals()["MIN_FACTOR"] = 1.0
            y_end, _ = self._refine(t, h_slab, y, y_glob, forces0, forces1, active,
                                    h_slab / substeps)
        finally:
            globals()["MAX_FACTOR"], globals()["MIN_FACTOR"] = saved
            self.rtol, self.atol = rtol, atol
        return y_end

    def _slab(self, t, y, h, h_sub):
        """One slab [t, t + h]: (accepted, y_end, factor for the next H, sub-step)."""
        y_glob, err, forces0, k1 = self._global_step(t, y, h)
        if not np.all(np.isfinite(y_glob)):
            return False, None, MIN_FACTOR, h_sub
        active = err > 1.0
        n_active = int(active.sum())
        if n_active and (not self.multirate or 2 * n_active > self.nf):
            e = float(err.max())
            return False, None, max(MIN_FACTOR, SAFETY * e ** -0.5), h_sub
        e_inactive = float(err[~active].max())
        fac = min(MAX_FACTOR, max(MIN_FACTOR, SAFETY * e_inactive ** -0.5)) \
            if e_inactive > 0 else MAX_FACTOR
        if not n_active:
            return True, y_glob, fac, h_sub
        system_forces(self.system, self.work, self.alpha, y_glob)
        forces1 = self.work.forces.copy()
        self.counts.active_slabs += 1
        y_end, h_sub = self._refine(t, h, y, y_glob, forces0, forces1, active,
                                    h_sub if h_sub > 0 else h / 8)
        if self.second_pass:
            y_end = self._inactive_pass(y, h, k1, y_end, ~active)
        return True, y_end, fac, h_sub

    def _inactive_pass(self, y, h, k1, y_end, inactive):
        """The inactive filaments' ROS2 step again, its second stage (at t + h) with the
        active filaments' refined end state instead of their coarse one (ROS2's stages are
        at t and t + h only, so nothing is interpolated); k1 and the inactive blocks' LUs
        are the global step's."""
        idx_i = np.repeat(inactive, self.m)
        stage = y_end.copy()
        stage[idx_i] = y[idx_i] + h * k1[idx_i]
        system_forces(self.system, self.work, self.alpha, y_end)
        given = self.work.forces.copy()  # the active filaments' forces at their end state
        f2 = np.zeros_like(y)
        partial_rhs(self.system, self.work, self.alpha, stage, given, inactive, f2)
        self.counts.rhs += inactive.sum() / self.nf
        k2 = f2 - 2.0 * k1
        solve_blocks(self.lus, self.pivots, inactive, self.m, k2)
        out = y_end.copy()
        out[idx_i] = y[idx_i] + 1.5 * h * k1[idx_i] + 0.5 * h * k2[idx_i]
        return out

    def _switches(self, y):
        switch_functions(self.system, self.alpha, y, self.g)
        return self.g.copy()

    # -- driver -------------------------------------------------------------------------
    def _locate(self, t, y, h, h_sub, g_start, g_end):
        """The slab [t, t + tau] that ends on the first switch crossing inside [t, t + h]:
        the secant method on g_k(tau), each trial the whole slab (its refinement included).
        Returns (tau, y(t + tau), sub-step, g at t + tau)."""
        est = np.where(g_end >= 0.0, -g_start / np.maximum(g_end - g_start, 1e-300), np.inf)
        k = int(np.argmin(est))
        pts = [(0.0, g_start[k]), (h, g_end[k])]
        last = (h, None, h_sub, g_end)
        for _ in range(30):
            (t0, g0), (t1, g1) = pts[-2], pts[-1]
            tau = t1 - g1 * (t1 - t0) / (g1 - g0) if g1 != g0 else 0.5 * (t0 + t1)
            tau = min(max(tau, 1e-3 * h), h)
            ok, y_tau, _, sub_tau = self._slab(t, y, tau, h_sub)
            while not ok:
                tau *= 0.5
                ok, y_tau, _, sub_tau = self._slab(t, y, tau, h_sub)
            g_tau = self._switches(y_tau)
            others = np.flatnonzero((g_tau > 1e-10) & (np.arange(self.nf) != k))
            if others.size:  # another filament crossed before tau: locate its crossing
                k = int(others[np.argmax(g_tau[others])])
                pts = [(0.0, g_start[k]), (tau, g_tau[k])]
                continue
            last = (tau, y_tau, sub_tau, g_tau)
            if abs(g_tau[k]) <= 1e-10 or abs(tau - t1) <= 1e-12 * max(1.0, t):
                break
            pts.append((tau, g_tau[k]))
        return last

    def run(self, t_end: float, h0: float = 1e-4, max_slabs: int = 2_000_000):
        t, y, h = 0.0, self.y, h0
        h_sub = 0.0
        g_start = self._switches(y)
        while t < t_end - 1e-12:
            if self.counts.slabs + self.counts.rejected_slabs > max_slabs:
                raise RuntimeError(f"more than {max_slabs} slabs by t = {t}")
            h = min(h, t_end - t)
            ok, y_new, fac, h_sub_new = self._slab(t, y, h, h_sub)
            if not ok:
                self.counts.rejected_slabs += 1
                h *= fac
                continue
            g_end = self._switches(y_new)
            self.counts.slabs += 1
            if np.any(g_end >= 0.0):
                tau, y_new, _, g_tau = self._locate(t, y, h, h_sub, g_start, g_end)
                t += tau
                y = y_new
                for k in np.flatnonzero(g_tau >= -1e-9):
                    self.alpha[k] = -self.alpha[k]
                    self.events.append((t, int(k), float(self.alpha[k])))
                g_start = self._switches(y)
                h_sub = 0.0  # the switched filament starts its sub-steps afresh
                continue  # the next slab keeps the smooth beat's step h
            t += h
            y = y_new
            g_start = g_end
            h_sub = h_sub_new
            h *= fac
        self.y = y
        return self


def fixed_step_order(scene, t_end: float, slabs: list[int], substeps: int,
                     active_filament: int = 0) -> list[dict]:
    """The order of the two modes at constant steps on a switch-free window [0, t_end]:
    single-rate ROS2 with H = t_end / n, and multirate with the same H and
    ``active_filament`` always refined into ``substeps`` equal sub-steps (the others keep
    H); the error is the largest node displacement at t_end (in l) against bdf at rtol
    1e-12."""
    ref = integrate(scene, "bdf", t_end, rtol=1e-12, atol=1e-12).y[-1]
    out = []
    for n_slabs in slabs:
        h = t_end / n_slabs
        for mode in ("single-rate", "multirate"):
            d = MultirateROS2(scene, 1.0, 1.0, multirate=(mode == "multirate"))
            y = d.y.copy()
            active = np.zeros(d.nf, dtype=np.bool_)
            active[active_filament] = True
            for i in range(n_slabs):
                t = i * h
                y_glob, _, forces0, k1 = d._global_step(t, y, h)
                if mode == "single-rate":
                    y = y_glob
                    continue
                system_forces(d.system, d.work, d.alpha, y_glob)
                forces1 = d.work.forces.copy()
                y_end = d._refine_fixed(t, h, y, y_glob, forces0, forces1, active, substeps)
                y = d._inactive_pass(y, h, k1, y_end, ~active)
            g = d._switches(y)
            if np.any(g >= 0.0):
                raise ValueError(f"a switch happened in [0, {t_end}]: choose a shorter window")
            out.append({"mode": mode, "slabs": n_slabs, "H": h,
                        "error": float(np.abs(y - ref).max())})
    return out


def omegas(events, nf, t_from):
    """omega (cycles / T) of each filament from its left switches (alpha -> +1) at
    t >= t_from, as stokesfil.observables.frequency measures it."""
    out = []
    for k in range(nf):
        ts = np.array([t for t, kk, a in events if kk == k and a > 0])
        late = ts[ts >= t_from]
        late = late if late.size >= 2 else ts[-2:]
        out.append((late.size - 1) / (late[-1] - late[0]) if late.size >= 2 else math.nan)
    return np.array(out)


def trusted_cheapest(rows: list[dict], target: float, key: str) -> dict | None:
    """The cheapest row (by ``key``) whose omega error and every tighter rtol's meet
    ``target``."""
    rows = sorted(rows, key=lambda r: r["rtol"])
    ok = []
    for r in rows:  # tightest first
        if not r["omega_error"] <= target:
            break
        ok.append(r)
    return min(ok, key=lambda r: r[key]) if ok else None


def slope(rows: list[dict]) -> float:
    """Least-squares slope of log(omega error) against log(rtol)."""
    x = np.log([r["rtol"] for r in rows])
    y = np.log([max(r["omega_error"], 1e-16) for r in rows])
    return float(np.polyfit(x, y, 1)[0]) if len(rows) >= 2 else math.nan


def report(data: dict, prov, stem: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = data["args"]
    rows, target = data["rows"], 1e-3
    by_mode = {m: [r for r in rows if r["mode"] == m] for m in a["modes"]}
    lines = [f"# Multirate ROS2 against single-rate on a row of {a['n']}", "",
             prov.markdown(), "",
             f"Row of n = {a['n']} filaments (N = 20, d = 0.7, M_b = {a['Mb']:g}, phases "
             f"{a['dphi0']:g} apart), T = {a['T']:g}, omega of every filament over "
             f"[{a['t_from']:g}, {a['T']:g}] against bdf at rtol {a['reference_rtol']:g}; "
             "omega error = the largest |omega / omega_ref - 1| over the filaments. The "
             "scheme and the work units are in the docstring of "
             "`benchmarks/experiments/multirate.py`: RHS = full right-hand sides plus the "
             "active filaments' rows of the product (|active| / n of one); blocks = one "
             "filament's Jacobian block and its LU; slabs = accepted global steps (the "
             "single-rate steps); wall = median of the interleaved repeats (spread = "
             "(max - min) / median), the Python driver included.", "",
             "![multirate](" + stem.name + ".png)", "",
             "| mode | rtol | omega error | slabs | rejected | sub-steps | rejected sub-steps "
             "| slabs with a refinement | RHS | blocks | events | wall s | spread |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (-r["rtol"], r["mode"])):
        lines.append(f"| {r['mode']} | {r['rtol']:.3g} | {r['omega_error']:.2e} | "
                     f"{r['slabs']} | {r['rejected_slabs']} | {r['substeps']} | "
                     f"{r['rejected_substeps']} | {r['active_slabs']} | {r['rhs']:.0f} | "
                     f"{r['blocks']} | {r['events']} | {r['wall_s']:.2f} | "
                     f"{r['wall_spread']:.0%} |")
    lines += ["", f"Trusted cheapest setting at omega error <= {target:g} (every tighter rtol "
              "meets it too), by RHS work and by wall time:", ""]
    best = {}
    for m, rs in by_mode.items():
        b_rhs, b_wall = trusted_cheapest(rs, target, "rhs"), trusted_cheapest(rs, target,
                                                                             "wall_s")
        best[m] = (b_rhs, b_wall)
        if b_rhs is None:
            lines.append(f"- {m}: no rtol of the ladder meets it")
            continue
        lines.append(f"- {m}: by work rtol {b_rhs['rtol']:.3g} ({b_rhs['rhs']:.0f} RHS, "
                     f"{b_rhs['blocks']} blocks, omega error {b_rhs['omega_error']:.1e}); "
                     f"by time rtol {b_wall['rtol']:.3g} ({b_wall['wall_s']:.2f} s)")
    single, multi = best.get("single-rate"), best.get("multirate")
    if single and multi and single[0] and multi[0]:
        lines.append(f"- multirate / single-rate at their trusted points: RHS "
                     f"{multi[0]['rhs'] / single[0]['rhs']:.2f}, blocks "
                     f"{multi[0]['blocks'] / single[0]['blocks']:.2f}, wall "
                     f"{multi[1]['wall_s'] / single[1]['wall_s']:.2f}")
    lines += ["", "Observed order (slope of log omega error against log rtol, least squares "
              "over the ladder): " + ", ".join(f"{m} {slope(rs):.2f}"
                                              for m, rs in by_mode.items()) + "."]
    if data.get("order"):
        single = [r for r in data["order"] if r["mode"] == "single-rate"]
        multi = [r for r in data["order"] if r["mode"] == "multirate"]
        lines += ["", f"Constant steps on the switch-free window [0, {a['order_window']:g}] "
                  f"(the first switch comes later): single-rate ROS2 with H = T / slabs, "
                  f"multirate with the same H and filament 1 always refined into "
                  f"{a['order_substeps']} sub-steps, the others keeping H; error = the "
                  "largest node displacement at T against bdf at rtol 1e-12; order = "
                  "log2 of the error ratio to the next H.", "",
                  "| slabs | H | single-rate error | order | multirate error | order |",
                  "|---|---|---|---|---|---|"]
        for i, (r1, r2) in enumerate(zip(single, multi, strict=True)):
            o1 = o2 = ""
            if i + 1 < len(single):
                o1 = f"{math.log2(r1['error'] / single[i + 1]['error']):.2f}"
                o2 = f"{math.log2(r2['error'] / multi[i + 1]['error']):.2f}"
            lines.append(f"| {r1['slabs']} | {r1['H']:.3g} | {r1['error']:.3e} | {o1} | "
                         f"{r2['error']:.3e} | {o2} |")
    if data.get("bdf"):
        lines += ["", "For scale, the compiled `bdf` on the same scene (one run each):", "",
                  "| rtol | omega error | steps | RHS | wall s |", "|---|---|---|---|---|"]
        for r in data["bdf"]:
            lines.append(f"| {r['rtol']:.3g} | {r['omega_error']:.2e} | {r['steps']} | "
                         f"{r['rhs']} | {r['wall_s']:.2f} |")
    stem.with_suffix(".md").write_text("\n".join(lines) + "\n")
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for m, rs in by_mode.items():
        rs = sorted(rs, key=lambda r: r["rtol"])
        for ax, key in zip(axes, ("rhs", "wall_s"), strict=True):
            ax.loglog([r[key] for r in rs], [max(r["omega_error"], 1e-16) for r in rs], "o-",
                      label=m)
    for ax, xl in zip(axes, ("RHS (full-RHS equivalents)", "wall s (Python driver)"),
                      strict=True):
        ax.axhline(target, color="r", ls="--", lw=0.8)
        ax.set_xlabel(xl)
        ax.set_ylabel("omega error")
        ax.legend(fontsize=8)
    fig.suptitle(f"row of {a['n']}: multirate against single-rate ROS2", fontsize=10)
    fig.tight_layout()
    fig.savefig(stem.with_suffix(".png"), dpi=110)


def main() -> None:
    import sys

    from stokesfil.studies.engine.provenance import Provenance

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--T", type=float, default=3.0)
    ap.add_argument("--t-from", type=float, default=1.5)
    ap.add_argument("--Mb", type=float, default=2.0)
    ap.add_argument("--dphi0", type=float, default=0.25)
    ap.add_argument("--rtols", type=float, nargs="+", default=[1e-3, 3.16e-4, 1e-4])
    ap.add_argument("--bdf-rtols", type=float, nargs="*", default=[1e-4, 1e-5, 1e-6])
    ap.add_argument("--reference-rtol", type=float, default=1e-8)
    ap.add_argument("--modes", nargs="+", default=["single-rate", "multirate"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--order-window", type=float, default=0.04,
                    help="switch-free [0, T] of the constant-step order test (0: none)")
    ap.add_argument("--order-slabs", type=int, nargs="+", default=[16, 32, 64, 128, 256])
    ap.add_argument("--order-substeps", type=int, default=4)
    ap.add_argument("--out", type=Path, default=None, help="stem of the .json/.md/.png")
    args = ap.parse_args()
    prov = Provenance.start(" ".join(["python", "benchmarks/experiments/multirate.py",
                                      *sys.argv[1:]]))
    scene = row_scene(args.n, 0.7, args.dphi0, args.Mb)
    t0 = time.perf_counter()
    ref = integrate(scene, "bdf", args.T, rtol=args.reference_rtol, atol=args.reference_rtol)
    omega_ref = omegas(list(zip(ref.event_t, ref.event_filament, ref.event_alpha,
                                strict=True)), args.n, args.t_from)
    print(f"reference bdf rtol {args.reference_rtol:g}: {time.perf_counter() - t0:.1f} s",
          flush=True)
    bdf_rows = []
    for rtol in args.bdf_rtols:
        r = integrate(scene, "bdf", args.T, rtol=rtol, atol=rtol)
        om = omegas(list(zip(r.event_t, r.event_filament, r.event_alpha, strict=True)),
                    args.n, args.t_from)
        bdf_rows.append({"rtol": rtol, "omega_error": float(np.max(np.abs(om / omega_ref - 1))),
                         "steps": int(r.stats["steps"]), "rhs": int(r.stats["rhs_evals"]),
                         "wall_s": r.wall_seconds})
    order = (fixed_step_order(scene, args.order_window, args.order_slabs, args.order_substeps)
             if args.order_window > 0 else [])
    rows = {}
    for rep in range(args.repeats):  # interleaved: every setting once per round
        for rtol in args.rtols:
            for mode in args.modes:
                driver = MultirateROS2(scene, rtol, rtol, multirate=(mode == "multirate"))
                start = time.perf_counter()
                driver.run(args.T)
                wall = time.perf_counter() - start
                key = (mode, rtol)
                if key not in rows:
                    om = omegas(driver.events, args.n, args.t_from)
                    rows[key] = {"mode": mode, "rtol": rtol,
                                 "omega_error": float(np.max(np.abs(om / omega_ref - 1.0))),
                                 "events": len(driver.events), **driver.counts.as_dict(),
                                 "walls": []}
                rows[key]["walls"].append(wall)
                print(f"round {rep + 1}: {mode} rtol {rtol:g} {wall:.2f} s "
                      f"omega error {rows[key]['omega_error']:.2e}", flush=True)
    out_rows = []
    for r in rows.values():
        w = np.array(r["walls"])
        r["wall_s"] = float(np.median(w))
        r["wall_spread"] = float((w.max() - w.min()) / np.median(w))
        out_rows.append(r)
    data = {"args": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
            "omega_reference": omega_ref.tolist(), "rows": out_rows, "bdf": bdf_rows,
            "order": order}
    data["provenance"] = prov.finish().as_dict()
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.with_suffix(".json").write_text(json.dumps(data, indent=1, default=float))
        report(data, prov, args.out)
        print(f"wrote {args.out}.md/.json/.png")


if __name__ == "__main__":
    main()
