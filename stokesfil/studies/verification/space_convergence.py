"""Spatial studies: ``convergence_N`` (segments per filament) and ``length_vs_K`` (tension
stiffness). convergence_N uses ros2, length_vs_K bdf (both L-stable, so they run at any N
and K; bdf because the strain is measured on its samples, see length_vs_K).

``convergence_N``
    omega and the beat shape (the filament at the left switch, phase 0, after transients)
    for N = 10, 20, 40 (quick) and 80 (full), M_b = 1, in two series: eps = ds (the paper's
    eps = a: the regularization, i.e. the filament's thickness, shrinks with N, so this is
    a different physical filament at every N) and eps = 0.05 fixed (one physical filament,
    where a convergent discretization must converge). Order from successive differences
    d_i = |q(N_i) - q(2 N_i)|: p = log2(d_i / d_{i+1}); growing differences are reported as
    non-convergence (status FINDING). The check grades the study's validity: the
    time-integration error (ros2 at rtol 1e-5 against 1e-7, at N = 20) must be below a tenth
    of every spatial difference, so the N-dependence it reports is real.
``length_vs_K``
    max strain |(|dr| - ds) / ds| (over the run, and the median over time of the per-sample
    max) for K in a factor-4 ladder; the penalty formulation predicts strain ~ 1/K; and
    omega's sensitivity to K at the paper's K = 5000 against the stiffest K.

On a user's scene (``stokesfil verify --scene FILE``) both run on that scene (its filaments,
M_b, wall, eps rule): ``convergence_N`` over N = N_scene x (1/2, 1, 2, ...) (starting at
N_scene itself when it is odd), the fixed-eps series at the scene's eps if it sets one, the
time control at the scene's N; ``length_vs_K`` over the suite's K ladder scaled to the
scene's K, which takes the place of 5000.
"""

from __future__ import annotations

import math
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ... import observables as obs
from ...errors import ParameterError
from ...kernels import mobility_matrix
from ...model.scene import scene_label, single_scene
from ..convergence import grid_convergence, observed_order
from ..engine import StudyContext, StudyResult, pass_or_fail
from . import register
from .common import (
    loglog_with_slopes,
    run,
    save_figure,
    scene_record,
    segment_strains,
    shape_at_left_switch,
    shape_distance,
    user_scene,
)


def scene_n_levels(n_scene: int, count: int) -> list[int]:
    """``count`` doubling levels of N around a scene's own: from N/2 (N even, N/2 >= 2),
    else from N."""
    start = n_scene // 2 if n_scene % 2 == 0 and n_scene >= 4 else n_scene
    return [start * 2**i for i in range(count)]


def _series_order(values: list[float], converging_order: float) -> dict[str, Any]:
    """Successive differences of a quantity on N doubling, and the orders they imply; the
    series converges if every order exceeds ``converging_order``."""
    return _difference_orders([abs(b - a) for a, b in zip(values, values[1:], strict=False)],
                              converging_order)


def _difference_orders(diffs: list[float], converging_order: float) -> dict[str, Any]:
    """The orders log2(d_i / d_i+1) of successive differences on N doubling; converging if
    every order exceeds ``converging_order``."""
    orders = [math.log2(d0 / d1) if d1 > 0 and d0 > 0 else math.nan
              for d0, d1 in zip(diffs, diffs[1:], strict=False)]
    converging = bool(orders) and all(o > converging_order for o in orders)
    return {"differences": diffs, "orders": orders, "converging": converging}


def _verdict(label: str, series: dict[str, Any]) -> str:
    d = series["differences"]
    if series["converging"]:
        return (f"{label}: converges, successive differences "
                f"{', '.join(f'{x:.2e}' for x in d)}, order "
                f"{', '.join(f'{p:.2f}' for p in series['orders'])}")
    if not series["orders"]:
        return f"{label}: differences {', '.join(f'{x:.2e}' for x in d)} (too few N for an order)"
    ratios = ", ".join(f"{2 ** -p:.2f}" if math.isfinite(p) else "nan" for p in series["orders"])
    return (f"{label}: does NOT converge, successive differences "
            f"{', '.join(f'{x:.2e}' for x in d)} (ratios {ratios} per doubling; a converging "
            "series has ratios < 1)")


@register("convergence_N")
def convergence_N(ctx: StudyContext) -> StudyResult:
    n_values, t_end, t_from = ctx.size("N"), ctx.size("T"), ctx.size("t_from")
    sweep_rtol, control_rtol = ctx.size("sweep_rtol"), ctx.size("control_rtol")
    fixed_eps = ctx.size("fixed_eps")
    time_fraction = ctx.criterion("time_error_fraction")
    converging_order = ctx.criterion("converging_order")
    scene0 = user_scene(ctx)
    base = scene0 or single_scene(1.0)
    if scene0 is not None:
        n_values = scene_n_levels(scene0.n_segments, len(n_values))
        if scene0.eps is not None:
            fixed_eps = scene0.eps
    series_rows: dict[str, list[dict[str, Any]]] = {}
    verdicts = []
    smallest_difference = math.inf
    shapes: dict[str, list[np.ndarray]] = {}
    analysis: dict[str, Any] = {}
    for label, eps in (("eps = ds", None), (f"eps = {fixed_eps}", fixed_eps)):
        rows = []
        shapes[label] = []
        for n in n_values:
            scene = replace(base, n_segments=n, eps=eps).validate()
            # the strain stop is lifted: the growth of the strain with N is what is measured
            result = run(scene, "ros2", t_end, rtol=sweep_rtol, max_strain=1.0)
            nodes = shape_at_left_switch(result, dims=scene.dim)  # 3D: x, y, z
            shapes[label].append(nodes)
            y0, _ = scene.initial_state()
            # the x-z mobility of a planar scene, the 3 x 3 one of a 3D scene (docs/model.md §10)
            ev = np.linalg.eigvalsh(mobility_matrix(y0.reshape(-1, scene.dim),
                                                    scene.regularization))
            strain = segment_strains(result)
            worst_sample = int(np.argmax(np.abs(strain).max(axis=1)))
            rows.append({"N": n, "eps/ds": scene.regularization * n,
                         "omega (cycles/T)": obs.frequency(result, 0, t_from),
                         "max strain": obs.length_error_max(result),
                         "strain of segments 0-5 at the worst sample":
                             [float(v) for v in strain[worst_sample, :6]],
                         "mobility min/max eig (straight)": float(ev[0] / ev[-1]),
                         "steps": result.stats["steps"]})
        finest = shapes[label][-1]
        for row, nodes in zip(rows, shapes[label], strict=True):
            row["shape distance to finest N (l)"] = shape_distance(nodes, finest)
        omega_series = _series_order([r["omega (cycles/T)"] for r in rows], converging_order)
        shape_diffs = [shape_distance(a, b) for a, b in
                       zip(shapes[label], shapes[label][1:], strict=False)]
        shape_series = _difference_orders(shape_diffs, converging_order)
        smallest_difference = min([smallest_difference, *omega_series["differences"]])
        verdicts.append(_verdict(f"omega, {label}", omega_series))
        verdicts.append(_verdict(f"shape at phase 0, {label}", shape_series))
        series_rows[label] = rows
        analysis[label] = {"omega": omega_series, "shape": shape_series}
    # time-integration control at N = 20, eps = ds (the paper's point), or the user's scene
    paper = base
    omega_sweep = obs.frequency(run(paper, "ros2", t_end, rtol=sweep_rtol, max_strain=1.0), 0,
                                t_from)
    omega_tight = obs.frequency(run(paper, "ros2", t_end, rtol=control_rtol), 0, t_from)
    time_error = abs(omega_sweep - omega_tight)
    passed = bool(time_error < time_fraction * smallest_difference)
    figure = _n_figure(series_rows, shapes, n_values, ctx.figure_dir)
    fixed = series_rows[f"eps = {fixed_eps}"]
    fixed_omega = ", ".join(f"{r['omega (cycles/T)']:.4f}" for r in fixed)
    fixed_cond = ", ".join(f"{r['mobility min/max eig (straight)']:.1e}" for r in fixed)
    indefinite = [r["N"] for r in fixed if r["mobility min/max eig (straight)"] < 0]
    fixed_strain = ", ".join(f"{r['max strain']:.1e}" for r in fixed)
    base_strain = ", ".join(
        f"{v:+.1e}" for v in fixed[-1]["strain of segments 0-5 at the worst sample"])
    ds_rise = ", ".join(f"{d:+.3f}" for d in np.diff(
        [r["omega (cycles/T)"] for r in series_rows["eps = ds"]]))
    head = ("M_b = 1" if scene0 is None else
             f"Scene {scene_label(scene0)}, at N = {', '.join(map(str, n_values))}")
    details = (
        f"{head}, ros2 rtol {sweep_rtol:g}, T = {t_end:g}, omega over [{t_from:g}, T], shape "
        f"at the last left switch. " + "; ".join(verdicts) + ". "
        f"Time-integration error of omega at N = {paper.n_segments} (rtol {sweep_rtol:g} vs "
        f"{control_rtol:g}): {time_error:.1e}, against the smallest N-difference "
        f"{smallest_difference:.1e}: the N-dependence is "
        f"{'spatial, not a time-step artefact' if passed else 'NOT resolved in time'}. "
    )
    if scene0 is not None:  # the reading below is of the suite's own filament
        details += (
            f"On this scene omega changes by {ds_rise} per doubling with eps = ds; with eps = "
            f"{fixed_eps}: omega {fixed_omega}, mobility min/max eigenvalue {fixed_cond}, max "
            f"strain {fixed_strain}.")
    else:
        details += (
        "Reading: with eps = ds the filament gets thinner as N grows (omega rises by "
        f"{ds_rise} per doubling, consistent with the slender-body drag falling like "
        "1/ln(1/eps)), so no convergence is expected; with eps fixed the model should "
        "converge but omega keeps rising "
        f"({fixed_omega}) while eps/ds grows, the mobility's smallest/largest eigenvalue "
        f"ratio collapses ({fixed_cond}"
        + (f"; NEGATIVE, i.e. the mobility is indefinite, at N = {indefinite}, see "
           "mobility_positive_definite" if indefinite else "")
        + f") and the max strain grows ({fixed_strain}): a likely cause is that "
        "forces alternating from node to node barely move the fluid when eps >> ds, so the "
        "tension penalty cannot hold the segment lengths near the base (see the strain "
        f"of the first segments at the worst sample, N = {n_values[-1]}: {base_strain})."
        )
    # the criterion grades the study's validity; a series that does not converge is a
    # finding about the model, reported with its numbers and not failed
    converging = all(a[q]["converging"] for a in analysis.values() for q in ("omega", "shape"))
    status = "FAIL" if not passed else ("PASS" if converging else "FINDING")
    return StudyResult(
        "convergence_N", status, float(time_error),
        f"|omega(rtol {sweep_rtol:g}) - omega(rtol {control_rtol:g})| at N = 20 < "
        f"{time_fraction:g} x smallest N-difference (validity); a series that does not "
        "converge is reported as a FINDING, not failed",
        details, {"scene": scene_record(paper), "N levels": list(n_values),
                  "series": series_rows, "analysis": analysis,
                  "time_control": {f"omega rtol {sweep_rtol:g}": omega_sweep,
                                   f"omega rtol {control_rtol:g}": omega_tight}},
        [figure], summary="; ".join(v.split(", successive")[0] for v in verdicts))


def _n_figure(series_rows, shapes, n_values, figure_dir: Path) -> str:
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    for label, rows in series_rows.items():
        axes[0].semilogx([r["N"] for r in rows], [r["omega (cycles/T)"] for r in rows], "o-",
                         label=label, base=2)
    axes[0].set_xlabel("N")
    axes[0].set_ylabel("omega (cycles / T)")
    axes[0].set_title("frequency vs N (M_b = 1)")
    axes[0].legend(fontsize=8)
    for k, (label, nodes_list) in enumerate(shapes.items()):
        ax = axes[1 + k]
        for n, nodes in zip(n_values, nodes_list, strict=True):
            ax.plot(nodes[:, 0], nodes[:, -1], label=f"N = {n}")  # x, z
        ax.axhline(0.0, color="0.3", lw=2)
        ax.set_aspect("equal")
        ax.set_title(f"shape at phase 0, {label}", fontsize=9)
        ax.set_xlabel("x / l")
        ax.legend(fontsize=7)
    axes[1].set_ylabel("z / l")
    fig.tight_layout()
    return save_figure(fig, figure_dir, "convergence_N.png")


def _optional_size(ctx: StudyContext, key: str, default: Any) -> Any:
    try:
        return ctx.size(key)
    except ParameterError:
        return default


def _gci(h: list[float], values: list[float]) -> dict[str, Any]:
    """The three-level GCI of :func:`~stokesfil.studies.convergence.grid_convergence` as a
    dict, or its ``message`` alone saying why not (fewer than three levels, a value not
    measured)."""
    if len(values) < 3 or not np.all(np.isfinite(values)):
        return {"message": "not computed: needs three finite values (a level not measured "
                           "or fewer than three levels)"}
    return asdict(grid_convergence(h, values))


@register("convergence_N_sbt_3d")
@register("convergence_N_sbt")  # decorators apply bottom up: registered in report order
@register("convergence_N_rft")
@register("convergence_N_convergent")
def convergence_N_series(ctx: StudyContext) -> StudyResult:
    """omega and the shape at phase 0 against N for one model of one filament at M_b = 1:
    the preset (sizes.preset, default literal) and the hydrodynamics (sizes.hydrodynamics,
    default stokeslets, docs/model.md §9) of the check's definition, on the 3D problem with
    its filament leaning ``lean`` rad out of the x-z plane when sizes.lean is set (docs/model.md
    §10: a start in the plane would be the planar run to round-off), the shapes then
    compared in 3D; with sizes.state_T the nodes at that fixed time too (their distance at
    equal arclength between successive N, graded like the shape). The grid convergence index
    of omega (Celik et al. 2008, three finest N), and of the tip's y at state_T, is
    reported, not graded. PASS when every local
    observed order of both is above min_order - tolerance, FINDING when a series does not
    converge, FAIL when the time-integration error of omega (rtol against control_rtol at
    the finest N) is not below a tenth of the smallest N-difference (the N-dependence would
    not be spatial)."""
    from ...model import presets

    check = ctx.name or "convergence_N_series"
    n_values, t_end, t_from = ctx.size("N"), ctx.size("T"), ctx.size("t_from")
    rtol, control_rtol = ctx.size("rtol"), ctx.size("control_rtol")
    name = _optional_size(ctx, "preset", presets.DEFAULT_PRESET)
    hydrodynamics = _optional_size(ctx, "hydrodynamics", "stokeslets")
    report = ctx.size("report")
    label = name if hydrodynamics == "stokeslets" else hydrodynamics
    min_order, tolerance = ctx.criterion("min_order"), ctx.criterion("order_tolerance")
    time_fraction = ctx.criterion("time_error_fraction")
    reading = presets.get(name)
    lean = _optional_size(ctx, "lean", None)
    state_t = _optional_size(ctx, "state_T", None)  # the state at this fixed time, vs N
    if lean is not None:
        label += " 3D"

    def scene_at(n: int):
        scene = single_scene(1.0, **{**reading.scene_overrides(n), "n_segments": n,
                                     "hydrodynamics": hydrodynamics})
        return scene if lean is None else scene.with_filaments(lean=float(lean))

    rows, shapes, states = [], [], []
    for n in n_values:
        scene = scene_at(n)
        result = run(scene, "bdf", t_end, rtol=rtol, max_strain=1.0)
        shapes.append(shape_at_left_switch(result, dims=scene.dim))
        rows.append({"N": n, "eps/ds": scene.regularization * n,
                     "omega (cycles/T)": obs.frequency(result, 0, t_from),
                     "max strain": obs.length_error_max(result),
                     "steps": result.stats["steps"]})
        if scene.dim == 3:  # how far out of the x-z plane the filament is at phase 0 (l)
            rows[-1]["max |y| at phase 0 (l)"] = float(np.abs(shapes[-1][:, 1]).max())
        if state_t is not None:  # the nodes (x, y, z; base included) at the fixed time
            at_t = run(scene, "bdf", float(state_t), rtol=rtol, max_strain=1.0)
            states.append(obs.node_positions_3d(at_t, 0)[-1])
            rows[-1][f"tip at T = {state_t:g} (x, y, z)"] = states[-1][-1].tolist()
    for row, nodes in zip(rows, shapes, strict=True):
        row["shape distance to finest N (l)"] = shape_distance(nodes, shapes[-1])
    threshold = min_order - tolerance
    omega = _series_order([r["omega (cycles/T)"] for r in rows], threshold)
    shape_diffs = [shape_distance(a, b) for a, b in zip(shapes, shapes[1:], strict=False)]
    shape = _difference_orders(shape_diffs, threshold)
    gci = _gci([1.0 / n for n in n_values], [r["omega (cycles/T)"] for r in rows])
    state, tip_gci = None, None
    if state_t is not None:
        state = _difference_orders(
            [shape_distance(a, b) for a, b in zip(states, states[1:], strict=False)], threshold)
        tip_gci = _gci([1.0 / n for n in n_values], [p[-1][1] for p in states])
    finest = scene_at(n_values[-1])
    omega_tight = obs.frequency(run(finest, "bdf", t_end, rtol=control_rtol,
                                    max_strain=1.0), 0, t_from)
    time_error = abs(omega_tight - rows[-1]["omega (cycles/T)"])
    valid = bool(time_error < time_fraction * min(omega["differences"]))
    converging = omega["converging"] and shape["converging"]
    if state is not None:
        converging = converging and state["converging"]
    status = "FAIL" if not valid else ("PASS" if converging else "FINDING")
    verdicts = [_verdict(f"omega, {label}", omega), _verdict(f"shape at phase 0, {label}",
                                                             shape)]
    if state is not None:
        verdicts.append(_verdict(f"state at T = {state_t:g}, {label}", state))
    thickness = (f"eps = {finest.regularization:g}" if hydrodynamics == "stokeslets"
                 else f"a = {finest.radius:g}")
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10.5, 4.2))
    ax1.semilogx(n_values, [r["omega (cycles/T)"] for r in rows], "o-", base=2)
    ax1.set_xlabel("N")
    ax1.set_ylabel("omega (cycles / T)")
    ax1.set_title(f"{label}: omega vs N (M_b = 1, {thickness})", fontsize=9)
    for n, nodes in zip(n_values, shapes, strict=True):
        ax2.plot(nodes[:, 0], nodes[:, -1], label=f"N = {n}")  # x, z (3D: the projection)
    ax2.axhline(0.0, color="0.3", lw=2)
    ax2.set_aspect("equal")
    ax2.set_xlabel("x / l")
    ax2.set_ylabel("z / l")
    ax2.set_title(f"{label}: shape at phase 0", fontsize=9)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    figure = save_figure(fig, ctx.figure_dir, f"{check}.png")
    details = (
        f"Preset {name}, hydrodynamics {hydrodynamics}, "
        + ("" if lean is None else f"3D problem, the start leaning {float(lean):g} rad out "
           "of the x-z plane (shapes compared in x, y, z), ")
        + f"N = {n_values}, M_b = 1, bdf "
        f"rtol {rtol:g}, T = {t_end:g}, omega over [{t_from:g}, T], shape at the last left "
        "switch. " + "; ".join(verdicts)
        + f"; omega by the three finest N (Celik et al. 2008): {gci['message']}"
        + ("" if tip_gci is None else
           f"; the tip's y at T = {state_t:g} by the three finest N: {tip_gci['message']}")
        + f". Time-integration error of omega at N = {n_values[-1]} (rtol {rtol:g} vs "
        f"{control_rtol:g}): {time_error:.1e}. The verdict holds for these N only: "
        f"{report}.")
    return StudyResult(
        check, status, float(min(omega["orders"], default=math.nan)),
        f"every local order of omega and of the shape at phase 0 > {min_order:g} - "
        f"{tolerance:g} (PASS; else FINDING), time error < {time_fraction:g} x smallest "
        "N-difference (else FAIL)", details,
        {"rows": rows, "omega": omega, "shape": shape, "time_error": time_error,
         "omega_gci": gci,
         **({} if state is None else {"state_at_T": state, "tip_y_gci": tip_gci})},
        [figure],
        summary="; ".join(v.split(", successive")[0] for v in verdicts)
        + f" (N = {n_values[0]}..{n_values[-1]})")


PAPER_K = 5000  # docs/model.md §1


def _k_sentence(v: dict[str, Any], k_max: float, k_ref: float = PAPER_K) -> str:
    med = ", ".join(f"{p:.2f}" for p in v["median-strain local orders"])
    peak = ", ".join(f"{p:.2f}" for p in v["max-strain local orders"])
    return (
        f"M_b = {v['M_b']:g}: the typical strain (median over time of the per-sample max) "
        f"falls with local orders {med} in 1/K, i.e. ~1/K as the penalty predicts; the peak "
        f"strain, reached within {v['largest peak delay after a switch']:.1e} T after a "
        f"switch, falls more slowly at small K (orders {peak}); omega at "
        f"{'the paper' if k_ref == PAPER_K else 'the scene'}'s K = {k_ref:g} is "
        f"{v[_sensitivity_key(k_ref)]:+.1e} relative to K = {k_max:g}.")


def _sensitivity_key(k_ref: float) -> str:
    return f"omega(K={k_ref:g})/omega(K_max) - 1"


@register("length_vs_K")
def length_vs_K(ctx: StudyContext) -> StudyResult:
    k_values, rtol = ctx.size("K"), ctx.size("rtol")
    order_target = ctx.criterion("strain_order")
    order_tol = ctx.criterion("strain_order_tolerance")
    omega_tol = ctx.criterion("omega_sensitivity")
    scene0 = user_scene(ctx)
    specs = ctx.size("runs")
    k_ref = PAPER_K
    if scene0 is not None:  # the suite's ladder around the scene's K; one run, its M_b
        k_ref = scene0.stiffness
        k_values = [k_ref * (k / PAPER_K) for k in k_values]
        specs = [{**specs[0], "Mb": scene0.filaments[0].base_moment}]
    sens_key = _sensitivity_key(k_ref)
    tables = {}
    verdict_rows = []
    passed = True
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10.5, 4.2))
    for spec in specs:
        base_moment, t_end, t_from = spec["Mb"], spec["T"], spec["t_from"]
        rows = []
        for k in k_values:
            scene_k = (single_scene(base_moment, stiffness=k) if scene0 is None
                       else replace(scene0, stiffness=k))
            # bdf: its samples inside a step come from its interpolating polynomial through
            # step-end states, whose strain is the model's; ros2's cubic Hermite samples add
            # the stiff tension mode's derivative error (K = 80000: median strain 9.0e-6
            # against 1.9e-6 at its step ends, 1.7e-6 for bdf's samples)
            result = run(scene_k, "bdf", t_end, rtol=rtol, sample_dt=1e-3)
            strain = np.abs(segment_strains(result))
            late = result.t >= t_from
            peak_t = float(result.t[int(np.argmax(strain.max(axis=1)))])
            before = result.event_t[result.event_t <= peak_t]
            rows.append({"K": k, "max strain": float(strain.max()),
                         "peak time after preceding switch": (
                             peak_t - float(before[-1]) if before.size else math.nan),
                         "median over time of max strain": float(np.median(
                             strain.max(axis=1)[late])),
                         "omega (cycles/T)": obs.frequency(result, 0, t_from)})
        inv_k = [1.0 / r["K"] for r in rows]
        order_max = observed_order(inv_k, [r["max strain"] for r in rows])
        order_med = observed_order(inv_k, [r["median over time of max strain"] for r in rows])
        omega_stiff = rows[-1]["omega (cycles/T)"]
        omega_paper = next(r["omega (cycles/T)"] for r in rows if r["K"] == k_ref)
        sensitivity = abs(omega_paper / omega_stiff - 1.0)
        for r in rows:
            r["omega / omega(K_max) - 1"] = r["omega (cycles/T)"] / omega_stiff - 1.0
        ok = (abs(order_med["local"][-1] - order_target) <= order_tol
              and sensitivity <= omega_tol)
        passed = passed and ok
        tables[f"M_b = {base_moment:g}"] = rows
        verdict_rows.append({
            "M_b": base_moment, "median-strain order in 1/K (finest)": order_med["local"][-1],
            "median-strain local orders": order_med["local"],
            "max-strain local orders": order_max["local"],
            "largest peak delay after a switch": max(
                r["peak time after preceding switch"] for r in rows),
            sens_key: omega_paper / omega_stiff - 1.0, "passed": ok})
        loglog_with_slopes(ax1, k_values, [r["median over time of max strain"] for r in rows],
                           f"M_b={base_moment:g}: median over time", slopes=(-1,))
        loglog_with_slopes(ax1, k_values, [r["max strain"] for r in rows],
                           f"M_b={base_moment:g}: max over run", marker="s", ls=":")
        ax2.loglog(k_values[:-1], [abs(r["omega / omega(K_max) - 1"]) for r in rows[:-1]],
                   "o-", label=f"M_b={base_moment:g}")
    ax1.set_xlabel("K")
    ax1.set_ylabel("strain |(|dr| - ds)/ds|")
    ax1.set_title("length error vs K; dashed 1/K")
    ax1.legend(fontsize=7)
    for ax in (ax1, ax2):
        ax.set_xticks(k_values, [f"{k:g}" for k in k_values], rotation=45, fontsize=7)
        ax.minorticks_off()
    ax2.axvline(k_ref, color="0.6", ls=":")
    ax2.set_xlabel("K")
    ax2.set_ylabel("|omega(K) / omega(K_max) - 1|")
    ax2.set_title(f"frequency sensitivity to K (K = {k_ref:g} dotted); below ~3e-6 "
                  "the time error of rtol 1e-7 dominates", fontsize=8)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    figure = save_figure(fig, ctx.figure_dir, "length_vs_K.png")
    first = verdict_rows[0]
    details = (
        f"bdf at rtol {rtol:g} (tight: at rtol 1e-5 the time error of omega, ~1e-3, "
        f"would hide the K effect), K = {k_values}. "
        + ("" if scene0 is None else f"Scene: {scene_label(scene0)}. ")
        + " ".join(_k_sentence(v, k_values[-1], k_ref) for v in verdict_rows)
    )
    return StudyResult(
        "length_vs_K", pass_or_fail(passed), float(first["median-strain order in 1/K (finest)"]),
        f"|order of median strain in 1/K - {order_target:g}| <= {order_tol:g} (finest pair) "
        f"and |omega({k_ref:g})/omega(K_max) - 1| <= {omega_tol:g}", details,
        {**({} if scene0 is None else {"scene": scene_record(scene0)}),
         "tables": tables, "verdicts": verdict_rows}, [figure],
        summary=f"strain order {first['median-strain order in 1/K (finest)']:.2f} in 1/K; "
                f"omega({k_ref:g}) rel. {first[sens_key]:+.1e}")
