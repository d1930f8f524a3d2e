"""``stokesfil oscillator report``: the figures and tables of reports/oscillator.

Parts (``--only`` runs one):

figure9
    One oscillator, the four (b, k) cases of the paper's figure 9 (F = tau = xi0 = X_s = 1),
    integrated with located switches and compared with the closed form.
maps
    Q over (F, d) for dphi0 = 0.01, 0.49 and 20 random draws (figure 10a-e), with the
    regions; the same maps read at a second T and a second T*, and rerun at a second
    xi_floor, with the share of cells whose region changes; the limiting cases k = 0,
    b = 0 and b = k = 0 at d = 4.
convergence
    Q of a few pairs against T and against the integrator tolerance.

Each part writes a JSON file with every number and a markdown table (tables.md collects
them); reports/oscillator/oscillator.md discusses them.
"""

from __future__ import annotations

import argparse
import math
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..jsonio import write_json
from ..measured import format_measured, is_measured
from . import closed_form as cf
from .figures import figure9, figure10
from .maps import FIXED_STARTS, cells_from_rows, region_codes
from .model import PAIR_MAP_PARAMETERS, XI_FLOOR, oscillator_pair, single_oscillator
from .run import integrate_oscillators, order_parameter, phase_difference

FIGURE9_CASES = ((0.5, 0.5), (0.5, 0.0), (0.0, 0.5), (0.0, 0.0))
#: second value of the drag floor (the map's is XI_FLOOR = 0.01)
OTHER_XI_FLOOR = 0.001


def _provenance() -> dict[str, Any]:
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, check=False).stdout.strip()
    except OSError:
        commit = ""
    load = Path("/proc/loadavg").read_text().split()[:3] if Path("/proc/loadavg").exists() \
        else []
    return {"commit": commit, "machine": platform.node(), "load_average": load,
            "date": time.strftime("%Y-%m-%d %H:%M:%S")}


def part_figure9(out: Path) -> str:
    t_end = 16.0
    cases, rows = [], []
    for b, k in FIGURE9_CASES:
        scene = single_oscillator(1.0, b=b, k=k, tau=1.0, xi0=1.0, x_switch=1.0)
        result = integrate_oscillators(scene, t_end, rtol=1e-10, sample_dt=0.005)
        segments = cf.trajectory(scene, t_end)
        roots = cf.switch_times(segments, t_end)
        x, s, _ = cf.evaluate(scene, segments, result.t)
        t_cf = np.linspace(0.0, t_end, 3201)
        _, _, v_cf = cf.evaluate(scene, segments, t_cf)
        err_t = float(np.max(np.abs(result.event_t - roots)))
        cases.append({"scene": scene, "result": result, "t_cf": t_cf, "v_cf": v_cf,
                      "switch_error": err_t})
        period = float(np.mean(np.diff(roots[1::2]))) if roots.size > 3 else float("nan")
        rows.append({"b": b, "k": k, "period_closed_form": period, "switches": int(roots.size),
                     "max_switch_time_error": err_t,
                     "max_x_error": float(np.max(np.abs(x - result.y[:, 0]))),
                     "max_s_error": float(np.max(np.abs(s - result.y[:, 1]))),
                     "steps": int(result.stats["steps"]), "integrator": result.integrator,
                     "rtol": result.settings.get("rtol")})
    figure9(cases, out / "figure9.png")
    write_json(out / "figure9.json", {"cases": rows, "provenance": _provenance()}, indent=1)
    lines = ["| b | k | period (closed form) | switches | max abs switch-time error | "
             "max abs x error | max abs s error | steps |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['b']:g} | {r['k']:g} | {r['period_closed_form']:.6f} | "
                     f"{r['switches']} | {r['max_switch_time_error']:.1e} | "
                     f"{r['max_x_error']:.1e} | {r['max_s_error']:.1e} | {r['steps']} |")
    return "## Figure 9: one oscillator against its closed form\n\n" + \
        f"{rows[0]['integrator']} at rtol {rows[0]['rtol']:g}, T = {t_end:g}.\n\n" + \
        "\n".join(lines) + "\n"


MAP_F = tuple(round(0.1 * i, 10) for i in range(1, 11))
MAP_D = (3.5, 4.0, 4.5, 5.0, 5.5, 6.0)
MAP_SETTINGS = {"T": (2000.0,), "Tstar": (1500.0,), "rtol": (1e-5,)}
MC_SEED = 2018


def sweep_rows(values: dict[str, tuple], mc: int, store: Path, workers: int | None):
    """Run (or resume) the grid on the sweep engine; its rows and the sweep summary."""
    from ..sweep import Grid, Store, run_sweep
    from .sweep_kind import KIND_NAME

    points = Grid(KIND_NAME, {"dphi0": FIXED_STARTS, **MAP_SETTINGS, **values}, mc=mc,
                  seed=MC_SEED).points()
    summary = run_sweep(points, store, workers=workers)
    keys = {p.key for p in points}
    with Store(store, readonly=True) as db:
        rows = [r for r in db.rows(KIND_NAME) if r["key"] in keys]
    return rows, summary


def sweep_rows_of_points(grids: list[tuple[dict[str, tuple], int | None]], store: Path,
                         workers: int | None):
    """Run single-point grids (values, Monte Carlo index to carry) as one sweep; their rows
    (with the carried index as mc_index, so draws and fixed starts stay apart)."""
    from ..sweep import Grid, Store, run_sweep
    from .sweep_kind import KIND_NAME

    points, index = [], {}
    for values, mc_index in grids:
        (point,) = Grid(KIND_NAME, {**MAP_SETTINGS, **values}).points()
        points.append(point)
        index[point.key] = mc_index
    summary = run_sweep(points, store, workers=workers)
    with Store(store, readonly=True) as db:
        rows = [{**r, "mc_index": index[r["key"]]} for r in db.rows(KIND_NAME)
                if r["key"] in index]
    return rows, summary


def _title(values: dict[str, Any], window: tuple[float, float], mc: int) -> str:
    p = {**PAIR_MAP_PARAMETERS, "xi_floor": XI_FLOOR, **{k: v[0] for k, v in values.items()
                                                         if len(v) == 1}}
    return (f"Oscillator pair: tau={p['tau']:g}, b={p['b']:g}, k={p['k']:g}, "
            f"X_s={p['x_switch']:g}, xi0={p['xi0']:g}, xi_floor={p['xi_floor']:g}; "
            f"Q over [{window[1]:g}, {window[0]:g}]; {mc} draws dphi0 ~ U(-0.5, 0.5); "
            f"ros34pw2 rtol {MAP_SETTINGS['rtol'][0]:g}")


def _region_table(cells, F, d) -> str:
    short = {"anti-phase": "A", "in-phase": "I", "bistable": "B", "other": "o"}
    lines = ["| d \\ F | " + " | ".join(f"{f:g}" for f in F) + " |",
             "|---" * (len(F) + 1) + "|"]
    for dv in d:
        row = [cells[(float(f), float(dv))] for f in F]
        lines.append(f"| {dv:g} | " + " | ".join(
            f"{short[c['region']]} {c['mean']:+.2f}/{c['sd']:.2f} ({c['n_anti']}A {c['n_in']}I)"
            for c in row) + " |")
    return "\n".join(lines)


def _changed(a, b) -> tuple[int, int, list]:
    """Cells of b whose region differs from a's: (same, compared, changed (F, d))."""
    changed = sorted(key for key in b if a[key]["region"] != b[key]["region"])
    return len(b) - len(changed), len(b), changed


def part_maps(out: Path, mc: int, workers: int | None, store: Path) -> str:
    grid = {"F": MAP_F, "d": MAP_D}
    rows, summary = sweep_rows(grid, mc, store, workers)
    T, T_star = MAP_SETTINGS["T"][0], MAP_SETTINGS["Tstar"][0]
    windows = {"Q": (T, T_star), "Q_half_T": (T / 2, T_star / 2),
               "Q_wide": (T, 2 * T_star - T)}
    cells = {column: cells_from_rows(rows, column) for column in windows}
    figure10(MAP_F, MAP_D, *region_codes(cells["Q"], MAP_F, MAP_D),
             _title(grid, windows["Q"], mc), out / "figure10.png")
    failed = sum(1 for r in rows if r["status"] != "ok")
    s_max = max(r["results"]["max_abs_s"] for r in rows if r["status"] == "ok")
    threshold = float(np.sqrt((PAIR_MAP_PARAMETERS["xi0"] - XI_FLOOR) /
                              PAIR_MAP_PARAMETERS["b"]))
    text = [f"## Figure 10: maps over (F, d)\n\nGrid F = {list(MAP_F)}, d = {list(MAP_D)}, "
            f"dphi0 = {list(FIXED_STARTS)} and {mc} draws per cell (seed {MC_SEED}): "
            f"{len(rows)} runs of T = {T:g} on the sweep engine ({summary.computed} computed "
            f"now in {summary.wall_seconds:.0f} s wall on {summary.workers} workers, "
            f"{summary.skipped} from the store {store.name}); the runs' own wall times sum "
            f"to {sum(r['wall_seconds'] for r in rows):.0f} s; failed runs: {failed}.\n",
            f"Regions (A anti-phase, I in-phase, B bistable, o outside the three criteria) "
            f"with mean/SD of Q over the draws and, in brackets, how many draws ended "
            f"anti-phase (Q >= 0.5) and in phase (Q <= -0.5); Q over [{T_star:g}, {T:g}]:\n",
            _region_table(cells["Q"], MAP_F, MAP_D),
            f"\nLargest |s| reached by any run: {s_max:.4f}; the drag floor acts only where "
            f"|s| >= sqrt((xi0 - xi_floor) / b) = {threshold:.4f}.",
            "\n### Sensitivity of the regions\n",
            "| variant | cells with the same region | changed cells (F, d) |", "|---|---|---|"]
    for column in ("Q_half_T", "Q_wide"):
        same, total, changed = _changed(cells["Q"], cells[column])
        te, ts = windows[column]
        text.append(f"| T = {te:g}, T* = {ts:g} (same runs) | {same}/{total} | {changed} |")
        figure10(MAP_F, MAP_D, *region_codes(cells[column], MAP_F, MAP_D),
                 _title(grid, windows[column], mc), out / f"figure10_{column}.png")
    # s starts at 0 and relaxes towards +-F, so |s| < F: the floor can only act for
    # F > threshold, and only those columns are rerun at the second floor, from the same
    # dphi0 values as the main map (the engine seeds its draws by the other parameters, so
    # --mc at another floor would draw new values) and, as a measure of the sampling noise
    # of 20 draws, with fresh draws
    floor_F = tuple(f for f in MAP_F if f > threshold)
    same_draws = [r for r in rows if r["params"]["F"] in floor_F]
    floor_rows, floor_summary = sweep_rows_of_points(
        [({"F": (r["params"]["F"],), "d": (r["params"]["d"],), "dphi0": (r["params"]["dphi0"],),
           "xi_floor": (OTHER_XI_FLOOR,)}, r.get("mc_index")) for r in same_draws],
        store, workers)
    floor_cells = cells_from_rows(floor_rows, "Q")
    same, total, changed = _changed(cells["Q"], floor_cells)
    text.append(f"| xi_floor = {OTHER_XI_FLOOR:g}, same dphi0 values (F > {threshold:.3f}) | "
                f"{same}/{total} | {changed} |")
    by_start = {(r["params"]["F"], r["params"]["d"], r["params"]["dphi0"]): r["results"]["Q"]
                for r in same_draws}
    pairs = [(by_start[(r["params"]["F"], r["params"]["d"], r["params"]["dphi0"])],
              r["results"]["Q"]) for r in floor_rows]
    # runs whose Q is not measured (None) at either floor have no change of Q to report
    q_diff = max((abs(a - b) for a, b in pairs if is_measured(a) and is_measured(b)),
                 default=math.nan)
    fresh_rows, fresh_summary = sweep_rows({"F": floor_F, "d": MAP_D,
                                            "xi_floor": (OTHER_XI_FLOOR,)}, mc, store, workers)
    fresh_cells = cells_from_rows(fresh_rows, "Q")
    same_f, total_f, changed_f = _changed(cells["Q"], fresh_cells)
    text.append(f"| xi_floor = {OTHER_XI_FLOOR:g}, fresh draws (sampling noise) | "
                f"{same_f}/{total_f} | {changed_f} |")
    text.append(f"\nxi_floor = {OTHER_XI_FLOOR:g} against {XI_FLOOR:g} from the same dphi0: "
                f"largest |change of Q| over {len(floor_rows)} runs: {q_diff:.2e} "
                f"({floor_summary.wall_seconds:.0f} s wall for the runs computed now). For "
                f"F <= {threshold:.3f} the floor cannot act (|s| < F). The fresh draws change "
                f"only cells where 0, 1 or 2 of the 20 draws fall in the narrow anti-phase "
                f"basin.")
    write_json(out / "maps.json", {
        "grid": {"F": MAP_F, "d": MAP_D, "dphi0": FIXED_STARTS, "mc": mc, "seed": MC_SEED,
                 **MAP_SETTINGS},
        "cells": {column: _cells_json(c) for column, c in cells.items()},
        "cells_xi_floor_same_draws": _cells_json(floor_cells),
        "cells_xi_floor_fresh_draws": _cells_json(fresh_cells),
        "xi_floor_largest_Q_change": q_diff,
        "sweep_wall_seconds": {"map": summary.wall_seconds,
                               "xi_floor_same_draws": floor_summary.wall_seconds,
                               "xi_floor_fresh_draws": fresh_summary.wall_seconds},
        "largest_abs_s": s_max, "provenance": _provenance()})
    text.append(part_limits(out, mc, workers, store))
    return "\n".join(text) + "\n"


def _cells_json(cells) -> list[dict[str, Any]]:
    return [{"F": k[0], "d": k[1], **{kk: v for kk, v in c.items() if kk != "fixed"},
             "fixed": {f"{s:g}": q for s, q in c["fixed"].items()}}
            for k, c in sorted(cells.items())]


def part_limits(out: Path, mc: int, workers: int | None, store: Path) -> str:
    """k = 0, b = 0 and b = k = 0 at d = 4 (the paper's limiting statements)."""
    lines = ["\n### Limiting cases at d = 4\n",
             "| case | F | Q (dphi0 = 0.01) | Q (dphi0 = 0.49) | mean Q | SD Q | region |",
             "|---|---|---|---|---|---|---|"]
    store_json = {}
    for name, changes in (("k = 0", {"k": (0.0,)}), ("b = 0", {"b": (0.0,)}),
                          ("b = k = 0", {"b": (0.0,), "k": (0.0,)})):
        values = {"F": (0.2, 0.5, 0.9), "d": (4.0,), **changes}
        rows, _ = sweep_rows(values, mc, store, workers)
        cells = cells_from_rows(rows, "Q")
        store_json[name] = _cells_json(cells)
        for F in values["F"]:
            c = cells[(F, 4.0)]
            lines.append(f"| {name} | {F:g} | {c['fixed'][0.01]:+.3f} | "
                         f"{c['fixed'][0.49]:+.3f} | {c['mean']:+.3f} | {c['sd']:.3f} | "
                         f"{c['region']} |")
    drift = []
    for dphi0 in np.random.default_rng(MC_SEED).uniform(-0.5, 0.5, 5):
        res = integrate_oscillators(oscillator_pair(0.5, 4.0, dphi0, b=0.0, k=0.0), 2000.0)
        drift.append(float(np.max(np.abs((phase_difference(res) - dphi0 + 0.5) % 1 - 0.5))))
    write_json(out / "limits.json", {"cells": store_json, "b0k0_phase_drift": drift,
                                     "provenance": _provenance()})
    lines.append(f"\nb = k = 0, F = 0.5, d = 4: largest |phi_2 - phi_1 - dphi0| over T = 2000 "
                 f"for 5 random dphi0: {max(drift):.1e} (the phase difference persists).")
    return "\n".join(lines)


def part_convergence(out: Path) -> str:
    windows = ((400.0, 300.0), (1000.0, 750.0), (2000.0, 1500.0), (4000.0, 3000.0))
    rtols = (1e-4, 1e-5, 1e-6, 1e-8)
    rows = []
    for F, d, dphi0 in ((0.2, 4.0, 0.3), (0.5, 4.0, 0.01), (0.5, 4.0, 0.49), (0.9, 4.0, 0.3),
                        (0.1, 6.0, 0.3)):
        for rtol in rtols:
            res = integrate_oscillators(oscillator_pair(F, d, dphi0), windows[-1][0],
                                        rtol=rtol, sample_dt=10.0)
            rows.append({"F": F, "d": d, "dphi0": dphi0, "rtol": rtol,
                         "steps": int(res.stats["steps"]),
                         "Q": [order_parameter(res, ts, te) for te, ts in windows]})
    write_json(out / "convergence.json", {"windows": windows, "rows": rows,
                                          "provenance": _provenance()})
    head = "| F | d | dphi0 | rtol | steps to T = 4000 | " + " | ".join(
        f"Q [{ts:g}, {te:g}]" for te, ts in windows) + " |"
    lines = ["## Q against T and the tolerance\n", head, "|---" * (5 + len(windows)) + "|"]
    for r in rows:
        lines.append(f"| {r['F']:g} | {r['d']:g} | {r['dphi0']:g} | {r['rtol']:g} | "
                     f"{r['steps']} | "
                     + " | ".join(format_measured(q, "+.5f") for q in r["Q"]) + " |")
    return "\n".join(lines) + "\n"


def main(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    parts = [args.only] if args.only else ["figure9", "convergence", "maps"]
    for part in parts:
        wall0 = time.perf_counter()
        if part == "figure9":
            text = part_figure9(out)
        elif part == "convergence":
            text = part_convergence(out)
        else:
            text = part_maps(out, args.mc, args.workers, Path(args.store))
        text += f"\n(part {part}: {time.perf_counter() - wall0:.0f} s wall, " \
                f"load average {' '.join(_provenance()['load_average'])})\n"
        (out / f"tables_{part}.md").write_text(text)
        print(text)
    return 0
