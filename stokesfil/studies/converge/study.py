"""A convergence study of one scene: refine one parameter, run every level through the sweep
engine, and verify each observable from the three finest levels.

Levels: ``N`` and ``K`` refine upwards (h = 1/N, 1/K), ``dt``, ``rtol``, ``eps`` and
``max_strain`` downwards (h = the value itself; ``max_strain`` has no effect unless a step
reaches it, which makes it the null check of a study). ``dt`` refines fixed-step runs only
and ``rtol`` adaptive ones (the other would change nothing, or not the error studied).
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ParameterError
from ...measured import is_measured
from ...model.scene import scene_to_json
from ..convergence import criterion_text, grid_convergence
from .kind import OBSERVABLES, SCENE_KIND

#: parameter -> (direction of refinement: +1 grows, -1 shrinks; h of a value)
REFINABLE = {
    "N": (+1, lambda v: 1.0 / v),
    "K": (+1, lambda v: 1.0 / v),
    "dt": (-1, lambda v: v),
    "rtol": (-1, lambda v: v),
    "eps": (-1, lambda v: v),
    # the strain bound of a step: no effect while no step reaches it (a null check)
    "max_strain": (-1, lambda v: v),
}


def refinement_levels(param: str, base: float, ratio: float, n_levels: int) -> list[float]:
    """``n_levels`` values from ``base``, each ``ratio`` times finer than the last."""
    if param not in REFINABLE:
        raise ParameterError(f"--param must be one of {', '.join(REFINABLE)}, got {param!r}")
    if not (ratio > 1.0 and math.isfinite(ratio)):
        raise ParameterError(f"--ratio must be > 1, got {ratio!r}")
    if not 3 <= n_levels <= 12:
        raise ParameterError(f"--levels must be in [3, 12], got {n_levels!r}")
    direction = REFINABLE[param][0]
    values = [base * ratio ** (direction * i) for i in range(n_levels)]
    if param == "N":
        values = [int(round(v)) for v in values]
        if len(set(values)) < len(values):
            raise ParameterError(f"--ratio {ratio:g} gives repeated N levels {values}")
    return values


def check_levels(param: str, values: list[float], step_controlled: bool) -> list[float]:
    """At least three distinct levels, and a parameter that refines the chosen method
    (step_controlled: an adaptive method run with its step-size controller)."""
    if param not in REFINABLE:
        raise ParameterError(f"--param must be one of {', '.join(REFINABLE)}, got {param!r}")
    if len(set(values)) < 3:
        raise ParameterError(f"--values needs at least three distinct levels, got {values}")
    if param == "dt" and step_controlled:
        raise ParameterError("--param dt refines fixed-step runs only (euler, rk4, "
                             "semi-implicit, or an adaptive method with --fixed-step); refine "
                             "an adaptive run with --param rtol")
    if param == "rtol" and not step_controlled:
        raise ParameterError("--param rtol refines adaptive runs only; refine a fixed-step "
                             "run with --param dt")
    return values


def study_grid(scene, param: str, values: list[float], run_options: dict[str, Any]):
    """The sweep grid of the study: the scene at every level, run options fixed."""
    from ...sweep import Grid

    grid_values: dict[str, tuple] = {"scene_json": (scene_to_json(scene),),
                                     param: tuple(values)}
    names = {p.name for p in SCENE_KIND.params}
    for key, value in run_options.items():
        if key in names and key != param and value is not None and value is not False:
            grid_values[key] = (value,)
    return Grid(SCENE_KIND.name, grid_values)


def analyse(param: str, values: list[float], rows_by_level: list[dict[str, Any] | None],
            safety_factor: float = 1.25) -> dict[str, Any]:
    """Per observable: the values per level and the three-level verdict (JSON-able)."""
    h_of = REFINABLE[param][1]
    h = [h_of(v) for v in values]
    observables = {}
    for column in OBSERVABLES:
        series = [None if r is None else r.get(column.name) for r in rows_by_level]
        finite = [(hi, v) for hi, v in zip(h, series, strict=True) if is_measured(v)]
        entry: dict[str, Any] = {"help": column.help, "values": series}
        # why each level without a value has none: the run's note, or its failure
        why = {i: ("the run failed" if r is None else
                    (r.get("notes") or {}).get(column.name, "no note recorded"))
               for i, (r, v) in enumerate(zip(rows_by_level, series, strict=True))
               if not is_measured(v)}
        if why:
            entry["not_measured"] = {str(i): note for i, note in why.items()}
        if len(finite) >= 3:
            g = grid_convergence([x for x, _ in finite], [v for _, v in finite],
                                 safety_factor=safety_factor)
            verdict = asdict(g)
            verdict["finest_h"] = verdict.pop("h")
            verdict["finest_values"] = verdict.pop("values")
            entry.update(verdict)
        else:
            status = "not measured" if not finite else "undetermined"
            notes = sorted(set(why.values()))
            entry.update(status=status, message=(
                f"{status}: measured at {len(finite)} of {len(series)} levels (3 needed); "
                + "; ".join(notes)))
        observables[column.name] = entry
    return {"param": param, "levels": values, "h": h, "observables": observables,
            "criterion": criterion_text()}


def markdown(report: dict[str, Any], command: str) -> str:
    """converge.md: one table of values per level, one of verdicts."""
    from ..engine import fmt

    a = report["analysis"]
    obs = a["observables"]
    lines = [f"# Convergence in {a['param']}", "",
             f"Generated by `{command}`. Levels {a['param']} = "
             f"{', '.join(fmt(v, '.6g') for v in a['levels'])}; the verdicts use the three "
             f"finest (Celik et al. 2008: apparent order p, Richardson extrapolation, grid "
             f"convergence index GCI with safety factor 1.25, asymptotic ratio GCI_32 / "
             f"(r^p GCI_21), near 1 in the asymptotic range). Criterion: "
             f"{a.get('criterion', criterion_text())}. An observable not measured at a "
             f"level is listed with the reason.", "",
             "| " + a["param"] + " | " + " | ".join(obs) + " |",
             "|---" * (len(obs) + 1) + "|"]
    for i, level in enumerate(a["levels"]):
        cells = [fmt(obs[name]["values"][i], ".8g") for name in obs]
        lines.append(f"| {fmt(level, '.6g')} | " + " | ".join(cells) + " |")
    lines += ["", "| observable | verdict | p | extrapolated | GCI fine | asymptotic ratio |",
              "|---|---|---|---|---|---|"]
    for name, e in obs.items():
        gci = e.get("gci_fine")
        lines.append(f"| {name} | {e.get('message', e['status'])} | {fmt(e.get('order'))} | "
                     f"{fmt(e.get('extrapolated'), '.8g')} | "
                     f"{'-' if gci is None else fmt(100 * gci, '.3g') + ' %'} | "
                     f"{fmt(e.get('asymptotic_ratio'))} |")
    lines += ["", "![differences](converge.png)", ""]
    return "\n".join(lines)


def figure(report: dict[str, Any], path: Path) -> Path:
    """Log-log |phi_i - phi_{i+1}| against h_i per observable, with the apparent order."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    a = report["analysis"]
    obs = a["observables"]
    n = len(obs)
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 2.9 * rows), squeeze=False)
    h = np.asarray(a["h"])
    for ax, (name, e) in zip(axes.ravel(), obs.items(), strict=False):
        v = np.array([np.nan if x is None else x for x in e["values"]], dtype=float)
        order = np.argsort(h)
        hs, vs = h[order], v[order]
        diff = np.abs(np.diff(vs))
        ok = np.isfinite(diff) & (diff > 0)
        if ok.any():
            ax.loglog(hs[:-1][ok], diff[ok], "o-", label="|difference|")
            p = e.get("order")
            if p is not None:
                x0, y0 = hs[0], diff[0] if ok[0] else diff[ok][0]
                xs = np.array([hs[0], hs[-2]])
                ax.loglog(xs, y0 * (xs / x0) ** p, "--", lw=0.9, label=f"slope p = {p:.2f}")
            ax.legend(fontsize=7, loc="best")
        else:
            ax.text(0.5, 0.5, "no differences", ha="center", va="center",
                    transform=ax.transAxes)
        ax.set_title(f"{name}: {e['status']}", fontsize=9)
        inverse = a["param"] in ("N", "K")
        ax.set_xticks(hs[:-1])
        ax.set_xticklabels([f"1/{1 / x:.4g}" if inverse else f"{x:.3g}" for x in hs[:-1]],
                           fontsize=7)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(f"h ({'1/' if inverse else ''}{a['param']}, finer level of each pair)")
        ax.set_ylabel("|phi_i - phi_(i+1)|")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(f"Differences between successive levels of {a['param']}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run_converge(scene, param: str, values: list[float], run_options: dict[str, Any],
                 store, out: Path, *, client=None, workers: int | None = None,
                 progress: bool = True, command: str = "") -> dict[str, Any]:
    """Run (or resume) the study into ``store`` and write converge.json / .md / .png."""
    from ...jsonio import write_json
    from ...sweep import Store, run_sweep
    from ..engine import Provenance

    prov = Provenance.start(command)
    grid = study_grid(scene, param, values, run_options)
    points = grid.points()
    summary = run_sweep(points, store, client, workers=workers, progress=progress)
    with Store(store, readonly=True) as st:
        rows = {r["key"]: r for r in st.rows(SCENE_KIND.name)}
    by_level: list[dict[str, Any] | None] = []
    failures = []
    for point in points:
        row = rows.get(point.key)
        if row is None or row["status"] != "ok":
            by_level.append(None)
            failures.append({"level": len(by_level) - 1,
                             "error": None if row is None else row["error"]})
        else:
            by_level.append(row["results"])
    if len(points) != len(values):
        raise ParameterError(f"the levels {values} of {param} do not give distinct runs")
    report = {"analysis": analyse(param, list(values), by_level), "failed_levels": failures,
              "sweep": asdict(summary), "run_options": run_options,
              "scene": scene_to_json(scene), "provenance": prov.finish().as_dict()}
    write_json(out / "converge.json", report, indent=1)
    (out / "converge.md").write_text(markdown(report, command))
    figure(report, out / "converge.png")
    return report
