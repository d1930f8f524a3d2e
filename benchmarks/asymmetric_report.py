"""What an asymmetric beat selects: reports/asymmetric/asymmetric.md from the stores that
reports/asymmetric/run_asymmetric.sh computes and the figures `stokesfil sweep plot` draws
from them (reports/asymmetric/make_report.sh runs both).

    python benchmarks/asymmetric_report.py reports/asymmetric

For each store MODEL_ASYM.sqlite present (MODEL literal or sbt; ASYM tilt, tilt8, narrow):
the locked-lag table at T = 20 and at each cell's longest horizon (the lag most Monte Carlo
starts lock to; cells where two or more lags are each held by two or more starts are
listed: multistable lags), the paper's region map from Q beside it, and the accuracy sample
(MODEL_ASYM_check.sqlite: the same points 100x tighter; omega error <= 1e-3 and lag error
<= 0.01 cycle). Then the rows (rows_tilt.sqlite) against the symmetric rows of
reports/rows/rows8.sqlite, the effective stroke of each beat (one filament, computed here:
which way it pumps), and each store's cost. A hand-written discussion.md beside the stores
is inserted after the introduction.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

from paper_maps_report import region_map

from stokesfil.integrators import integrate
from stokesfil.model.scene import single_scene
from stokesfil.observables import pumping
from stokesfil.observables.row import wrap
from stokesfil.studies.defaults import compare
from stokesfil.studies.engine.provenance import cpu_model, cpu_target
from stokesfil.studies.fidelity.maps import latest_cells
from stokesfil.sweep.store import Store

OMEGA_TOLERANCE, LAG_TOLERANCE = 1e-3, 0.01
#: the switch targets of each asymmetry, in units of pi (run_asymmetric.sh)
ASYMMETRIES = {"symmetric": (-0.15, 0.15), "tilt": (0.1, 0.4), "tilt8": (-0.025, 0.275),
               "narrow": (0.15, 0.35)}
MODELS = {"literal": "literal Stokeslets (N = 20)",
          "sbt": "slender-body theory (a = 0.05, N = 40 for M_b <= 2, 60 above)"}
STROKE_MB = (1.0, 2.0, 3.0)


def asym_text(name: str) -> str:
    lo, hi = ASYMMETRIES[name]
    return (f"{name} (theta_L, theta_R) = ({lo:g} pi, {hi:g} pi): mean {0.5 * (lo + hi):g} pi, "
            f"half-width {0.5 * (hi - lo):g} pi")


def strokes() -> tuple[list[str], dict[str, str | None]]:
    """Which way one filament (literal model, N = 20, T = 20) pumps at each asymmetry and
    M_b of STROKE_MB: the effective stroke (observables.pumping)."""
    lines = ["| beat | M_b | P = <sum f_x z> | mean \\|sum f_x z\\| | P / mean | stroke |",
             "|---|---|---|---|---|---|"]
    direction: dict[str, set] = defaultdict(set)
    for name, (lo, hi) in ASYMMETRIES.items():
        for mb in STROKE_MB:
            scene = single_scene(mb, theta_left=lo * math.pi, theta_right=hi * math.pi)
            p = pumping(integrate(scene, "bdf", 20.0), 0, 15.0)
            direction[name].add(p["stroke"])
            if p["pumping"] is None:
                lines.append(f"| {name} | {mb:g} | not measured: {p['pumping_note']} | | | |")
                continue
            lines.append(f"| {name} | {mb:g} | {p['pumping']:+.4f} | {p['pumping_scale']:.4f} | "
                         f"{p['pumping'] / p['pumping_scale']:+.3f} | {p['stroke'] or 'none'} |")
    return lines, {k: (v.pop() if len(v) == 1 else None) for k, v in direction.items()}


def lag_table(cells: list[dict], title: str) -> list[str]:
    """Rows M_b (descending), columns d: the lag most Monte Carlo starts lock to (cycles;
    a star when two or more lags are held by two or more starts each, '~' when no start
    locked, '-' where its Monte Carlo runs were not run)."""
    ds = sorted({c["d"] for c in cells})
    mbs = sorted({c["Mb"] for c in cells}, reverse=True)
    at = {(c["Mb"], c["d"]): c for c in cells}

    def entry(c):
        if c is None or not c["mc_count"]:
            return "-"
        if not c["lag_clusters"]:
            return "~"
        return f"{c['lag_clusters'][0]['lag']:+.2f}" + ("*" if c["lag_states"] >= 2 else "")

    lines = [f"**{title}**: the lag phi_2 - phi_1 most Monte Carlo starts lock to (cycles; 0 "
             "in phase, +-0.5 anti-phase; * two or more lags each held by >= 2 starts; ~ no "
             "start locked)", "", "| M_b \\ d | " + " | ".join(f"{d:g}" for d in ds) + " |",
             "|---" * (len(ds) + 1) + "|"]
    lines += [f"| {mb:g} | " + " | ".join(entry(at.get((mb, d))) for d in ds) + " |"
              for mb in mbs]
    return lines


def multistable(cells: list[dict]) -> list[str]:
    many = [c for c in cells if c["lag_states"] >= 2]
    if not many:
        return ["No cell has two lags each held by two or more starts."]
    out = [f"{len(many)} cells with more than one stable lag (lag: starts locked to it, of "
           "the Monte Carlo draws):", ""]
    for c in many:
        states = [s for s in c["lag_clusters"] if s["count"] >= 2]
        out.append(f"- M_b {c['Mb']:g}, d {c['d']:g}" + (f", T = {c['T']:g}" if "T" in c else "")
                   + ": " + ", ".join(f"{s['lag']:+.3f} ({s['count']})" for s in states)
                   + f" of {c['mc_count']}")
    return out


def starts_summary(cells: list[dict]) -> list[str]:
    """How the two deterministic starts end, over the cells where both locked."""
    both = [c for c in cells if all(c["lag_by_dphi0"].get(k) is not None
                                    for k in ("0.01", "0.49"))]
    apart = [c for c in both if abs(wrap(c["lag_by_dphi0"]["0.01"] - c["lag_by_dphi0"]["0.49"]))
             > 0.05]
    unlocked = sum(1 for c in cells if any(v is None for v in c["lag_by_dphi0"].values()))
    return [f"From dphi0 = 0.01 and 0.49: both lock in {len(both)} of {len(cells)} cells, and "
            f"to lags more than 0.05 cycle apart in {len(apart)} of them"
            + (" (" + ", ".join(f"M_b {c['Mb']:g} d {c['d']:g}: "
                                f"{c['lag_by_dphi0']['0.01']:+.2f} / "
                                f"{c['lag_by_dphi0']['0.49']:+.2f}" for c in apart[:12])
               + (", ..." if len(apart) > 12 else "") + ")" if apart else "")
            + f"; {unlocked} cells have a start that did not lock (or was not measured)."]


def accuracy(store: Path, check: Path) -> list[str]:
    """Each check run against the map run of the same (M_b, d, dphi0, T): omega error <=
    1e-3 (studies.defaults.compare) and, where the tight run's lag locked, |lag error| <=
    0.01 cycle (a map run whose lag did not lock there is a miss)."""
    def key(r):
        p = r["params"]
        return (p["Mb"], p["d"], p["dphi0"], p["T"])

    with Store(store, readonly=True) as db:
        runs = {key(r): r for r in db.rows("filament-pair") if r["mc_index"] is None}
    with Store(check, readonly=True) as db:
        checks = db.rows("filament-pair")
    met = total = excluded = 0
    worst_omega, worst_lag, misses = 0.0, 0.0, []
    for c in sorted(checks, key=key):
        m = runs.get(key(c))
        if m is None:
            continue
        graded = compare(m, c, False, OMEGA_TOLERANCE, 1.0)
        if graded["meets"] is None:
            excluded += 1
            continue
        ok, why = bool(graded["meets"]), graded["why"]
        if graded["omega_error"] is not None:
            worst_omega = max(worst_omega, graded["omega_error"])
        ref_lag = c["results"].get("lag_mean") if c["results"].get("lag_locked") else None
        if ref_lag is not None and m["status"] == "ok":
            lag = m["results"].get("lag_mean") if m["results"].get("lag_locked") else None
            if lag is None:
                ok, why = False, "the map run's lag did not lock"
            else:
                err = abs(float(wrap(lag - ref_lag)))
                worst_lag = max(worst_lag, err)
                if err > LAG_TOLERANCE:
                    ok, why = False, f"lag error {err:.3f}"
        total += 1
        met += ok
        if not ok:
            misses.append(f"M_b {key(c)[0]:g}, d {key(c)[1]:g}, dphi0 {key(c)[2]:g}, "
                          f"T {key(c)[3]:g}: {why}")
    if not total:
        return ["Accuracy sample: not computed yet (the check store has no run of a map "
                "point)."]
    rows = sorted({k[0] for k in map(key, checks)})
    return [f"Accuracy sample: {met} of {total} runs meet omega error <= {OMEGA_TOLERANCE:g} "
            f"and lag error <= {LAG_TOLERANCE:g} cycle against the same run at rtol = atol "
            f"100x tighter (M_b rows {', '.join(f'{v:g}' for v in rows)}; worst omega error "
            f"{worst_omega:.1e}, worst lag error {worst_lag:.1e}; {excluded} excluded where "
            "the tight run failed)" + (": misses " + "; ".join(misses) if misses else "") + "."]


def cost(store: Path) -> tuple[int, int, float]:
    with Store(store, readonly=True) as db:
        rows = db.rows()
    return (len(rows), sum(r["status"] != "ok" for r in rows),
            sum(r["wall_seconds"] or 0.0 for r in rows))


def pair_sections(out_dir: Path) -> tuple[list[str], list[str]]:
    lines, costs = [], []
    for model in MODELS:
        for asym in ("tilt", "tilt8", "narrow"):
            store = out_dir / f"{model}_{asym}.sqlite"
            plots = out_dir / f"{model}_{asym}"
            if not store.exists():
                lines += [f"## {model}, {asym}", "", "Not computed yet.", ""]
                continue
            n, failed, seconds = cost(store)
            costs.append(f"| {store.name} | {n} | {failed} | {seconds / 3600:.2f} |")
            check = out_dir / f"{model}_{asym}_check.sqlite"
            if check.exists():
                cn, cf, cs = cost(check)
                costs.append(f"| {check.name} | {cn} | {cf} | {cs / 3600:.2f} |")
            summary_path = plots / "pair_summary.json"
            lines += [f"## {MODELS[model]}, {asym_text(asym)}", ""]
            if not summary_path.exists():
                lines += ["No figures yet (`stokesfil sweep plot`).", ""]
                continue
            summary = json.loads(summary_path.read_text())
            s, cells = summary["setting"], summary["cells"]
            lines += [f"{summary['runs']} pair runs at T = {s['T']:g} in the main setting; "
                      f"{failed} of the store's {n} runs failed (filaments that come into "
                      "contact stop with the place and time).", "",
                      f"![lag maps]({plots.name}/fig8_lag_maps.png)", "",
                      f"![Q maps]({plots.name}/fig8_maps.png)", ""]
            lines += lag_table(cells, f"At T = {s['T']:g}") + [""]
            lines += multistable(cells) + [""] + starts_summary(cells) + [""]
            if summary["longer_horizon_cells"]:
                latest = latest_cells(summary)
                lines += lag_table(latest, "At each cell's longest horizon") + [""]
                lines += multistable(latest) + [""]
            lines += region_map(cells, f"Regions by the paper's rule at T = {s['T']:g}",
                                s["T"]) + [""]
            lines += (accuracy(store, check) if check.exists() else
                      ["Accuracy sample: not computed yet."]) + [""]
    return lines, costs


def row_section(out_dir: Path, repo: Path, stroke: str | None) -> list[str]:
    """The rows of the tilted switch and the symmetric rows at the same settings: wave
    number, spread, R, lock, and the wave's direction against the effective stroke."""
    stores = [("tilt", out_dir / "rows_tilt.sqlite"),
              ("symmetric", repo / "reports" / "rows" / "rows8.sqlite")]
    lines = ["## Rows", "",
             "A wave phi(x, t) = omega t - kappa x travels towards +x when kappa > 0. "
             "Convention: a wave is *symplectic* when it travels the way the effective stroke "
             "pumps, *antiplectic* when it travels against it. A row is one wave when the "
             "spread of kappa over its neighbours is below 0.1 cycle / l.", "",
             f"The tilted beat pumps towards {stroke or 'no single direction'} (below).", "",
             "| beat | n | M_b | d | T | runs | one wave | kappa of the waves | direction | "
             "mean R | locked |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    found = False
    for beat, store in stores:
        if not store.exists():
            lines.append(f"| {beat} | not computed yet | | | | | | | | | |")
            continue
        with Store(store, readonly=True) as db:
            rows = db.rows("filament-row")
        groups = defaultdict(list)
        for r in rows:
            p = r["params"]
            groups[(p.get("filaments"), p["Mb"], p["d"], p["T"])].append(r)
        for (n, mb, d, t_end), runs in sorted(groups.items()):
            found = True
            ok = [r["results"] for r in runs if r["status"] == "ok"
                  and r["results"].get("wave_number") is not None]
            waves = [x for x in ok if (x.get("wave_number_spread") or 1.0) < 0.1]
            kappas = ", ".join(f"{x['wave_number']:+.3f}" for x in waves) or "-"
            if waves and stroke in ("+x", "-x") and beat != "symmetric":
                along = [(x["wave_number"] > 0) == (stroke == "+x") for x in waves]
                direction = (f"{sum(along)} symplectic, {len(along) - sum(along)} "
                             "antiplectic")
            else:
                direction = ", ".join(sorted({"+x" if x["wave_number"] > 0 else "-x"
                                              for x in waves})) or "-"
            mean_r = (sum(x.get("kuramoto") or 0.0 for x in ok) / len(ok)) if ok else math.nan
            locked = sum(x.get("locked_from_t") is not None for x in ok)
            lines.append(f"| {beat} | {n} | {mb:g} | {d:g} | {t_end:g} | {len(ok)} of "
                         f"{len(runs)} | {len(waves)} | {kappas} | {direction} | "
                         f"{mean_r:.3f} | {locked} |")
    if not found:
        lines.append("| no row computed yet | | | | | | | | | | |")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out_dir", help="the directory of the stores (reports/asymmetric)")
    ap.add_argument("--out", help="the report (default OUT_DIR/asymmetric.md)")
    a = ap.parse_args()
    out_dir = Path(a.out_dir)
    repo = Path(__file__).resolve().parents[1]
    stroke_lines, direction = strokes()
    pairs, costs = pair_sections(out_dir)
    discussion = out_dir / "discussion.md"
    lines = ["# What an asymmetric beat selects", "",
             "Regenerate: `bash reports/asymmetric/run_asymmetric.sh` (the stores; resumable) "
             "then `bash reports/asymmetric/make_report.sh` (figures and this report). "
             f"The stores were computed on a 2-core {cpu_model()} (numba target "
             f"{cpu_target()}); the cost table is at the end.", "",
             "The beats: " + "; ".join(asym_text(k) for k in ASYMMETRIES) + ". Targets are "
             "signed from the wall normal, positive towards +x (docs/model.md §5). The lag "
             "is phi_2 - phi_1 of the event phases (filament 2 at x = d), its circular mean "
             "over [T*, T]; locked when its circular spread and its drift between the "
             "window's last two quarters are both below 0.02 cycle. Q is kept for the "
             "paper's comparison.", ""]
    if discussion.exists():
        lines += [discussion.read_text().strip(), ""]
    lines += ["## The effective stroke", "",
              "One filament of each beat (literal model, N = 20, T = 20, window [15, 20]): "
              "P = <sum_n f_x,n z_n> over whole beats, the force each node exerts on the "
              "fluid along x times its height (above a no-slip wall a force f_x at height z "
              "carries a far-field flux along x in proportion to f_x z). P > 0: the beat "
              "pumps towards +x, its effective stroke points to +x.", ""] + stroke_lines + [""]
    lines += pairs
    lines += row_section(out_dir, repo, direction.get("tilt")) + [""]
    lines += ["## Cost", "",
              "Run time summed over the runs of each store (each run on one core; the sweeps "
              "ran on 2 workers at nice 19 beside other work, so the wall clock was about "
              "half of it or more).", "", "| store | runs | failed | run hours |",
              "|---|---|---|---|"] + costs + ["",
              "Resume or extend: rerun `bash reports/asymmetric/run_asymmetric.sh [PART]` "
              "(a store computes only what it lacks; `--retry-failed` reruns failed runs). On "
              "a dask cluster: `SCHEDULER=tcp://HOST:8786 bash reports/asymmetric/"
              "run_asymmetric.sh` (every worker needs this package installed).", ""]
    target = Path(a.out) if a.out else out_dir / "asymmetric.md"
    target.write_text("\n".join(lines) + "\n")
    print(f"wrote {target}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
