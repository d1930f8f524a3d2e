"""``convergence_dt``: observed temporal order of every native integrator.

Two windows, single filament, paper parameters (N = 20, K = 5000, eps = ds):

switch-free
    M_b = 1 from the straight start over [0, 0.3] (the first switch is at t ~ 0.38).
across switches
    M_b = 2 over [0, 0.16], which holds two switches (t ~ 0.046 and 0.123) and ends
    between switches; run with located switching (the driver finds the crossing inside the
    step) and with step-end switching (the paper's), which must cap every method at order 1.

Error = max-norm distance of the end state to a reference from a DIFFERENT method: RK4 at
dt = 2.5e-6 (located events) for every method but RK4 itself, and scipy Radau at
rtol = atol = 1e-12 for RK4 (Richardson differences |y_h - y_{h/2}| if the peers are not
installed). The reference floor is ~1.5e-12 (RK4 against Radau); errors below 5e-12 are
dropped before the fit.

Fixed-step methods are swept over dt. Adaptive methods (ros2, ros34pw2) are measured two
ways: (a) with FIXED steps h = T/n (the driver's ``adaptive=False`` mode) on the switch-free
window, a true order in h; (b) adaptively, regressing the error on the mean accepted step
T/steps, on the across-switch window (located and step-end). Fixed steps across switches
were tried and rejected as a measure: where the crossing falls inside the step changes
irregularly with h, and local orders scatter (e.g. 2.4-3.4 for ros2).

Explicit methods are stability-bound (forward Euler dt < 1.54e-5, RK4 dt < 2.14e-5 at these
parameters), so their sweeps start just below the limit. For RK4 that leaves only about one
decade between the stability limit and the round-off floor in the switch-free window, so its
switch-free order rests on three points; the across-switch window (larger errors) is the
cleaner RK4 measurement.

On a user's scene (``stokesfil verify --scene FILE``) both windows are that scene's own:
switch-free [0, 0.8 t_1] and across switches [0, (t_2 + t_3) / 2], from its first three
switch times t_i (ros2 at rtol 1e-9), and every fixed step (the sweeps and the RK4
reference) is multiplied by the ratio of the scene's forward-Euler stability limit to the
suite's N = 20 filament's (:func:`.common.stability_scale`), so the sweeps keep their place
relative to the limit (below it, and with errors above the round-off floor).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ...errors import StokesfilError
from ...integrators import get, integrate, names
from ...model.scene import Scene, scene_label, single_scene
from ..convergence import observed_order, state_difference
from ..engine import StudyContext, StudyResult, pass_or_fail
from . import register
from .common import loglog_with_slopes, save_figure, scene_record, stability_scale, user_scene

#: the driver stops runs whose strain exceeds 5% (a stability guard); the coarse fixed steps
#: of an order sweep may pass it without being unstable, so the sweeps lift it
LIFTED_STRAIN_STOP = 1.0


def _fit(steps, errors, floor: float) -> dict[str, Any]:
    """Order fit on the points above the reference floor."""
    steps = np.asarray(steps, dtype=float)
    errors = np.asarray(errors, dtype=float)
    keep = np.isfinite(errors) & (errors > floor)
    if keep.sum() < 2:
        return {"slope": math.nan, "local": [], "used": int(keep.sum())}
    fit = observed_order(steps[keep], errors[keep])
    fit["used"] = int(keep.sum())
    return fit


def _method_plan() -> list[tuple[str, Any]]:
    """Every native method with a constant-step mode, with its info, in registry order.

    A variable-order method (bdf) has no single order to grade here: its fixed-order
    formulas are graded by tests/test_bdf.py (orders 1, 2, 3 within 0.2) and its accuracy
    across switches by integrator_agreement."""
    plan = []
    for name in names():
        info = get(name).info
        if info.kind in ("native", "plugin") and info.constant_step:
            plan.append((name, info))
    return plan


def _variable_order_methods() -> list[str]:
    return [n for n in names() if get(n).info.kind == "native" and not get(n).info.constant_step]


def _fallback_dts(info, window: str) -> list[float]:
    if info.treatment == "explicit":
        return [1e-5, 5e-6, 2.5e-6]
    return [1e-4, 5e-5, 2.5e-5] if window == "free" else [4e-5, 2e-5, 1e-5]


def scene_windows(scene: Scene) -> tuple[float, float, list[float]]:
    """(switch-free end 0.8 t_1, across-switch end (t_2 + t_3) / 2, [t_1, t_2, t_3]) of a
    scene's first three switches (any filament), each end at 3 significant digits."""
    r = integrate(scene, "ros2", 5.0, rtol=1e-9, atol=1e-9, stop_after_events=3)
    t = [float(x) for x in r.event_t]
    if len(t) < 3:
        raise StokesfilError(f"the scene switches {len(t)} time(s) in [0, 5]: the dt study "
                             "needs three switches")
    return float(f"{0.8 * t[0]:.3g}"), float(f"{0.5 * (t[1] + t[2]):.3g}"), t


def _peer_reference(scene, t_end, tolerance: float):
    """Radau at rtol = atol = ``tolerance`` if the peers module is installed, else None."""
    try:
        import stokesfil.integrators.peers  # noqa: F401
    except ImportError:
        return None
    return integrate(scene, "scipy-radau", t_end, rtol=tolerance, atol=tolerance)


@register("convergence_dt")
def convergence_dt(ctx: StudyContext) -> StudyResult:
    switch_free, across = ctx.size("switch_free"), ctx.size("across")
    reference_dt, radau_tol = ctx.size("reference_dt"), ctx.size("radau_tolerance")
    fixed_dts = ctx.size("fixed_dts")
    e_first, e_last = ctx.size("adaptive_rtol_exponents")
    adaptive_rtols = list(10.0 ** -np.arange(-e_first, -e_last + 0.01, 0.5))
    tol_fraction = ctx.criterion("order_tolerance_fraction")
    step_end = (ctx.criterion("step_end_order"), ctx.criterion("step_end_tolerance"))
    error_floor = ctx.criterion("error_floor")
    scene0 = user_scene(ctx)
    dt_scale = 1.0
    if scene0 is None:
        free_scene = single_scene(switch_free["Mb"])
        across_scene = single_scene(across["Mb"])
        t_free, t_across = switch_free["T"], across["T"]
    else:
        free_scene = across_scene = scene0
        t_free, t_across, _ = scene_windows(scene0)
        mb = scene0.filaments[0].base_moment
        switch_free, across = {"Mb": mb, "T": t_free}, {"Mb": mb, "T": t_across}
        dt_scale = stability_scale(scene0, shrink_only=False)
        reference_dt *= dt_scale
    ref_free = integrate(free_scene, "rk4", t_free, dt=reference_dt)
    ref_across = integrate(across_scene, "rk4", t_across, dt=reference_dt)
    radau_free = _peer_reference(free_scene, t_free, radau_tol)
    radau_across = _peer_reference(across_scene, t_across, radau_tol)
    windows_ok = ref_free.event_t.size == 0 and ref_across.event_t.size >= 2
    floor = (state_difference(radau_free.y_end, ref_free.y_end)
             if radau_free is not None else math.nan)
    rows: list[dict[str, Any]] = []
    curves: dict[str, dict[str, Any]] = {"free": {}, "located": {}, "step-end": {}}
    for name, info in _method_plan():
        nominal = float(info.order)
        tol = tol_fraction * nominal
        plan = fixed_dts.get(name, {})

        def dts_for(window: str, info=info, plan=plan) -> list[float]:
            return [d * dt_scale for d in plan.get(window, _fallback_dts(info, window))]

        use_radau = name == "rk4" and radau_free is not None
        richardson = name == "rk4" and radau_free is None
        reference_name = (f"scipy-radau {radau_tol:g}" if use_radau else
                          "Richardson |y_h - y_h/2|" if richardson else f"rk4 dt={reference_dt:g}")

        def error_to_reference(result, window: str, result_half=None,
                               use_radau=use_radau, richardson=richardson):
            if richardson:
                return state_difference(result.y_end, result_half.y_end)
            if window == "free":
                ref = radau_free if use_radau else ref_free
            else:
                ref = radau_across if use_radau else ref_across
            return state_difference(result.y_end, ref.y_end)

        # (1) switch-free window
        if info.adaptive:
            n_list = ctx.size("adaptive_fixed_steps")
            steps = [t_free / n for n in n_list]
            errs = [state_difference(integrate(free_scene, name, t_free, dt=h, adaptive=False,
                                               max_strain=LIFTED_STRAIN_STOP).y_end,
                                     ref_free.y_end) for h in steps]
            how = "driver, fixed steps (adaptive=False)"
        else:
            steps = dts_for("free")
            errs = []
            for dt in steps:
                r = integrate(free_scene, name, t_free, dt=dt, max_strain=LIFTED_STRAIN_STOP)
                half = (integrate(free_scene, name, t_free, dt=dt / 2,
                                  max_strain=LIFTED_STRAIN_STOP) if richardson else None)
                errs.append(error_to_reference(r, "free", half))
            how = "driver, fixed dt"
        fit = _fit(steps, errs, error_floor)
        curves["free"][name] = (steps, errs)
        rows.append(_row(name, "switch-free", "-", how, reference_name, nominal, tol, steps,
                         errs, fit, expect="nominal", step_end=step_end))
        # (2) across switches, located and step-end
        for policy in ("located", "step-end"):
            if info.adaptive:
                steps, errs = [], []
                for rtol in adaptive_rtols:
                    r = integrate(across_scene, name, t_across, rtol=rtol, events=policy)
                    steps.append(t_across / r.stats["steps"])
                    errs.append(error_to_reference(r, "across"))
                how = "driver, adaptive; h = T / accepted steps"
            else:
                base = dts_for("across")
                if policy == "step-end":
                    points = ctx.size("step_end_points")
                    base = list(base[0] * 2.0 ** (-0.5 * np.arange(points)))
                steps, errs = list(base), []
                for dt in steps:
                    r = integrate(across_scene, name, t_across, dt=dt, events=policy,
                                  max_strain=LIFTED_STRAIN_STOP)
                    half = (integrate(across_scene, name, t_across, dt=dt / 2, events=policy)
                            if richardson else None)
                    errs.append(error_to_reference(r, "across", half))
                how = "driver, fixed dt"
            fit = _fit(steps, errs, error_floor)
            curves[policy][name] = (steps, errs)
            if policy == "step-end":
                expect = "first"
            else:  # against a mean adaptive step only a LOSS of order is a defect
                expect = "at least nominal" if info.adaptive else "nominal"
            rows.append(_row(name, "across switches", policy, how, reference_name, nominal,
                             tol, steps, errs, fit, expect=expect, step_end=step_end))
    passed = windows_ok and all(r["passed"] for r in rows)
    worst = max((r["deviation / tolerance"] for r in rows), default=math.nan)
    figure = _figure(curves, ctx.figure_dir, switch_free, across, error_floor)
    summary = "; ".join(
        f"{r['method']} {r['window'][:6]}{'/' + r['events'] if r['events'] != '-' else ''} "
        f"p={r['observed order']:.2f}" for r in rows)
    failing = [f"{r['method']} {r['window']} {r['events']}" for r in rows if not r["passed"]]
    on_scene = ("" if scene0 is None else
                f"Scene: {scene_label(scene0)}; fixed steps scaled by {dt_scale:.3g}. ")
    details = on_scene + (
        "Observed order (least-squares slope of log error on log step, points above the "
        f"{error_floor:g} floor) against the nominal order, tolerance {tol_fraction:.0%} of "
        f"the nominal order; with step-end switching every method must drop to order "
        f"{step_end[0]:g} (p in [{step_end[0] - step_end[1]:g}, {step_end[0] + step_end[1]:g}]). "
        "For adaptive runs across switches (error against the MEAN accepted step) the "
        "criterion is one-sided, p >= p_nominal - tol: the slope there also reflects how the "
        "controller distributes the steps, and only a loss of order is a defect. "
        f"Windows: switch-free M_b={switch_free['Mb']:g} on [0, {t_free}] "
        f"({ref_free.event_t.size} switches in the reference), across switches "
        f"M_b={across['Mb']:g} on [0, {t_across}] ({ref_across.event_t.size} switches at "
        f"t = {', '.join(f'{t:.4f}' for t in ref_across.event_t)}). Reference floor "
        f"(RK4 dt={reference_dt:g} vs Radau {radau_tol:g}, switch-free): {floor:.1e}. "
        "Adaptive methods: switch-free order with fixed steps h = T/n (driver, "
        "adaptive=False); across switches error against the mean accepted step. Results: "
        f"{summary}. " + (f"FAILING: {', '.join(failing)}." if failing else
                          "Every method shows its nominal order with located switching and "
                          "first order with step-end switching.")
    )
    variable = _variable_order_methods()
    if variable:
        details += (f" Not graded here: {', '.join(variable)} (variable order and step, no "
                    "constant-step mode; the orders of its fixed-order formulas are asserted "
                    "in tests/test_bdf.py, its omega in integrator_agreement).")
    return StudyResult(
        "convergence_dt", pass_or_fail(passed), float(worst),
        f"max over rows of |p - p_target| / tol <= 1 (tol = {tol_fraction:g} p_nominal; "
        f"step-end: p_target = {step_end[0]:g}, tol {step_end[1]:g}; adaptive across "
        "switches: one-sided)", details,
        {**({} if scene0 is None else {"scene": scene_record(scene0)}),
         "rows": rows, "reference_floor": floor,
         "switch_free_window": {"Mb": switch_free["Mb"], "T": t_free,
                                "switches": int(ref_free.event_t.size)},
         "across_window": {"Mb": across["Mb"], "T": t_across,
                           "switch_times": ref_across.event_t.tolist()}},
        [figure], summary=f"max |p - p_target|/tol = {worst:.2f}")


def _row(name, window, events, how, reference, nominal, tol, steps, errs, fit,
         expect: str, step_end: tuple[float, float]) -> dict[str, Any]:
    """One row of the order table; ``step_end`` = (target order, tolerance) of step-end
    switching."""
    p = float(fit["slope"])
    target, allowed = step_end if expect == "first" else (nominal, tol)
    if not math.isfinite(p):
        deviation = math.inf
    elif expect == "at least nominal":
        deviation = max(0.0, target - p) / allowed
    else:
        deviation = abs(p - target) / allowed
    return {"method": name, "window": window, "events": events, "how": how,
            "reference": reference, "nominal order": nominal, "target order": target,
            "criterion": {"nominal": f"|p - {target:g}| <= {allowed:.2g}",
                          "at least nominal": f"p >= {target:g} - {allowed:.2g}",
                          "first": f"|p - 1| <= {allowed:.2g}"}[expect],
            "observed order": p, "local orders": [float(v) for v in fit["local"]],
            "points used": fit["used"], "steps": [float(s) for s in steps],
            "errors": [float(e) for e in errs], "deviation / tolerance": float(deviation),
            "passed": bool(deviation <= 1.0)}


def _figure(curves, figure_dir: Path, switch_free: dict[str, float],
            across: dict[str, float], error_floor: float) -> str:
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.6))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (name, (steps, errs)) in enumerate(curves["free"].items()):
        p = get(name).info.order
        loglog_with_slopes(ax1, steps, errs, f"{name} (nominal {p})", slopes=(p,),
                           color=colors[k % len(colors)])
    ax1.axhline(error_floor, color="0.5", lw=0.8, ls=":")
    ax1.set_xlabel("step h (fixed)")
    ax1.set_ylabel("max |y(T) - y_ref(T)|")
    ax1.set_title(f"switch-free: M_b={switch_free['Mb']:g}, [0, {switch_free['T']}]; "
                  "dashed: nominal slope", fontsize=9)
    ax1.legend(fontsize=7)
    for k, name in enumerate(curves["located"]):
        color = colors[k % len(colors)]
        p = get(name).info.order
        steps, errs = curves["located"][name]
        loglog_with_slopes(ax2, steps, errs, f"{name} located", slopes=(p,), color=color)
        steps, errs = curves["step-end"][name]
        loglog_with_slopes(ax2, steps, errs, f"{name} step-end", slopes=(1,), color=color,
                           marker="x", ls=":")
    ax2.set_xlabel("step h (fixed dt, or T / steps for adaptive)")
    ax2.set_ylabel("max |y(T) - y_ref(T)|")
    ax2.set_title(f"across 2 switches: M_b={across['Mb']:g}, [0, {across['T']}]; "
                  "dashed: nominal / slope 1", fontsize=9)
    ax2.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return save_figure(fig, figure_dir, "convergence_dt.png")
