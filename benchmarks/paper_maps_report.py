"""The paper's grids for one model, at its horizon and at >= 50 beats: a Markdown report
from the summary that ``stokesfil sweep plot`` writes (issue "the pair question at the
paper's resolution").

    python -m stokesfil sweep plot reports/sweep/paper_T20.sqlite --out reports/sweep/paper_T20
    python benchmarks/paper_maps_report.py reports/sweep/paper_T20 \
        --out reports/sweep/paper_T20.md --store reports/sweep/paper_T20.sqlite \
        --check reports/sweep/paper_T20_check.sqlite
    python benchmarks/paper_maps_report.py reports/sweep/paper_maps \
        --out reports/sweep/paper_maps.md --store reports/sweep/paper_maps.sqlite \
        --check reports/defaults/defaults.sqlite --check-rtol 3.16e-8

Reads ``pair_summary.json`` (cells of the main setting, cells of the longer horizon, the
region changes and the drift of Q) and writes: the region map at each horizon (one letter per
cell), the cells whose region changes, the share of runs whose Q still drifts, and the
paper's statements read off the cells, each with the numbers that decide it. With ``--store``
and ``--check``: each run of the check store (the same point at a tighter tolerance) against
its map run, graded omega error <= 1e-3 and |dQ| <= 0.01.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections import Counter
from pathlib import Path

from stokesfil.model.scene import HYDRODYNAMIC_MODELS
from stokesfil.studies.defaults import compare
from stokesfil.studies.fidelity.maps import MIN_DRAWS, latest_cells
from stokesfil.sweep.figures import per_row_text
from stokesfil.sweep.store import Store

OMEGA_TOLERANCE, Q_TOLERANCE = 1e-3, 0.01
LETTER = {"in-phase": "I", "anti-phase": "A", "bistable": "B", "unclassified": "."}


def region_map(cells: list[dict], title: str, main_t: float,
               pending: set[tuple[float, float]] = frozenset()) -> list[str]:
    """One letter per cell; a cell at ``main_t`` in a row where others reached a longer
    horizon is starred, and the note says why: its longer horizon is not all computed yet
    (``pending``: (M_b, d) of the incomplete longer cells) or too few of its runs there
    ended to classify it."""
    ds = sorted({c["d"] for c in cells})
    mbs = sorted({c["Mb"] for c in cells}, reverse=True)
    at = {(c["Mb"], c["d"]): c for c in cells}
    lines = [f"**{title}** (I in-phase, A anti-phase, B bistable, . unclassified; rows M_b, "
             "columns d)", "", "| M_b \\ d | " + " | ".join(f"{d:g}" for d in ds) + " |",
             "|---" * (len(ds) + 1) + "|"]
    # a cell still at the main T in a row where others have a longer one: its longer
    # horizon is not computed (yet)
    longest_in_row = {mb: max(c.get("T") or 0.0 for c in cells if c["Mb"] == mb) for mb in mbs}
    behind = {k for k, c in at.items() if (c.get("T") or 0.0) < longest_in_row[k[0]]}

    # a cell classified from fewer Monte Carlo starts than a map cell needs (the others
    # failed): marked, since the paper's rule is meant for its 20
    few = {k for k, c in at.items() if c.get("mc_count", MIN_DRAWS) < MIN_DRAWS}

    def letter(key):
        return LETTER[at[key]["region"]] + ("*" if key in behind else "") + (
            "†" if key in few else "")

    for mb in mbs:
        lines.append(f"| {mb:g} | " + " | ".join(
            letter((mb, d)) if (mb, d) in at else " " for d in ds) + " |")
    counts = Counter(c["region"] for c in cells)
    lines += ["", "Cells per region: " + ", ".join(f"{r} {counts.get(r, 0)}"
                                                    for r in LETTER) + "."]
    if few:
        lines += ["", f"† {len(few)} cells classified from fewer than {MIN_DRAWS} Monte Carlo "
                  "starts, the others having failed (" + ", ".join(
                      f"M_b {mb:g}, d {d:g}: {at[(mb, d)]['mc_count']}"
                      for mb, d in sorted(few)) + "); the fidelity report leaves them out."]
    waiting = sorted(k for k in behind if k in pending)
    stopped = sorted(k for k in behind if k not in pending)
    if waiting:
        lines += ["", f"\\* {len(waiting)} cells at T = {main_t:g} only: the longer horizon of "
                  "their M_b row is not computed there yet."]
    if stopped:
        lines += ["", f"\\* {len(stopped)} cells at T = {main_t:g} only ("
                  + ", ".join(f"M_b {mb:g}, d {d:g}" for mb, d in stopped)
                  + "): their longer horizon was computed, but too few of its runs ended to "
                  "classify them (the failed runs and their errors: `stokesfil sweep show "
                  "STORE`)."]
    return lines


def mean(values) -> float:
    values = [v for v in values if v is not None and not math.isnan(v)]
    return sum(values) / len(values) if values else math.nan


def statements(cells: list[dict], label: str) -> list[str]:
    """The paper's statements read off the cells (regions by the paper's rule)."""
    def share(rows, region) -> str:
        rows = list(rows)
        if not rows:
            return "no cells"
        return f"{sum(c['region'] == region for c in rows) / len(rows):.0%}"

    low = [c for c in cells if c["Mb"] <= 1.0]
    mid = [c for c in cells if 1.2 <= c["Mb"] <= 2.0]
    high = [c for c in cells if c["Mb"] >= 2.4]
    lines = [f"- in-phase at small M_b (<= 1): {share(low, 'in-phase')} of those cells "
             f"in-phase, {share(low, 'bistable')} bistable ({label})",
             f"- anti-phase at intermediate M_b (1.2 .. 2): {share(mid, 'anti-phase')} "
             f"anti-phase",
             f"- return to in-phase and bistability at large M_b (>= 2.4): "
             f"{share(high, 'in-phase')} in-phase, {share(high, 'bistable')} "
             f"bistable, {share(high, 'anti-phase')} anti-phase"]
    at2 = sorted((c for c in cells if c["Mb"] == 2.0), key=lambda c: c["d"])
    if at2:
        lines.append("- the d dependence at M_b = 2: " + ", ".join(
            f"d {c['d']:g}: {LETTER[c['region']]} (<Q> {c['mc_mean']:+.2f})" for c in at2))
    ratios = {"in-phase": [], "anti-phase": []}
    for c in cells:
        single = c.get("single_omega")
        if not single:
            continue
        for start, q in c.get("Q_by_dphi0", {}).items():
            w = c.get("omega_by_dphi0", {}).get(start)
            if q is None or w is None or (isinstance(q, float) and math.isnan(q)):
                continue
            if q <= -0.9:
                ratios["in-phase"].append(w / single)
            elif q >= 0.9:
                ratios["anti-phase"].append(w / single)
    if ratios["in-phase"] or ratios["anti-phase"]:
        def ratio(kind, rule):
            values = ratios[kind]
            if not values:
                return f"no {kind} runs ({rule})"
            return f"{mean(values):.3f} over {len(values)} {kind} runs ({rule})"

        lines.append(
            "- faster in-phase, slower anti-phase beating: omega_pair / omega_single = "
            f"{ratio('in-phase', 'Q <= -0.9')}, {ratio('anti-phase', 'Q >= 0.9')}; the "
            "fixed starts")
    else:
        lines.append("- faster in-phase, slower anti-phase beating: not measured (no "
                     "single-filament rows of the same setting in the store)")
    return lines


def accuracy(stores: list[Path], checks_in: list[Path], check_rtol: float | None = None
             ) -> list[str]:
    """Each check run against the map run of the same (M_b, d, dphi0, T), graded by the rule
    of ``stokesfil study defaults`` (:func:`stokesfil.studies.defaults.compare`: an omega or
    Q not measured is a miss; a failed check run is excluded)."""
    def key(r):
        p = r["params"]
        return (p["Mb"], p["d"], p["dphi0"], p["T"])

    main_runs, checks = {}, []
    for store in stores:
        with Store(store, readonly=True) as db:
            main_runs.update({key(r): r for r in db.rows("filament-pair")
                              if r["mc_index"] is None})
    for check in checks_in:
        with Store(check, readonly=True) as db:
            checks += [r for r in db.rows("filament-pair")
                       if check_rtol is None or math.isclose(r["params"].get("rtol") or 0.0,
                                                             check_rtol, rel_tol=1e-9)]
    lines = ["| M_b | d | dphi0 | T | Q (map) | Q (tight) | \\|dQ\\| | omega error | meets |",
             "|---|---|---|---|---|---|---|---|---|"]
    met = total = excluded = 0
    sampled = []
    for c in sorted(checks, key=key):
        m = main_runs.get(key(c))
        if m is None:
            continue
        graded = compare(m, c, True, OMEGA_TOLERANCE, Q_TOLERANCE)
        if graded["meets"] is None:
            excluded += 1
            continue
        met += graded["meets"]
        total += 1
        sampled.append(key(c))
        fmt = lambda q: "-" if q is None else f"{q:+.4f}"  # noqa: E731
        dq, omega = graded["dq"], graded["omega_error"]
        lines.append(f"| {key(c)[0]:g} | {key(c)[1]:g} | {key(c)[2]:g} | {key(c)[3]:g} | "
                     f"{fmt(m['results'].get('Q'))} | {fmt(c['results'].get('Q'))} | "
                     f"{'-' if dq is None else f'{dq:.1e}'} | "
                     f"{'-' if omega is None else f'{omega:.1e}'} | "
                     f"{'yes' if graded['meets'] else '**no** (' + graded['why'] + ')'} |")
    rows = sorted({k[0] for k in sampled})
    per_row = Counter(k[0] for k in sampled)
    head = [f"{met} of {total} sampled runs meet omega error <= {OMEGA_TOLERANCE:g} and "
            f"|dQ| <= {Q_TOLERANCE:g} against the same run at rtol = atol 100x tighter "
            f"(dphi0 = {', '.join(f'{v:g}' for v in sorted({k[2] for k in sampled}))} at "
            f"d = {', '.join(f'{v:g}' for v in sorted({k[1] for k in sampled}))} of the M_b "
            f"rows {', '.join(f'{v:g}' for v in rows)}, {min(per_row.values(), default=0)} "
            f"to {max(per_row.values(), default=0)} runs a row, at the horizons "
            f"{', '.join(f'{v:g}' for v in sorted({k[3] for k in sampled}))}; {excluded} "
            "excluded where the tight run failed).", ""]
    return head + lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("plots", help="directory of `stokesfil sweep plot` (pair_summary.json)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--store", nargs="+", help="the map store(s) (with --check)")
    ap.add_argument("--check", nargs="+", help="store(s) of the same points at a tighter "
                    "tolerance")
    ap.add_argument("--check-rtol", type=float, help="only the check store's runs at this "
                    "rtol (a store of several settings, e.g. the defaults study's)")
    a = ap.parse_args()
    plots = os.path.relpath(a.plots, Path(a.out).parent)  # the figures, from the report
    summary = json.loads((Path(a.plots) / "pair_summary.json").read_text())
    s = summary["setting"]
    latest = latest_cells(summary)
    t_long = sorted({c["T"] for c in summary["longer_horizon_cells"]})
    model = s.get("hydrodynamics", "stokeslets")
    eps = "" if model in HYDRODYNAMIC_MODELS else f", eps = {s['eps']:g}"  # sbt: regularized by a
    resolution = f"N = {s['N']}" if "N" in s else per_row_text(
        {"N": {float(mb): v for mb, v in summary["per_row"]["N"].items()}})
    title = "literal model" if model == "stokeslets" else \
        f"the literal mechanics under {model} (a = {s['a']:g})"
    lines = [f"# The paper's grids: {title}, two horizons", "",
             f"Setting: {resolution}, K = {s['K']:g}{eps}, "
             f"{s['integrator']} rtol {s.get('rtol')}, T = {s['T']:g}, T* = {s['Tstar']:g}; "
             f"{summary['runs']} runs at T = {s['T']:g} "
             f"({summary['run_seconds'] / 60:.1f} min of run time). Longer horizons "
             f"(T* = 0.75 T): T = {', '.join(f'{t:g}' for t in t_long) or 'none'}.", "",
             f"![maps]({plots}/fig8_maps.png)", "",
             f"![figure 6]({plots}/fig6_q_vs_mb_and_d.png)", "",
             f"![the longer horizon]({plots}/fig6_longer_horizon.png)", ""]
    lines += region_map(summary["cells"], f"At T = {s['T']:g}", s["T"]) + [""]
    partial = summary.get("incomplete_longer_cells", [])
    lines += region_map(latest, "At each cell's longest horizon (>= 50 beats of one "
                                "filament)", s["T"], {(c["Mb"], c["d"]) for c in partial}) + [""]
    if partial:
        lines += [f"Left out at the longer horizon, its Monte Carlo runs not all computed "
                  f"yet (the store resumes): {len(partial)} cells, " + ", ".join(
                      f"(M_b {c['Mb']:g}, d {c['d']:g}, T = {c['T']:g}: {c['tried']} of "
                      f"{c['of']})" for c in partial) + ".", ""]
    changes = summary["region_changes"]
    lines += [f"## Cells whose region changes with the horizon ({len(changes)})", ""]
    if changes:
        lines += ["| M_b | d | at T = 20 | longer T | at the longer T |", "|---|---|---|---|---|"]
        lines += [f"| {c['Mb']:g} | {c['d']:g} | {c['region_at_T']} | {c['T']:g} | "
                  f"{c['region_at_longest_T']} |" for c in changes]
    else:
        lines.append("None.")
    lines += ["", "## Runs whose Q still drifts", "",
              "A run drifts when its Q over the window's 3rd quarter and over its 4th differ "
              "by more than 0.1; rows stored before the quarters were recorded are counted "
              "apart.", "",
              "| T | runs | with quarters | drifting | share |", "|---|---|---|---|---|"]
    for d in summary["q_drift"]:
        share = "-" if d["share_drifting"] is None else f"{d['share_drifting']:.1%}"
        lines.append(f"| {d['T']:g} | {d['runs']} | {d['runs_with_quarters']} | "
                     f"{d['drifting']} | {share} |")
    if a.store and a.check:
        lines += ["", "## Accuracy of the map cells", ""] + accuracy(
            [Path(p) for p in a.store], [Path(p) for p in a.check], a.check_rtol)
    lines += ["", "## The paper's statements", "", f"At T = {s['T']:g}:", ""]
    lines += statements(summary["cells"], f"T = {s['T']:g}")
    lines += ["", "At each cell's longest horizon:", ""]
    lines += statements(latest, "longest T")
    Path(a.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
