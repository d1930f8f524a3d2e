"""``mms_time``, ``mms_time_3d``: code verification in time by a manufactured solution.

The filament scene (the suite's own: one filament of N segments, paper parameters, planar
for ``mms_time`` and leaning out of the x-z plane on the 3D problem for ``mms_time_3d``; or a
user's scene with ``verify --scene``, 2D or 3D) is given the exact solution of
:mod:`stokesfil.model.manufactured`: an inextensible wave whose base angle swings through
both switch targets, with period ``period_over_limit`` times forward Euler's spectral step
limit on that scene (so that the steps every method can take stably make errors well above
round-off) over ``periods`` periods, which hold three switches. Every run is compared with
the exact answer, not with another run:

- the end state against y*(T) (max norm, l), and
- each located switch time against the exact one of y* (max over the switches).

Fixed-step runs (every native method with a constant-step mode, at h = limit / 2^k, k = 1 ..
``levels``): observed order of both errors on the two finest steps whose errors are above
round-off (``error_floor`` in l for the state, times T for switch times), against the
nominal order (|p - p_nom| <= ``order_tolerance_fraction`` p_nom) with located events. With
step-end events (the paper's policy) the state keeps its order here, because the source
follows the run's own mode (:mod:`stokesfil.model.manufactured`), and each switch time's
error may exceed the located one by at most ``step_end_event_within_steps`` steps (the
step-end flip waits for the first step end after the crossing); how much a late switch
costs the state in the real problem is convergence_dt's step-end row.
Adaptive runs (BDF, the scipy and SUNDIALS peers) have no single order: they are graded by
tolerance proportionality, the slope of log error on log rtol over the rtol ladder, in
``proportionality``. An adaptive native method also runs with step-end switching (the peers'
libraries always locate): its state error must keep that proportionality, and no switch may
come earlier than the crossing beyond the located run's own switch-time error; how late it
comes is the step there, set by the controller, so that slope is reported, not graded.

Unlike convergence_dt (self-convergence against a reference run), a bias every method shares
(an event time off by a fixed fraction of the step, a restart that loses order) shows here.
"""

from __future__ import annotations

import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ...integrators import get, integrate, names
from ...integrators.registry import missing_extra
from ...integrators.spectral import spectral_dt_limit
from ...model.manufactured import ManufacturedScene
from ...model.scene import Scene, scene_label, single_scene
from ..convergence import observed_order
from ..engine import StudyContext, StudyResult, pass_or_fail
from . import register
from .common import loglog_with_slopes, save_figure, scene_record, user_scene

#: the spread of the waves' phases over a scene's filaments (rad): a pair's switches fall
#: 0.04 period apart, and every phase is below 0.5, so that every filament starts between
#: its targets (the base angle 1.5 target sin(p) at t = 0 needs sin(p) < 1 / 1.5)
PHASE_SPREAD = 0.5


def euler_limit(scene: Scene) -> float:
    """Forward Euler's spectral step limit at the scene's start (T)."""
    _, alpha = scene.initial_state()
    return float(spectral_dt_limit(scene.system(), alpha, method="euler"))


def run_errors(mms: ManufacturedScene, t_end: float, exact_t: np.ndarray,
               exact_k: np.ndarray, method: str, **settings: Any) -> dict[str, Any]:
    """One run of the manufactured scene: its state and event-time errors against the exact
    solution (inf when the run switches a different number of times), the earliest signed
    switch-time error (t_event - t_exact, negative when a switch came early), and its
    steps."""
    r = integrate(mms, method, t_end, max_strain=1.0, **settings)
    y_exact = mms.exact_state(t_end)[0]
    state = float(np.max(np.abs(r.y_end[:-1] - y_exact)))
    event, earliest = math.inf, -math.inf
    if r.event_t.size == exact_t.size:
        event, earliest = 0.0, math.inf
        for k in np.unique(exact_k):
            got = np.sort(r.event_t[r.event_filament == k])
            want = exact_t[exact_k == k]
            if got.size != want.size:
                event, earliest = math.inf, -math.inf
                break
            event = max(event, float(np.max(np.abs(got - want))))
            earliest = min(earliest, float(np.min(got - want)))
    return {"state": state, "event": event, "earliest": earliest,
            "steps": int(r.stats["steps"]), "events": int(r.event_t.size)}


def _slope(x, y, floor: float = 0.0) -> float:
    """Least-squares slope of log y on log x over the points above ``floor`` (round-off is
    not an order): the adaptive methods' tolerance proportionality."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(y) & (y > floor)
    if ok.sum() < 2:
        return math.nan
    return float(observed_order(x[ok], y[ok])["slope"])


def _finest_order(steps, errors, floor: float = 0.0) -> float:
    """Observed order of the two finest steps whose errors are above ``floor``: the
    asymptotic rate (a fit over the whole ladder also weighs its coarse, pre-asymptotic
    end: RK4's switch times fall by 29x, 24x, 17x per halving here)."""
    h, e = np.asarray(steps, float), np.asarray(errors, float)
    ok = np.flatnonzero(np.isfinite(e) & (e > floor))
    if ok.size < 2:
        return math.nan
    finest = ok[np.argsort(h[ok])[:2]]
    return float(observed_order(h[finest], e[finest])["slope"])


def _grade(p: float, target: float, allowed: float) -> float:
    return abs(p - target) / allowed if math.isfinite(p) else math.inf


@register("mms_time")
def mms_time(ctx: StudyContext) -> StudyResult:
    """The planar filament (or the user's scene, 2D or 3D)."""
    return manufactured_in_time(ctx, "mms_time", single_scene(1.0, n_segments=int(ctx.size("N"))))


@register("mms_time_3d")
def mms_time_3d(ctx: StudyContext) -> StudyResult:
    """The 3D problem (docs/model.md §10): one filament leaning ``lean`` out of the x-z plane,
    given the :class:`~stokesfil.model.manufactured.AngleWave3D` whose lean swings too."""
    scene = single_scene(1.0, n_segments=int(ctx.size("N")), dimensions=3).with_filaments(
        lean=float(ctx.size("lean")))
    return manufactured_in_time(ctx, "mms_time_3d", scene)


def manufactured_in_time(ctx: StudyContext, check: str, own_scene: Scene) -> StudyResult:
    """The check of the module docstring on the user's scene, else on ``own_scene``;
    ``check`` names the result and its figure."""
    levels = int(ctx.size("levels"))
    methods = ctx.size("methods")
    rtols = [float(r) for r in ctx.size("rtols")]
    periods = float(ctx.size("periods"))
    fraction = float(ctx.criterion("order_tolerance_fraction"))
    step_end_bound = float(ctx.criterion("step_end_event_within_steps"))
    low, high = (float(v) for v in ctx.criterion("proportionality"))
    floor = float(ctx.criterion("error_floor"))
    located = ctx.size("located_policy")  # "located"; a test swaps in "step-end" (must fail)
    scene = user_scene(ctx) or own_scene
    limit = euler_limit(scene)
    period = float(ctx.size("period_over_limit")) * limit
    t_end = float(f"{periods * period:.6g}")
    # filament k's wave lags by k PHASE_SPREAD / F: identical waves would switch every
    # filament at the same instant (a root of g_k that brackets none of the others')
    mms = ManufacturedScene(scene, period=period, horizon=t_end,
                            phase_step=PHASE_SPREAD / scene.n_filaments)
    exact_t, exact_k = mms.exact_events()
    steps = [limit * 2.0 ** -k for k in range(1, levels + 1)]
    available = [m for m in methods if m == "all" or m in names()]
    if "all" in available:
        available = [m for m in names() if _runnable(m)]
    # a user's registered plugins are graded whatever the mode's list (--plugin)
    available += [m for m in names() if get(m).info.kind == "plugin" and m not in available]
    rows: list[dict[str, Any]] = []
    curves: dict[str, Any] = {}
    for name in available:
        info = get(name).info
        if info.kind in ("native", "plugin") and info.constant_step:
            target, allowed = float(info.order), fraction * info.order
            located_runs: list[dict[str, Any]] = []
            for policy, label in ((located, "located"), ("step-end", "step-end")):
                runs = [run_errors(mms, t_end, exact_t, exact_k, name, dt=h, events=policy,
                                   **({"adaptive": False} if info.adaptive else {}))
                        for h in steps]
                p_state = _finest_order(steps, [r["state"] for r in runs], floor)
                p_event = _finest_order(steps, [r["event"] for r in runs], floor * t_end)
                dev = _grade(p_state, target, allowed)
                if label == "located":
                    dev = max(dev, _grade(p_event, target, allowed))
                    located_runs = runs
                else:  # flipped at the first step end after the crossing: at most one
                    # step later than the located switch of the same run settings
                    for r, r_loc, h in zip(runs, located_runs, steps, strict=True):
                        r["delay over step"] = (r["event"] - r_loc["event"]) / h
                    dev = max(dev, max(r["delay over step"] for r in runs) / step_end_bound)
                curves[f"{name} {label}"] = (steps, runs, target)
                rows.append({"method": name, "events": policy, "graded as": label,
                             "x": "h", "target order": target, "tolerance": allowed,
                             "state order": p_state, "event order": p_event,
                             "steps": steps, "runs": runs, "deviation / tolerance": dev,
                             "passed": bool(dev <= 1.0)})
        else:
            centre, half = 0.5 * (low + high), 0.5 * (high - low)
            runs = [run_errors(mms, t_end, exact_t, exact_k, name, rtol=rtol) for rtol in rtols]
            p_state = _slope(rtols, [r["state"] for r in runs], floor)
            p_event = _slope(rtols, [r["event"] for r in runs], floor * t_end)
            dev = max(_grade(p_state, centre, half), _grade(p_event, centre, half))
            curves[f"{name} adaptive"] = (rtols, runs, 1.0)
            rows.append({"method": name, "events": "located", "graded as": "adaptive",
                         "x": "rtol", "target order": centre, "tolerance": half,
                         "state order": p_state, "event order": p_event, "steps": rtols,
                         "runs": runs, "deviation / tolerance": dev,
                         "passed": bool(dev <= 1.0)})
            if info.kind in ("native", "plugin"):  # peers' libraries locate every switch
                rows.append(_adaptive_step_end_row(mms, t_end, exact_t, exact_k, name, rtols,
                                                   runs, floor, centre, half))
    passed = bool(rows) and all(r["passed"] for r in rows) and exact_t.size >= 2
    worst = max((r["deviation / tolerance"] for r in rows), default=math.inf)
    figure = _figure(curves, ctx.figure_dir, scene, t_end, f"{check}.png")
    summary = "; ".join(f"{r['method']} {r['graded as']} p={r['state order']:.2f}/"
                        f"{r['event order']:.2f}" for r in rows)
    failing = [f"{r['method']} {r['graded as']}" for r in rows if not r["passed"]]
    details = (
        f"Scene: {scene_label(scene)} ({scene.dim}D problem); exact solution: the "
        f"manufactured {'3D (leaning) ' if scene.dim == 3 else ''}wave (period "
        f"{period:.4g} T = {ctx.size('period_over_limit'):g} x forward Euler's limit "
        f"{limit:.3g}), T = {t_end:g} with {exact_t.size} exact switches at t = "
        f"{', '.join(f'{t:.6g}' for t in exact_t)}. Fixed steps h = limit / 2^k, k = 1.."
        f"{levels}; rtol = atol ladder {', '.join(f'{r:g}' for r in rtols)}. Orders: state "
        "error max |y(T) - y*(T)| / switch-time error max |t_event - t_exact| (fixed steps: "
        "the two finest steps above round-off; adaptive: least-squares slope on rtol). "
        f"Criteria: located: both |p - p_nom| <= {fraction:g} p_nom; step-end: "
        f"the state order as located (the source follows the run's own mode, so the state "
        f"does not see when it switched) and every switch at most {step_end_bound:g} step "
        f"later than the located one (its error is quantized by the grid, so its slope is "
        f"not an order); adaptive: both slopes on rtol in [{low:g}, {high:g}] (with step-end "
        f"switching: the state slope, and no switch early beyond the located one). Results: "
        f"{summary}. "
        + (f"FAILING: {', '.join(failing)}." if failing else
           "Every graded method converges to the exact solution at its order, its switch "
           "times too."))
    return StudyResult(
        check, pass_or_fail(passed), float(worst),
        "max over rows of |p - target| / tolerance <= 1 (state and switch-time orders)",
        details,
        {**({} if user_scene(ctx) is None else {"scene": scene_record(scene)}),
         "period": period, "euler_limit": limit, "T": t_end,
         "exact_switch_times": exact_t.tolist(), "rows": rows},
        [figure], summary=f"max |p - target|/tol = {worst:.2f}")


def _adaptive_step_end_row(mms, t_end, exact_t, exact_k, name, rtols, located_runs,
                           floor, centre, half) -> dict[str, Any]:
    """An adaptive native method with step-end switching: the state error still in
    proportion to rtol (the source follows the run's own mode), and no switch earlier than
    the crossing, beyond the located run's own switch-time error at the same rtol (a
    step-end flip waits for the first step end after it). The switch-time error itself is
    the step there, set by the controller, so its slope is reported, not graded."""
    runs = [run_errors(mms, t_end, exact_t, exact_k, name, rtol=rtol, events="step-end")
            for rtol in rtols]
    p_state = _slope(rtols, [r["state"] for r in runs], floor)
    p_event = _slope(rtols, [r["event"] for r in runs], floor * t_end)
    early = 0.0
    for r, r_loc in zip(runs, located_runs, strict=True):
        allowed = r_loc["event"] + floor * t_end
        r["early beyond located"] = max(0.0, -r["earliest"] - allowed)
        early = max(early, r["early beyond located"])
    dev = max(_grade(p_state, centre, half), math.inf if early > 0 else 0.0)
    return {"method": name, "events": "step-end", "graded as": "adaptive step-end",
            "x": "rtol", "target order": centre, "tolerance": half, "state order": p_state,
            "event order": p_event, "steps": rtols, "runs": runs,
            "deviation / tolerance": dev, "passed": bool(dev <= 1.0)}


def _runnable(name: str) -> bool:
    """A peer whose optional library is missing is left out of "all"."""
    return missing_extra(name) is None


def _figure(curves, figure_dir, scene: Scene, t_end: float, name: str) -> str:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (label, (xs, runs, order)) in enumerate(curves.items()):
        color = colors[k % len(colors)]
        adaptive = label.endswith("adaptive")
        ax_state = axes[2] if adaptive else axes[0]
        marker, ls = ("x", ":") if "step-end" in label else ("o", "-")
        loglog_with_slopes(ax_state, xs, [r["state"] for r in runs], f"{label} state",
                           slopes=(order,), color=color, marker=marker, ls=ls)
        ax_event = axes[2] if adaptive else axes[1]
        loglog_with_slopes(ax_event, xs, [r["event"] for r in runs],
                           f"{label} switch times" if adaptive else label,
                           slopes=(1,) if "step-end" in label else (order,),
                           color=color, marker="s" if adaptive else marker,
                           ls="--" if adaptive else ls)
    axes[0].set_xlabel("step h (fixed)")
    axes[0].set_ylabel("max |y(T) - y*(T)|")
    axes[0].set_title("state error against the exact solution", fontsize=9)
    axes[1].set_xlabel("step h (fixed)")
    axes[1].set_ylabel("max |t_event - t_exact|")
    axes[1].set_title("switch-time error (dashed: nominal slope, slope 1 for step-end x)",
                      fontsize=9)
    axes[2].set_xlabel("rtol = atol")
    axes[2].set_ylabel("error")
    axes[2].set_title("adaptive methods: state (o) and switch times (s); slope 1", fontsize=9)
    for ax in axes:
        if ax.lines:
            ax.legend(fontsize=6)
    fig.suptitle(f"Manufactured solution, {scene_label(scene)}, T = {t_end:.4g}", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, figure_dir, name)
