"""The work-precision report: the figure and the Markdown, written by the study engine."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..engine import Provenance, StudyResult, write_report
from .analysis import _method_order, largest_stable, speedups, targets_for, tightness
from .plan import CASES, OMEGA_TARGET, REPEAT_THRESHOLD, REPEATS, STATE_FRACTION, STATE_ONLY
from .recommend import recommend
from .timing import time_split
from .workprecision import fmt as _fmt


def plot_work_precision(records, path: Path, target: float = OMEGA_TARGET) -> Path:
    """log error against log time, one line per method: rows = cases, columns = omega, state;
    the omega target is the dotted vertical line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(r["case"] for r in records))
    methods = _method_order(records)
    colors = {m: plt.get_cmap("tab10")(i % 10) for i, m in enumerate(methods)}
    fig, axes = plt.subplots(len(cases), 2, figsize=(11, 4.2 * len(cases)), squeeze=False,
                             layout="constrained")
    for row, case in enumerate(cases):
        recs = [r for r in records if r["case"] == case]
        any_r = recs[0]
        for col, (ekey, tkey, skey) in enumerate((
                ("error_omega", "wall_seconds", "status"),
                ("error_state", "wall_seconds_state", "status_state"))):
            ax = axes[row, col]
            for m in methods:
                rows = [r for r in recs if r["integrator"] == m and r[skey] == "ok"
                        and r[ekey] is not None and r[ekey] > 0]
                if not rows:
                    continue
                # a line joins successive settings, coarse to fine
                rows.sort(key=lambda r: -tightness(r))
                pts = [(r[ekey], r[tkey]) for r in rows]
                style = "-o" if _is_adaptive(m) else "--s"
                ax.plot(*zip(*pts, strict=True), style, color=colors[m], label=m, ms=4)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.grid(True, which="both", alpha=0.3)
            ax.set_ylabel("wall time (s, median of repeats)")
            if col == 0:
                ax.axvline(target, color="k", lw=0.8, ls=":", label=f"target {target:g}")
                ax.set_xlabel("relative error in omega (late window "
                              f"[{any_r['window_start']:g}, {any_r['T']:g}])")
                ax.set_title(f"{case}: omega, T = {any_r['T']:g}\n{any_r.get('scene', '')}",
                             fontsize=10)
            else:
                ax.set_xlabel(f"max-norm state error at t = {any_r['t_state']:.4g} (l)")
                ax.set_title(f"{case}: state before the first switch", fontsize=10)
            ax.legend(fontsize=8, ncol=2, loc="best")
    fig.suptitle("Work-precision: error against a different method's tight reference, "
                 "time = median of interleaved repeats")
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _is_adaptive(method: str) -> bool:
    from ...integrators.registry import METHODS

    return method in METHODS and METHODS[method].info.adaptive


def _row(r: dict[str, Any]) -> str:
    return (f"| {r['integrator']} | {r['setting']} | {_fmt(r['error_omega'])} | "
            f"{_fmt(r['wall_seconds'], '.3f')} | {r['steps']} | {r['rhs_evals']} |")


def protocol_text(quick: bool, repeats: int = REPEATS,
                  threshold: float = REPEAT_THRESHOLD) -> str:
    """The paragraph at the head of work_precision.md: how errors and times are taken."""
    return (f"{'Quick' if quick else 'Full'} run; within a case all numbers come from one "
            "run, so its ratios compare runs made minutes apart on the same machine. The "
            "verdicts use the wall-time ratios the issue asks for; the CPU-time ratios are "
            "given next to them. Protocol (after "
            "DiffEqDevTools' work-precision sets): error against a tight reference of a "
            "*different* method (each omega reference also run ten times looser: their "
            "difference is its stated uncertainty); "
            f"time = median of {repeats} interleaved repeats of the "
            f"whole `integrate` call for every setting under {threshold:g} CPU s (all "
            "settings of a case run once, then again in the same order, so a setting's "
            "repeats are minutes apart and share the machine's load with the others'), one "
            "run otherwise, after an untimed warm-up; wall time is reported, and the process "
            "CPU time next to it (on a machine loaded beyond its cores the steadier "
            "measure). Failed settings are kept with their error message. omega = "
            "left-switch frequency (cycles/T) over the late window; its error is the max "
            "over filaments of the relative error. The state error is the max-norm "
            "node-position difference (units of l) at t_state, "
            f"{STATE_FRACTION:g} of the first switch time (smooth window).\n\n"
            "![work-precision](work_precision.png)")


def case_result(records, case: str, costs: dict[str, dict[str, float]] | None = None,
                target: float = OMEGA_TARGET) -> StudyResult:
    """One case as a study result. A shipped case of the committed report (:data:`CASES`):
    PASS when every speed-up target of the issue is met, FINDING otherwise (a performance
    target, not a correctness check). Any other scene: INFO, its summary the
    recommendation. The body holds the recommendation, the references, the cheapest
    settings, the speed-ups, where the time goes and every run."""
    rec = recommend(records, case, target)
    spent = sum(r["wall_seconds"] or 0.0 for r in records if r["case"] == case
                and r["wall_seconds"] is not None and math.isfinite(r["wall_seconds"]))
    if case not in CASES:
        best = rec["best"]
        return StudyResult(case, "INFO", measured=None if best is None else float(
                               f"{best['wall_seconds']:.4g}"),
                           criterion=f"cheapest setting with omega error <= {target:g}",
                           seconds=spent, details=rec["line"], summary=rec["line"],
                           body=case_section(records, case, costs, target))
    sp = speedups(records, case, target)
    targets = targets_for(case)
    # a comparison whose slower side was not run (or met no target) is not measured, not
    # "not met"
    unmet = [k for k, v in targets.items() if sp.get(k) is not None and sp[k] < v]
    unmeasured = [k for k in targets if sp.get(k) is None]
    best = sp.get("best")
    criterion = ", ".join(f"{k.replace('vs_', 'vs ')} >= {v:g}x" for k, v in targets.items())
    summary = ("no native method met the omega target" if best is None else
               f"{best['integrator']} {best['setting']} {best['wall_seconds']:.3f} s; "
               + ", ".join(f"{k.replace('vs_', '')} {sp[k]:.2f}x wall"
                           + (f" / {sp['cpu_' + k]:.2f}x CPU" if sp.get("cpu_" + k) else "")
                           for k in targets if k in sp))
    vs_scipy = sp.get("vs_scipy")
    verdict = ("targets not met: " + ", ".join(unmet) if unmet else
               "every target met" if not unmeasured else
               "no target measured" if len(unmeasured) == len(targets) else
               "every measured target met")
    if unmeasured:
        verdict += ("; not measured: " + ", ".join(unmeasured) + " (no setting of the "
                    "method compared with met the omega target, or it was not run)")
    return StudyResult(case, "FINDING" if unmet else "PASS" if not unmeasured else "INFO",
                       measured=None if vs_scipy is None else float(f"{vs_scipy:.3g}"),
                       criterion=criterion, seconds=spent,
                       details=verdict + ". Recommendation: " + rec["line"],
                       summary=summary, body=case_section(records, case, costs, target))


def case_section(records, case: str, costs: dict[str, dict[str, float]] | None = None,
                 target: float = OMEGA_TARGET) -> str:
    """The Markdown of one case (without its heading)."""
    lines: list[str] = []
    recs = [r for r in records if r["case"] == case]
    r0 = recs[0]
    sp = speedups(records, case, target)
    rec = recommend(records, case, target)
    lines += [f"Scene: {r0.get('scene', '?')}. T = {r0['T']:g}, omega window "
              f"[{r0['window_start']:g}, {r0['T']:g}], t_state = {r0['t_state']:.6g}.", ""]
    lines += ["### Recommendation", "", f"**{rec['line']}**", "",
              "A setting meets the target when its omega error (max over filaments of the "
              "relative difference from the reference of another method) is at most "
              f"{target:g}; the cheapest by median wall time among the settings from which "
              "every tighter setting of the same method also meets it is recommended (a "
              "loose tolerance that meets it by a cancellation of errors is not).", ""]
    lines += ["### References", "",
              "| reference | role | omega | uncertainty (vs its looser check) | "
              "difference vs the other method's reference |",
              "|---|---|---|---|---|"]
    for r in recs:
        if r["role"] == "sweep":
            continue
        diffs = []
        if "omega-reference" in r["role"]:
            diffs.append(f"omega: {_fmt(r['error_omega'])} (rel.)")
        if "state" in r["role"]:
            diffs.append(f"state: {_fmt(r['error_state'])} (l)")
        om = ", ".join(f"{w:.8g}" for w in r["omega"]) if r["omega"] else r["status"]
        unc = ("-" if "omega-reference" not in r["role"] else
               f"{_fmt(r.get('reference_uncertainty'))} ({r.get('reference_check') or 'none'})")
        lines.append(f"| {r['integrator']} {r['setting']} | {r['role']} | {om} | {unc} | "
                     f"{'; '.join(diffs) or '-'} |")
    lines += ["", "Every method is measured against the first omega reference, its own "
              "method against the other one (run only when that method is tested).",
              "", f"### Cheapest setting of each method at omega error <= "
              f"{target:g}", "",
              "| method | setting | omega error | wall s | steps | rhs evals |",
              "|---|---|---|---|---|---|"]
    for m in _method_order([r for r in recs if r.get("tested", True)]):
        r = sp["best_per_method"].get(m)
        if r is None:
            lines.append(f"| {m} | none meets it | | | | |")
        else:
            lines.append(_row(r))
    lines.append("")
    if "best" in sp and case in CASES:
        b = sp["best"]
        lines.append(f"Best native method: **{b['integrator']} {b['setting']}**, "
                     f"{b['wall_seconds']:.3f} s.")
        lines.append("")
        targets = targets_for(case)
        for key, ref_key, label in (
                ("vs_euler", "euler_largest_stable", "forward Euler at its largest "
                 "stable dt"),
                ("vs_scipy", "best_scipy", "best scipy method"),
                ("vs_cvode", "cvode", "CVODE")):
            target = targets[key]
            if key in sp:
                o = sp[ref_key]
                reps = sp.get(key + "_repeats") or []
                met = "met" if sp[key] >= target else "NOT met"
                rep_txt = ""
                if len(reps) > 1:
                    every = " (every repeat meets it)" if min(reps) >= target else ""
                    rep_txt = f"; per repeat {', '.join(f'{x:.2f}' for x in reps)}x{every}"
                cpu = sp.get("cpu_" + key)
                lines.append(f"- speed-up vs {label} ({o['integrator']} {o['setting']}, "
                             f"{o['wall_seconds']:.3f} s, omega error "
                             f"{_fmt(o['error_omega'])}): **{sp[key]:.2f}x** wall"
                             + (f", {cpu:.2f}x CPU" if cpu else "")
                             + f"{rep_txt} (target >= {target:g}x: {met})")
            else:
                lines.append(f"- speed-up vs {label}: not measured (no such run met "
                             f"the target or the method was not run; target >= "
                             f"{target:g}x)")
        lines.append("")
    if costs and case in costs:
        c = costs[case]
        lines += ["### Where the time goes", "",
                  "Per-call cost at the initial state (compiled loops of many calls): "
                  f"RHS {1e6 * c['rhs']:.1f} us, Jacobian M J_f (dense M included) "
                  f"{1e6 * c['jacobian']:.1f} us, LU of W {1e6 * c['lu_factor']:.1f} us, "
                  f"one LU solve {1e6 * c['lu_solve']:.1f} us"
                  + (f"; bdf's block-Jacobi matrix (one block per filament): blocks of A "
                     f"with F {1e6 * c['block_jacobian']:.1f} us, LU of W's blocks "
                     f"{1e6 * c['block_lu_factor']:.1f} us" if "block_lu_factor" in c else "")
                  + ". Estimated split of the "
                  "cheapest runs meeting the target (work counts x per-call cost; 'rest' "
                  "= solves, vector updates, error norms, event handling, Python; for "
                  "the peers the counts are the library's, costed at the compiled "
                  "per-call times, so their 'rest' is mostly the library's per-step "
                  "overhead; a negative rest means the per-call costs, measured after "
                  "the runs on a shared machine, came out higher than during them):", "",
                  "| method | setting | wall s | Jacobians | LUs | RHS evals | "
                  "Jacobian s | LU s | RHS s | rest s |", "|---|---|---|---|---|---|---|---|"
                  "---|---|"]
        for m in _method_order(recs):
            r = sp["best_per_method"].get(m)
            if r is None or not r.get("stats"):
                continue
            t = time_split(r, c)
            st = r["stats"]
            lines.append(f"| {m} | {r['setting']} | {r['wall_seconds']:.3f} | "
                         f"{st.get('jacobian_evals')} | {st.get('lu_decompositions')} | "
                         f"{st.get('rhs_evals')} | {t['jacobian']:.3f} | {t['lu']:.3f} | "
                         f"{t['rhs']:.3f} | {t['rest']:.3f} |")
        lines.append("")
    eu = largest_stable(records, case, "euler")
    if eu is not None and eu["steps"]:
        lines += [f"Forward Euler per-step cost ({case}, {eu['setting']}): "
                  f"{1e6 * eu['wall_seconds'] / eu['steps']:.2f} us/step "
                  f"({eu['steps']} steps in {eu['wall_seconds']:.3f} s, whole call).", ""]
    lines += ["### All runs", "",
              "| method | setting | status | omega error | wall s | repeats | spread | steps | "
              "rhs evals | state error | wall s (t_state) |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in recs:
        status = r["status"] if r["status"] in ("ok", STATE_ONLY) else \
            f"failed: {r['status']}"
        if r["status_state"] != "ok" and r["status_state"] != r["status"]:
            status += f"; t_state run: {r['status_state']}"
        status = status.replace("|", "\\|")
        lines.append(f"| {r['integrator']} | {r['setting']} | {status} | "
                     f"{_fmt(r['error_omega'])} | {_fmt(r['wall_seconds'], '.3f')} | "
                     f"{r['repeats']} | {_spread(r)} | {r['steps']} | {r['rhs_evals']} | "
                     f"{_fmt(r['error_state'])} | {_fmt(r['wall_seconds_state'], '.4f')} |")
    lines += ["", "spread = (max - min) / median of the wall times of the repeats (one run: "
              "-).", ""]
    return "\n".join(lines) + "\n"


def _spread(r: dict[str, Any]) -> str:
    spread = r.get("wall_spread")
    return "-" if spread is None else f"{100 * spread:.0f} %"


def write_work_precision(records, out: Path, provenance: Provenance, quick: bool,
                         costs: dict[str, dict[str, float]] | None = None,
                         note: str = "", target: float = OMEGA_TARGET,
                         repeats: int = REPEATS,
                         threshold: float = REPEAT_THRESHOLD) -> list[Path]:
    """work_precision.json (provenance, records, one result per case, the recommendation of
    each), .png and .md, through the study engine's report writer."""
    out = Path(out)
    png = plot_work_precision(records, out / "work_precision.png", target)
    cases = list(dict.fromkeys(r["case"] for r in records))
    results = [case_result(records, c, costs, target) for c in cases]
    recommendations = {c: recommend(records, c, target)["line"] for c in cases}
    json_path, md_path = write_report(
        out, "work_precision", "Work-precision", results, provenance,
        intro=(note + "\n\n" if note else "") + protocol_text(quick, repeats, threshold),
        extra={"records": records, "costs": costs or {}, "target": target,
               "repeats": repeats, "repeat_threshold": threshold,
               "recommendations": recommendations},
        results_key="cases")
    return [json_path, png, md_path]
