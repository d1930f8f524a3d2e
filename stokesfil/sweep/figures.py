"""Figures of a pair sweep, drawn from store rows (the paper's figures 6, 7 and 8).

- ``fig6_q_vs_mb_and_d.png``: Q against M_b at the most-run d (6a: the deterministic starts;
  6b: Monte Carlo values, mean and SD) and against d at the most-run M_b (6c, 6d);
- ``fig7_omega.png``: the pair's omega against M_b and d with the single-filament omega
  (rows of kind ``filament`` with the same settings) overlaid;
- ``fig8_maps.png``: Q over (d, M_b) from dphi0 = 0.01 and 0.49, mean and SD over the
  Monte Carlo draws, and the regions by the paper's rule (:func:`classify`);
- ``fig8_lag_maps.png``: the locked phase lag over (d, M_b) on a cyclic colour map, from
  both starts and the lag most Monte Carlo starts lock to, the number of distinct lags two
  or more starts lock to (:func:`lag_states`), next to the Monte Carlo mean of Q;
- ``pair_summary.json``: the numbers behind them (per (M_b, d): Q of each start, Monte Carlo
  mean, SD, count, region, the locked lags and their clusters).

Only rows of one setting are combined: the most common (N, K, eps, switch targets, wall,
coupling, T, T*, integrator, tolerances) among the pair rows; the figures state it, with the
number of runs and their summed run time.
"""

from __future__ import annotations

import json
import math
import sys
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from ..jsonio import write_json  # noqa: E402
from ..model.scene import HYDRODYNAMIC_MODELS  # noqa: E402
from ..observables.row import lag_clusters  # noqa: E402

SWEPT = ("Mb", "d", "dphi0")
DETERMINISTIC_STARTS = (0.0, 0.01, 0.49, 0.5)
#: the paper's rule (docs/model.md §6): |<Q>| >= 0.5 with SD < 0.2 is stable, SD > 0.2 with
#: |<Q>| <= 0.5 is bistable
SD_BISTABLE = 0.2
REGIONS = ("in-phase", "anti-phase", "bistable", "unclassified")
REGION_COLOURS = ("tab:blue", "tab:red", "tab:olive", "0.85")


def classify(mean: float, sd: float) -> str:
    """Region of a Monte Carlo cell by the paper's rule: in-phase (<Q> <= -0.5, SD < 0.2),
    anti-phase (<Q> >= 0.5, SD < 0.2), bistable (<Q> in [-0.5, 0.5], SD > 0.2); any other
    cell (a large SD with a mean beyond +-0.5, a small SD near 0) is unclassified."""
    if not (math.isfinite(mean) and math.isfinite(sd)):
        return "unclassified"
    if sd < SD_BISTABLE and mean >= 0.5:
        return "anti-phase"
    if sd < SD_BISTABLE and mean <= -0.5:
        return "in-phase"
    if sd > SD_BISTABLE and -0.5 <= mean <= 0.5:
        return "bistable"
    return "unclassified"


def setting_of(params: dict[str, Any]) -> str:
    """The non-swept parameters of a row as canonical JSON (rows of one setting combine).

    A slender-body model's rows leave out the Stokeslet eps: the sweep resolves it from N
    (1/N) and stores it, but those models regularize by their radius a and never read it,
    so rows that differ only in N (``sweep plot --per-row N``) are one setting."""
    inert = ("eps",) if params.get("hydrodynamics") in HYDRODYNAMIC_MODELS else ()
    return json.dumps({k: v for k, v in params.items() if k not in SWEPT + inert},
                      sort_keys=True)


def main_setting(rows: list[dict[str, Any]], kind: str = "filament-pair") -> dict | None:
    counts = Counter(setting_of(r["params"]) for r in rows
                     if r["kind"] == kind and r["status"] == "ok")
    return json.loads(counts.most_common(1)[0][0]) if counts else None


def per_row_values(rows: list[dict[str, Any]]) -> dict[str, dict[float, list]]:
    """Of rows drawn with ``sweep plot --per-row``: per parameter, M_b -> its values."""
    out: dict[str, dict[float, set]] = defaultdict(lambda: defaultdict(set))
    for r in rows:
        for name, value in r.get("per_row", {}).items():
            out[name][r["params"]["Mb"]].add(value)
    return {name: {mb: sorted(v) for mb, v in sorted(by_mb.items())}
            for name, by_mb in out.items()}


def per_row_text(values: dict[str, dict[float, list]]) -> str:
    """'N = 40 (M_b 0.6 .. 2), 60 (M_b 2.2 .. 3)': each value with the M_b rows it holds."""
    parts = []
    for name, by_mb in values.items():
        runs: list[tuple[Any, list[float]]] = []
        for mb, vals in by_mb.items():
            v = "/".join(f"{x:g}" if isinstance(x, float) else str(x) for x in vals)
            if runs and runs[-1][0] == v:
                runs[-1][1].append(mb)
            else:
                runs.append((v, [mb]))
        parts.append(f"{name} = " + ", ".join(
            f"{v} (M_b {m[0]:g}" + (f" .. {m[-1]:g})" if len(m) > 1 else ")") for v, m in runs))
    return "; ".join(parts)


def setting_text(s: dict[str, Any], per_row: dict[str, dict[float, list]] | None = None
                 ) -> str:
    tol = f", rtol {s['rtol']:g}" if s.get("rtol") is not None else f", dt {s['dt']:g}"
    model = f", {s['hydrodynamics']} a = {s['a']:g}" if "hydrodynamics" in s else ""
    resolution = per_row_text({"N": per_row["N"]}) if per_row and "N" in per_row else \
        f"N = {s['N']}"
    # the slender-body models regularize by their radius a, not by the Stokeslet eps
    eps = "" if s.get("hydrodynamics") in HYDRODYNAMIC_MODELS else f", eps = {s['eps']:g}"
    return (f"{resolution}, K = {s['K']:g}{eps}{model}, "
            f"{'wall' if s.get('wall', True) else 'free space'}, T = {s['T']:g}, "
            f"T* = {s['Tstar']:g}, {s['integrator']}{tol}")


def cells(rows: list[dict[str, Any]], setting: dict[str, Any]) -> dict[tuple, dict]:
    """Per (M_b, d): the Q (and omegas) of each deterministic start, the Monte Carlo Qs."""
    key = json.dumps(setting, sort_keys=True)
    out: dict[tuple, dict] = defaultdict(lambda: {"starts": {}, "mc": [], "omega": {},
                                                  "lag": {}, "mc_lag": []})
    for r in rows:
        if r["kind"] != "filament-pair" or r["status"] != "ok" or \
                setting_of(r["params"]) != key:
            continue
        p, res = r["params"], r["results"]
        cell = out[(p["Mb"], p["d"])]
        q = res.get("Q")
        # the locked lag (cycles); NaN where it was not measured or did not lock
        lag = res["lag_mean"] if res.get("lag_locked") else np.nan
        if r["mc_index"] is not None:
            cell["mc"].append(np.nan if q is None else q)
            cell.setdefault("mc_omega", []).append(_pair_omega(res))
            cell["mc_lag"].append(lag)
        else:
            cell["starts"][p["dphi0"]] = np.nan if q is None else q
            cell["omega"][p["dphi0"]] = _pair_omega(res)
            cell["lag"][p["dphi0"]] = lag
    for cell in out.values():
        mc = np.array(cell["mc"], dtype=float)
        cell["mc_mean"] = float(np.mean(mc)) if mc.size else math.nan
        cell["mc_sd"] = float(np.std(mc, ddof=1)) if mc.size > 1 else math.nan
        cell["region"] = classify(cell["mc_mean"], cell["mc_sd"])
        locked = np.array(cell["mc_lag"], dtype=float)
        locked = locked[np.isfinite(locked)]
        cell["mc_locked"] = int(locked.size)
        cell["lag_clusters"] = lag_clusters(locked)
    return dict(out)


def lag_states(cell: dict) -> list[dict[str, Any]]:
    """The lags a cell's Monte Carlo starts lock to, each held by two or more starts (a
    lag reached once may be a slow transient): more than one means multistable lags."""
    return [c for c in cell["lag_clusters"] if c["count"] >= 2]


def _without_horizon(setting: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in setting.items() if k not in ("T", "Tstar")}


def _same_but_horizon(row: dict[str, Any], base: dict[str, Any]) -> bool:
    """An ok pair row whose setting is ``base`` (a setting without T and T*) at any T."""
    return (row["kind"] == "filament-pair" and row["status"] == "ok"
            and _without_horizon(json.loads(setting_of(row["params"]))) == base)


def longer_horizon_cells(rows: list[dict[str, Any]], setting: dict[str, Any]
                         ) -> tuple[dict, list[dict[str, Any]]]:
    """Cells of runs with the main setting except a longer T (and its T*): per (M_b, d) the
    longest such T whose Monte Carlo runs are all there (as many tried, ok or failed, as at
    the main T), with the cells() fields and "T", "Tstar"; and the longer horizons left out
    because they are not complete yet (a sweep stopped in that grid), as {"Mb", "d", "T",
    "tried", "of"}."""
    base = _without_horizon(setting)
    tried: Counter = Counter()  # Monte Carlo runs per (M_b, d, T), ok or failed
    horizons: dict[tuple, dict[float, float]] = defaultdict(dict)  # cell -> {T: T*}
    for r in rows:
        p = r["params"]
        if r["kind"] != "filament-pair" or \
                _without_horizon(json.loads(setting_of(p))) != base:
            continue
        if r["mc_index"] is not None:
            tried[(p["Mb"], p["d"], p["T"])] += 1
        if r["status"] == "ok" and p["T"] > setting["T"]:
            horizons[(p["Mb"], p["d"])].setdefault(p["T"], p["Tstar"])
    out, incomplete = {}, []
    by_horizon: dict[tuple, dict] = {}  # cells() of each longer horizon, computed once
    for (mb, d), ts in horizons.items():
        of = tried[(mb, d, setting["T"])]
        for t_end in sorted(ts, reverse=True):
            if tried[(mb, d, t_end)] < of:
                incomplete.append({"Mb": mb, "d": d, "T": t_end,
                                   "tried": tried[(mb, d, t_end)], "of": of})
                continue
            key = (t_end, ts[t_end])
            if key not in by_horizon:
                by_horizon[key] = cells(rows, {**setting, "T": t_end, "Tstar": ts[t_end]})
            c = by_horizon[key].get((mb, d))
            if c is not None:
                out[(mb, d)] = {**c, "T": t_end, "Tstar": ts[t_end]}
            break
    return out, sorted(incomplete, key=lambda c: (c["Mb"], c["d"], c["T"]))


#: |Q over the window's 3rd quarter - Q over its 4th| above this: Q still drifts
Q_DRIFT = 0.1


def q_drift(rows: list[dict[str, Any]], setting: dict[str, Any]) -> list[dict[str, Any]]:
    """Per horizon T of the main setting's pair runs (all else equal): how many runs carry
    Q over the window's last two quarters (rows stored before those existed do not), and
    how many of them still drift (the two differ by more than :data:`Q_DRIFT`)."""
    base = _without_horizon(setting)
    by_t: dict[float, list[float]] = defaultdict(list)
    total: Counter = Counter()
    for r in rows:
        p, res = r["params"], r["results"]
        if not _same_but_horizon(r, base):
            continue
        total[p["T"]] += 1
        if res.get("Q_q3") is not None and res.get("Q_q4") is not None:
            by_t[p["T"]].append(abs(res["Q_q3"] - res["Q_q4"]))
    return [{"T": t, "runs": total[t], "runs_with_quarters": len(by_t[t]),
             "drifting": int(sum(x > Q_DRIFT for x in by_t[t])),
             "share_drifting": (float(np.mean([x > Q_DRIFT for x in by_t[t]]))
                                if by_t[t] else None)}
            for t in sorted(total)]


def _pair_omega(res: dict[str, Any]) -> float:
    w = [res.get("omega_1"), res.get("omega_2")]
    w = [x for x in w if x is not None]
    return float(np.mean(w)) if w else math.nan


def single_omegas(rows: list[dict[str, Any]], setting: dict[str, Any]) -> dict[float, float]:
    """omega of single-filament rows whose scene and run settings match the pair's."""
    want = {k: v for k, v in setting.items() if k != "coupled"}
    out = {}
    for r in rows:
        if r["kind"] == "filament" and r["status"] == "ok":
            p = r["params"]
            if json.loads(setting_of(p)) == want and r["results"].get("omega") is not None:
                out[p["Mb"]] = r["results"]["omega"]
    return out


def _longest_line(table: dict[tuple, dict], along: str) -> float:
    """The d (along 'Mb') or M_b (along 'd') whose line has the most cells (ties: the one
    with the most runs)."""
    lines: dict[float, list[int]] = defaultdict(list)
    for (mb, d), c in table.items():
        lines[d if along == "Mb" else mb].append(len(c["starts"]) + len(c["mc"]))
    return max(lines, key=lambda v: (len(lines[v]), sum(lines[v])))


def pair_sweep_figures(rows: list[dict[str, Any]], out_dir: str | Path) -> list[Path]:
    """Draw figures 6, 7 and 8 and the summary from the rows of a store; returns the paths."""
    out_dir = Path(out_dir)
    setting = main_setting(rows)
    if setting is None:
        return []
    table = cells(rows, setting)
    used = [r for r in rows if r["kind"] == "filament-pair" and r["status"] == "ok"
            and setting_of(r["params"]) == json.dumps(setting, sort_keys=True)]
    run_seconds = sum(r["wall_seconds"] or 0.0 for r in used)
    n_mc = Counter(len(c["mc"]) for c in table.values())
    by_row = per_row_values(used)
    note = (f"{setting_text(setting, by_row)}; {len(used)} runs, {run_seconds / 60:.1f} min "
            "of run time; Monte Carlo draws per cell: "
            + ", ".join(f"{k}" for k in sorted(n_mc)))
    d_main = _longest_line(table, along="Mb")
    mb_main = _longest_line(table, along="d")
    singles = single_omegas(rows, setting)
    longer, incomplete = longer_horizon_cells(rows, setting)
    paths = [
        _fig6(table, d_main, mb_main, note, out_dir / "fig6_q_vs_mb_and_d.png"),
        _fig7(table, singles, d_main, mb_main, note, out_dir / "fig7_omega.png"),
        _fig8(table, note, out_dir / "fig8_maps.png", longer),
        _lag_maps(table, note, out_dir / "fig8_lag_maps.png", longer),
    ]
    if longer:
        paths.append(_horizon_figure(table, longer, d_main, setting["T"], note,
                                     out_dir / "fig6_longer_horizon.png"))
    summary = {
        "setting": setting, "runs": len(used), "run_seconds": run_seconds,
        **({"per_row": {name: {f"{mb:g}": v for mb, v in by_mb.items()}
                        for name, by_mb in by_row.items()}} if by_row else {}),
        "cells": [{"Mb": mb, "d": d, "Q_by_dphi0": {str(k): v for k, v in c["starts"].items()},
                   "omega_by_dphi0": {str(k): v for k, v in c["omega"].items()},
                   "mc_count": len(c["mc"]), "mc_mean": c["mc_mean"], "mc_sd": c["mc_sd"],
                   "region": c["region"], "single_omega": singles.get(mb), **lag_summary(c)}
                  for (mb, d), c in sorted(table.items())],
        "longer_horizon_cells": [
            {"Mb": mb, "d": d, "T": c["T"], "Tstar": c["Tstar"],
             "Q_by_dphi0": {str(k): v for k, v in c["starts"].items()},
             "mc_count": len(c["mc"]), "mc_mean": c["mc_mean"], "mc_sd": c["mc_sd"],
             "region": c["region"], **lag_summary(c),
             "region_at_T": table[(mb, d)]["region"] if (mb, d) in table else None}
            for (mb, d), c in sorted(longer.items())],
    }
    summary["region_changes"] = [
        {"Mb": mb, "d": d, "region_at_T": table[(mb, d)]["region"], "T": c["T"],
         "region_at_longest_T": c["region"]}
        for (mb, d), c in sorted(longer.items())
        if (mb, d) in table and c["region"] != table[(mb, d)]["region"]]
    summary["q_drift"] = q_drift(rows, setting)
    summary["incomplete_longer_cells"] = incomplete
    paths.append(write_json(out_dir / "pair_summary.json", summary, indent=1))
    note = left_out_note(rows, setting)
    if note:
        print(f"sweep plot: {note}", file=sys.stderr)
    return [p for p in paths if p is not None]


def left_out_note(rows: list[dict[str, Any]], setting: dict[str, Any]) -> str | None:
    """What the pair figures did not draw: failed rows, and rows of settings other than the
    main one (the longer-horizon rows of the main setting are drawn), counted per setting;
    None when every pair row was drawn."""
    base = {k: v for k, v in setting.items() if k not in ("T", "Tstar")}
    pair = [r for r in rows if r["kind"] == "filament-pair"]
    failed = sum(1 for r in pair if r["status"] != "ok")
    # rows combined by `sweep plot --per-row` carry those parameters beside their setting
    by_row = per_row_values([r for r in pair if r["status"] == "ok"])
    others: Counter = Counter()
    for r in pair:
        if r["status"] != "ok":
            continue
        own = json.loads(setting_of(r["params"]))
        if {k: v for k, v in own.items() if k not in ("T", "Tstar")} != base or (
                own["T"] < setting["T"]):
            others[setting_text(own, by_row)] += 1
    if not failed and not others:
        return None
    parts = [f"{failed} failed"] if failed else []
    parts += [f"{n} of another setting ({text})" for text, n in others.most_common()]
    return (f"left out {failed + sum(others.values())} of {len(pair)} filament-pair rows: "
            + "; ".join(parts) + f". Drawn: {setting_text(setting, by_row)}")


def _region_bands(ax) -> None:
    ax.axhspan(0.5, 1.05, color="tab:red", alpha=0.07, lw=0)
    ax.axhspan(-1.05, -0.5, color="tab:blue", alpha=0.07, lw=0)
    ax.set_ylim(-1.08, 1.08)
    ax.text(0.01, 0.86, "anti-phase", transform=ax.transAxes, va="center", fontsize=7,
            color="tab:red")
    ax.text(0.01, 0.14, "in-phase", transform=ax.transAxes, va="center", fontsize=7,
            color="tab:blue")


def _line(table, fixed_axis: str, fixed: float):
    """Cells along M_b at d = fixed (fixed_axis 'd') or along d at M_b = fixed."""
    sel = [(mb, d) for (mb, d) in table if (d if fixed_axis == "d" else mb) == fixed]
    sel.sort(key=lambda c: c[0] if fixed_axis == "d" else c[1])
    xs = np.array([c[0] if fixed_axis == "d" else c[1] for c in sel])
    return sel, xs


def _fig6(table, d_main, mb_main, note, path: Path) -> Path:
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), layout="constrained")
    for col, (axis, fixed, xlabel) in enumerate((("d", d_main, "M_b"),
                                                 ("Mb", mb_main, "d / l"))):
        sel, xs = _line(table, axis, fixed)
        ax_det, ax_mc = axes[0, col], axes[1, col]
        starts = sorted({s for c in sel for s in table[c]["starts"]})
        markers = dict(zip(DETERMINISTIC_STARTS, "os^v", strict=True))
        for s in starts:
            q = np.array([table[c]["starts"].get(s, np.nan) for c in sel])
            ax_det.plot(xs, q, marker=markers.get(s, "."), ms=5, label=f"dphi0 = {s:g}")
        for x, c in zip(xs, sel, strict=True):
            mc = table[c]["mc"]
            ax_mc.plot(np.full(len(mc), x), mc, ".", color="0.55", ms=4,
                       label="Monte Carlo runs" if c == sel[0] else None)
        ax_mc.plot(xs, [table[c]["mc_mean"] for c in sel], "k-o", ms=4, label="mean Q")
        ax_mc.plot(xs, [table[c]["mc_sd"] for c in sel], "-s", color="tab:purple", ms=4,
                   label="SD of Q")
        ax_mc.axhline(SD_BISTABLE, color="tab:purple", ls=":", lw=1)
        fixed_text = f"d = {fixed:g}" if axis == "d" else f"M_b = {fixed:g}"
        ax_det.set_title(f"({'a' if col == 0 else 'c'}) Q from fixed starts, {fixed_text}")
        ax_mc.set_title(f"({'b' if col == 0 else 'd'}) Monte Carlo dphi0 ~ U(-0.5, 0.5), "
                        f"{fixed_text}")
        for ax in (ax_det, ax_mc):
            _region_bands(ax)
            ax.set_xlabel(xlabel)
            ax.set_ylabel("Q")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7, loc="center right", framealpha=0.8)
    fig.suptitle("Pair synchronization (paper figure 6): Q = -<alpha_1 alpha_2> over "
                 "[T*, T]\n" + note, fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _fig7(table, singles, d_main, mb_main, note, path: Path) -> Path:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), layout="constrained")
    cmap = plt.get_cmap("coolwarm")
    scatter = None
    measured = False  # any positive omega: a log axis of nothing but NaN cannot be drawn
    panels = (("d", d_main, "M_b", False), ("d", d_main, "M_b", True),
              ("Mb", mb_main, "d / l", True))
    for ax, (axis, fixed, xlabel, ratio) in zip(axes, panels, strict=True):
        sel, xs = _line(table, axis, fixed)
        for x, c in zip(xs, sel, strict=True):
            cell = table[c]
            qs = list(cell["starts"].values()) + cell["mc"]
            ws = np.array([cell["omega"][s] for s in cell["starts"]] + cell.get("mc_omega", []))
            single = singles.get(c[0])
            if ratio:
                if not single:
                    continue
                ws = ws / single
            measured = measured or bool(np.any(ws > 0))
            scatter = ax.scatter(np.full(ws.size, x), ws, c=qs, cmap=cmap, vmin=-1, vmax=1,
                                 s=14, edgecolors="none", zorder=3)
        fixed_text = f"d = {fixed:g}" if axis == "d" else f"M_b = {fixed:g}"
        if ratio:
            ax.axhline(1.0, color="k", lw=1, label="single filament")
            ax.set_ylabel("omega_pair / omega_single")
            ax.set_title(f"relative to one filament, {fixed_text}", fontsize=9)
        else:
            mbs = sorted(singles)
            if mbs:
                ax.plot(mbs, [singles[m] for m in mbs], "k-", lw=1, label="single filament")
            if measured or mbs:
                ax.set_yscale("log")
            ax.set_ylabel("omega (cycles / T)")
            ax.set_title(f"pair omega, {fixed_text}", fontsize=9)
        ax.set_xlabel(xlabel)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="lower right" if not ratio else "best")
    if scatter is not None:
        fig.colorbar(scatter, ax=axes, label="Q of the run (-1 in phase, +1 anti-phase)",
                     shrink=0.85)
    has_single = "with the single-filament omega" if singles else "no single-filament rows " \
        "in the store: ratios not drawn"
    fig.suptitle(f"Pair omega (paper figure 7), {has_single}; each dot one run (the mean of "
                 f"its two filaments' omega over [T*, T])\n{note}", fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _horizon_figure(table, longer, d_main, t_main, note, path: Path) -> Path:
    """Q at the main T against Q at the longer horizon, along M_b at d_main."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), layout="constrained")
    sel, xs = _line(table, "d", d_main)
    lsel = sorted((c for c in longer if c[1] == d_main), key=lambda c: c[0])
    lx = np.array([c[0] for c in lsel])
    t_main = f"{t_main:g}"
    for i, s in enumerate(DETERMINISTIC_STARTS):
        colour = f"C{i}"
        axes[0].plot(xs, [table[c]["starts"].get(s, np.nan) for c in sel], "-o", ms=4,
                     color=colour, label=f"dphi0 = {s:g}, T = {t_main}")
        if lsel:
            axes[0].plot(lx, [longer[c]["starts"].get(s, np.nan) for c in lsel], "--D",
                         ms=6, mfc="none", color=colour, label=f"dphi0 = {s:g}, >= 50 beats")
    axes[1].plot(xs, [table[c]["mc_mean"] for c in sel], "k-o", ms=4, label=f"mean, T = {t_main}")
    axes[1].plot(xs, [table[c]["mc_sd"] for c in sel], "-s", color="tab:purple", ms=4,
                 label=f"SD, T = {t_main}")
    if lsel:
        axes[1].plot(lx, [longer[c]["mc_mean"] for c in lsel], "k--D", mfc="none", ms=6,
                     label="mean, >= 50 beats")
        axes[1].plot(lx, [longer[c]["mc_sd"] for c in lsel], "--D", color="tab:purple",
                     mfc="none", ms=6, label="SD, >= 50 beats")
    axes[1].axhline(SD_BISTABLE, color="tab:purple", ls=":", lw=1)
    for ax, title in zip(axes, ("fixed starts", "Monte Carlo dphi0 ~ U(-0.5, 0.5)"),
                         strict=True):
        _region_bands(ax)
        ax.set_xlabel("M_b")
        ax.set_ylabel("Q")
        ax.set_title(f"{title}, d = {d_main:g}", fontsize=9)
        ax.legend(fontsize=6, loc="center right", ncol=1, framealpha=0.8)
    horizons = ", ".join(f"M_b = {c[0]:g}: T = {longer[c]['T']:g}" for c in lsel)
    fig.suptitle(f"Q at the paper's horizon and at >= 50 beats (T* = 0.75 T; {horizons})\n"
                 f"{note}", fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _edges(values: np.ndarray) -> np.ndarray:
    if values.size == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    mid = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def map_grid(table) -> tuple[np.ndarray, np.ndarray]:
    """The (d, M_b) values of the map: M_b values run at half or more of the d values, then
    d values run at half or more of those M_b values (a line sweep such as figure 6's would
    otherwise stripe the map)."""
    all_d = sorted({d for (_, d) in table})
    mbs = sorted(mb for mb in {m for (m, _) in table}
                 if 2 * sum((mb, d) in table for d in all_d) >= len(all_d))
    ds = sorted(d for d in all_d if 2 * sum((mb, d) in table for mb in mbs) >= len(mbs))
    return np.array(ds), np.array(mbs)


def _label_map_axes(ax, title: str, ds, mbs) -> None:
    """Title, axis labels and the grid's ticks of one (d, M_b) map panel."""
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("d / l")
    ax.set_ylabel("M_b")
    ax.set_xticks(ds)
    ax.set_yticks(mbs)
    ax.tick_params(labelsize=7)


def _fig8(table, note, path: Path, longer: dict | None = None) -> Path | None:
    """The maps of figure 8 at the main horizon; with ``longer`` (cells of a longer T,
    :func:`longer_horizon_cells`) a second row: Q from both starts, the regions at each
    cell's longest horizon (the main one where no longer run exists) and where they changed."""
    ds, mbs = map_grid(table)
    if ds.size < 2 or mbs.size < 2:
        return None
    table = {c: v for c, v in table.items() if c[0] in mbs and c[1] in ds}
    n_mc = sorted({len(c["mc"]) for c in table.values()})
    longer = {c: v for c, v in (longer or {}).items() if c in table}

    def grid(fn, cells=table):
        g = np.full((mbs.size, ds.size), np.nan)
        for (mb, d), c in cells.items():
            g[np.searchsorted(mbs, mb), np.searchsorted(ds, d)] = fn(c)
        return g

    panels = [
        ("(a) Q from dphi0 = 0.01", grid(lambda c: c["starts"].get(0.01, np.nan)), "q"),
        ("(b) Q from dphi0 = 0.49", grid(lambda c: c["starts"].get(0.49, np.nan)), "q"),
        ("(c) Monte Carlo mean of Q", grid(lambda c: c["mc_mean"]), "q"),
        ("(d) Monte Carlo SD of Q", grid(lambda c: c["mc_sd"]), "sd"),
        ("(e) regions (paper's rule)",
         grid(lambda c: REGIONS.index(c["region"]) if c["mc"] else np.nan), "region"),
    ]
    if longer:
        latest = {c: longer.get(c, v) for c, v in table.items()}
        t_of_mb = {mb: v["T"] for (mb, _), v in sorted(longer.items())}
        span = ", ".join(f"M_b = {mb:g}: T = {t:g}" for mb, t in t_of_mb.items())

        changed = {cell: float(latest[cell]["region"] != c["region"])
                   for cell, c in table.items() if c["mc"]}
        panels += [
            ("(f) Q from dphi0 = 0.01, longest T",
             grid(lambda c: c["starts"].get(0.01, np.nan), latest), "q"),
            ("(g) Q from dphi0 = 0.49, longest T",
             grid(lambda c: c["starts"].get(0.49, np.nan), latest), "q"),
            ("(h) Monte Carlo mean of Q, longest T", grid(lambda c: c["mc_mean"], latest), "q"),
            ("(i) regions at the longest T",
             grid(lambda c: REGIONS.index(c["region"]) if c["mc"] else np.nan, latest),
             "region"),
            ("(j) region changed (1) or not (0)", grid(lambda c: c, changed), "changed"),
        ]
    rows_of_panels = 2 if longer else 1
    fig, axes = plt.subplots(rows_of_panels, 5, figsize=(17, 4.4 * rows_of_panels),
                             layout="constrained", squeeze=False)
    axes = axes.ravel()
    xe, ye = _edges(ds), _edges(mbs)
    for ax, (title, g, what) in zip(axes, panels, strict=True):
        if what == "q":
            m = ax.pcolormesh(xe, ye, g, cmap="coolwarm", vmin=-1, vmax=1)
            fig.colorbar(m, ax=ax, label="Q", location="bottom", shrink=0.8)
        elif what == "sd":
            m = ax.pcolormesh(xe, ye, g, cmap="viridis", vmin=0, vmax=1)
            fig.colorbar(m, ax=ax, label="SD(Q)", location="bottom", shrink=0.8)
        elif what == "changed":
            ax.pcolormesh(xe, ye, g, cmap=ListedColormap(["0.9", "black"]), vmin=-0.5,
                          vmax=1.5)
            handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in ("0.9", "black")]
            ax.legend(handles, ["same region", "region changed"], fontsize=7,
                      loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=2)
        else:
            cmap = ListedColormap(REGION_COLOURS)
            ax.pcolormesh(xe, ye, g, cmap=cmap, vmin=-0.5, vmax=len(REGIONS) - 0.5)
            handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in REGION_COLOURS]
            ax.legend(handles, REGIONS, fontsize=7, loc="upper center",
                      bbox_to_anchor=(0.5, -0.22), ncol=2)
        _label_map_axes(ax, title, ds, mbs)
    fig.suptitle(f"Pair synchronization over (d, M_b) (paper figure 8); grid d = "
                 f"{', '.join(f'{d:g}' for d in ds)}; M_b = {', '.join(f'{m:g}' for m in mbs)};"
                 f" Monte Carlo draws per cell: {', '.join(str(n) for n in n_mc)}"
                 f"\n{note.split('; Monte Carlo')[0]}"
                 + (f"\nbottom row: each cell at its longest horizon ({span}; T* = 0.75 T), "
                    f"the main T elsewhere" if longer else ""), fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _lag_maps(table, note, path: Path, longer: dict | None = None) -> Path | None:
    """The locked phase lag over (d, M_b) next to Q, at the main horizon and (with
    ``longer``) at each cell's longest one: the lag from dphi0 = 0.01 and 0.49, the lag most
    Monte Carlo starts lock to, how many lags two or more starts lock to (2 or more:
    multistable lags), and the Monte Carlo mean of Q. Lags on a cyclic colour map
    (0 in phase, +-0.5 anti-phase); grey where the run's lag did not lock (or was not
    measured: too few beats in the window)."""
    ds, mbs = map_grid(table)
    if ds.size < 2 or mbs.size < 2 or not any(
            np.isfinite(list(c["lag"].values()) + c["mc_lag"]).any() for c in table.values()):
        return None
    table = {c: v for c, v in table.items() if c[0] in mbs and c[1] in ds}
    longer = {c: v for c, v in (longer or {}).items() if c in table}
    horizons = [("", table)]
    if longer:
        horizons.append((", longest T", {c: longer.get(c, v) for c, v in table.items()}))

    def grid(fn, cells):
        g = np.full((mbs.size, ds.size), np.nan)
        for (mb, d), c in cells.items():
            g[np.searchsorted(mbs, mb), np.searchsorted(ds, d)] = fn(c)
        return g

    def main_lag(c):
        return c["lag_clusters"][0]["lag"] if c["lag_clusters"] else np.nan

    fig, axes = plt.subplots(len(horizons), 5, figsize=(17, 4.6 * len(horizons)),
                             layout="constrained", squeeze=False)
    xe, ye = _edges(ds), _edges(mbs)
    lag_cmap = plt.get_cmap("twilight_shifted").with_extremes(bad="0.78")
    for row, (suffix, cells_) in zip(axes, horizons, strict=True):
        panels = [
            (f"(a) locked lag from dphi0 = 0.01{suffix}",
             grid(lambda c: c["lag"].get(0.01, np.nan), cells_), "lag"),
            (f"(b) locked lag from dphi0 = 0.49{suffix}",
             grid(lambda c: c["lag"].get(0.49, np.nan), cells_), "lag"),
            (f"(c) lag most Monte Carlo starts lock to{suffix}", grid(main_lag, cells_), "lag"),
            (f"(d) lags held by >= 2 starts{suffix}",
             grid(lambda c: len(lag_states(c)) if c["mc"] else np.nan, cells_), "count"),
            (f"(e) Monte Carlo mean of Q{suffix}", grid(lambda c: c["mc_mean"], cells_), "q"),
        ]
        for ax, (title, g, what) in zip(row, panels, strict=True):
            if what == "lag":
                m = ax.pcolormesh(xe, ye, np.ma.masked_invalid(g), cmap=lag_cmap,
                                  vmin=-0.5, vmax=0.5)
                fig.colorbar(m, ax=ax, label="lag phi_2 - phi_1 (cycles; grey: not locked)",
                             location="bottom", shrink=0.8, ticks=[-0.5, -0.25, 0, 0.25, 0.5])
                for (i, j) in zip(*np.nonzero(np.isfinite(g)), strict=True):
                    ax.text(ds[j], mbs[i], f"{g[i, j]:+.2f}", ha="center", va="center",
                            fontsize=5.5, color="black" if abs(g[i, j]) < 0.25 else "white")
            elif what == "count":
                m = ax.pcolormesh(xe, ye, g, cmap=ListedColormap(
                    ["0.9", "tab:green", "tab:orange", "tab:purple"]), vmin=-0.5, vmax=3.5)
                fig.colorbar(m, ax=ax, label="number of lags (0: none locked twice)",
                             location="bottom", shrink=0.8, ticks=[0, 1, 2, 3])
            else:
                m = ax.pcolormesh(xe, ye, g, cmap="coolwarm", vmin=-1, vmax=1)
                fig.colorbar(m, ax=ax, label="Q", location="bottom", shrink=0.8)
            _label_map_axes(ax, title, ds, mbs)
    n_mc = sorted({len(c["mc"]) for c in table.values()})
    fig.suptitle("Locked phase lag of the pair over (d, M_b), next to Q; lag = phi_2 - phi_1 "
                 "(event phase), locked when its spread and drift over [T*, T] are below "
                 f"0.02 cycle; Monte Carlo draws per cell: {', '.join(str(n) for n in n_mc)}"
                 f"\n{note.split('; Monte Carlo')[0]}"
                 + ("\nbottom row: each cell at its longest horizon (the main T where no "
                    "longer run exists)" if longer else ""), fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def lag_summary(c: dict) -> dict[str, Any]:
    """A cell's lags for pair_summary.json (NaN written as null)."""
    def num(x):
        return None if x is None or not math.isfinite(x) else float(x)
    return {"lag_by_dphi0": {str(k): num(v) for k, v in c["lag"].items()},
            "mc_locked": c["mc_locked"], "lag_clusters": c["lag_clusters"],
            "lag_states": len(lag_states(c))}
