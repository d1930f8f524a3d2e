"""What bdf's restart at every switch event costs on a row of 16 filaments, and two remedies
(issue "rows", item 5): a work-precision point of each.

Row of n = 16 filaments (N = 20, d = 0.7, M_b = 2, phases 0.1 apart), T = 2, omega of every
filament over [1, 2] (``--n`` and ``--T`` run another row, one filament or the pair, into
``restart_n{n}.*``). Variants, each over an rtol = atol ladder:

- ``bdf``: today's method; the history is dropped at every switch event and the next step
  restarts at order 1.
- ``bdf, history kept``: the remedy the issue names first. At an event the differences are
  re-based at the event time from the crossing step's polynomial and the known jump of the
  RHS (F after the flip minus F before, two RHS) is added to D_1, so every filament keeps
  its order and history and only the slope is corrected. Available only with
  ``benchmarks/experiments/keep_history.patch`` applied (``--variants`` skips it otherwise).
- ``ros34pw2, block W``: the second remedy, a one-step method between the dense events (no
  history to restart). On rows W = I - gamma h A is factored one filament block at a time
  (a W-method keeps its order for any A), so its LUs cost O(n N^3) as bdf's do, not
  O((nN)^3); a second table compares it with the dense W at n = 2, 4, 8 (T = 0.5, rtol
  3.16e-6, --repeats interleaved runs each).

The reference is bdf at rtol 1e-8, its uncertainty the difference from bdf at 1e-7, and
ros34pw2 with block W at 1e-7 is a cross-method check. Every setting runs --repeats times,
interleaved (all variants at one rtol, then the next rtol, then again); the time is the
median, the spread (max - min) / median is given. Work counts (steps, RHS, Jacobians, LUs)
are exact. The trusted cheapest setting of a variant is the cheapest (median wall time)
that meets omega error <= 1e-3 for every filament, every tighter rtol of it meeting it too.
Per-event costs: (steps - T / h_smooth) / events, where h_smooth is the median accepted
step of one filament more than 0.05 after an event at the same rtol (its smooth beat).

    git apply benchmarks/experiments/keep_history.patch   # only for the bdf-keep variant
    OPENBLAS_NUM_THREADS=1 python benchmarks/row_restart.py --out reports/rows
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from stokesfil.integrators import integrate, registry
from stokesfil.integrators.rosenbrock import ROS34PW2, RosenbrockW
from stokesfil.model.scene import row_scene
from stokesfil.studies.bench.analysis import cheapest_meeting
from stokesfil.studies.bench.workprecision import omega_error, omegas
from stokesfil.studies.engine.provenance import Provenance

N_ROW = 16
T_END = 2.0
TARGET = 1e-3
RTOLS = (1e-4, 3.16e-5, 1e-5, 3.16e-6)
VARIANTS = ("bdf", "bdf-keep", "ros34pw2-block")
LABELS = {"bdf": "bdf", "bdf-keep": "bdf, history kept", "ros34pw2-block": "ros34pw2, block W"}
KEEP_AVAILABLE = "bdf-keep" in registry.METHODS  # registered by the patch


def run(scene, variant: str, rtol: float, t_end: float):
    """One run of the variant; returns the RunResult and its wall time (ros34pw2 takes the
    block W on the row by itself)."""
    method = {"bdf": "bdf", "bdf-keep": "bdf-keep", "ros34pw2-block": "ros34pw2"}[variant]
    t0 = time.perf_counter()
    result = integrate(scene, method, t_end, rtol=rtol, atol=rtol)
    return result, time.perf_counter() - t0


def w_comparison(sizes: list[int], repeats: int) -> list[dict]:
    """ros34pw2 with the dense W against the block W on rows of each size: work counts and
    the median of repeats interleaved runs (T = 0.5, rtol 3.16e-6)."""
    dense, block = RosenbrockW(ROS34PW2.info), RosenbrockW(ROS34PW2.info)
    dense.min_blocks, block.min_blocks = None, 2
    out = []
    for n in sizes:
        scene = row_scene(n, 0.7, 0.1, 2.0).validate()
        walls: dict[str, list[float]] = {"dense": [], "block": []}
        stats = {}
        for _ in range(repeats):
            for name, method in (("dense", dense), ("block", block)):
                t0 = time.perf_counter()
                result = integrate(scene, method, 0.5, rtol=3.16e-6)
                walls[name].append(time.perf_counter() - t0)
                stats[name] = result.stats
        row = {"n": n}
        for name in walls:
            row[name] = {"wall_median": float(np.median(walls[name])), "walls": walls[name],
                         **{k: stats[name][k] for k in ("steps", "rhs_evals",
                                                         "lu_decompositions")}}
        row["speedup"] = float(np.median(np.array(walls["dense"]) / np.array(walls["block"])))
        print(f"W at n = {n}: dense {row['dense']['wall_median']:.2f} s "
              f"({row['dense']['steps']} steps), block {row['block']['wall_median']:.2f} s "
              f"({row['block']['steps']} steps): {row['speedup']:.2f}x", flush=True)
        out.append(row)
    return out


def smooth_step(rtol: float) -> float:
    """Median accepted step of one filament (M_b = 2) more than 0.05 after an event."""
    scene = row_scene(1, 0.7, 0.0, 2.0)
    result = integrate(scene, "bdf", 2.0, rtol=rtol, atol=rtol, sample_dt=2.1e-7)
    t = np.asarray(result.t)
    h = np.diff(t)
    starts = t[:-1]
    events = np.asarray(result.event_t)
    last = np.searchsorted(events, starts, side="right") - 1
    since = np.where(last >= 0, starts - events[np.maximum(last, 0)], np.inf)
    return float(np.median(h[(since > 0.05) & (h > 1e-14)]))


def trusted(rows: list[dict], variant: str) -> dict | None:
    """The cheapest setting of variant meeting TARGET from which every tighter one does (the
    work-precision study's rule, :func:`cheapest_meeting`, on these rows)."""
    records = [{"case": "row", "status": "ok", "integrator": r["variant"], "rtol": r["rtol"],
                "error_omega": r["omega_error"], "wall_seconds": r["wall_median"], "row": r}
               for r in rows]
    best = cheapest_meeting(records, "row", TARGET).get(variant)
    return None if best is None else best["row"]


def figure(rows: list[dict], n: int, t_end: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import ScalarFormatter

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    for variant in dict.fromkeys(r["variant"] for r in rows):
        mine = [r for r in rows if r["variant"] == variant]
        err = [max(r["omega_error"], 1e-7) for r in mine]
        ax.loglog([r["wall_median"] for r in mine], err, "o-", label=LABELS[variant])
        bx.semilogx([r["rtol"] for r in mine], [r["steps_per_event"] for r in mine], "o-",
                    label=LABELS[variant])
    ax.axhline(TARGET, color="0.5", ls="--", lw=1)
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(ScalarFormatter())
    ax.set_xlabel("wall time (s, median)")
    ax.set_ylabel("omega error (max over filaments)")
    ax.set_title(f"row of {n}, M_b = 2, d = 0.7, T = {t_end:g}")
    ax.legend()
    bx.set_xlabel("rtol = atol")
    bx.set_ylabel("steps per switch event beyond the smooth beat's")
    bx.set_title("what each event costs")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def report(data: dict, prov: Provenance, stem: str) -> str:
    """restart.md: the table of every setting and the trusted point of each variant."""
    ref = data["reference"]
    lines = ["# Rows: what the restart at every switch costs, and two remedies", "",
             prov.markdown(), "", __doc__.split("\n\n", 1)[1].split("\n    git apply")[0],
             "", f"Run here: n = {data['n']}, T = {data['T']:g}, omega over "
             f"[{data['window']:g}, {data['T']:g}].", "", f"![restart]({stem}.png)", "",
             f"Reference: {ref['setting']} ({ref['wall']:.0f} s); "
             + "; ".join(f"{k} differs from it by {v['omega_error']:.1e}"
                         for k, v in ref["checks"].items()) + ".", "",
             "| variant | rtol | omega error | steps | RHS | Jacobians | LUs | rejected | "
             "events | steps per event | share of steps due to events | RHS per event | "
             "wall (s, median) | spread |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(
            f"| {r['label']} | {r['rtol']:g} | {r['omega_error']:.1e} | {r['steps']} | "
            f"{r['rhs_evals']} | {r['jacobians']} | {r['lu']} | {r['rejected']} | "
            f"{r['events']} | {r['steps_per_event']:.1f} | {100 * r['event_share']:.0f} % | "
            f"{r['rhs_per_event']:.1f} | "
            f"{r['wall_median']:.2f} | {100 * r['wall_spread']:.0f} % |")
    lines += ["", f"Trusted cheapest setting at omega error <= {data['target']:g} (every "
              "tighter rtol meets it too):", ""]
    base = data["trusted"].get("bdf")
    for v, b in data["trusted"].items():
        if b is None:
            lines.append(f"- {LABELS[v]}: no setting meets it")
            continue
        ratio = "" if base is None or v == "bdf" else \
            f", {b['wall_median'] / base['wall_median']:.2f}x bdf's time"
        lines.append(f"- {LABELS[v]}: rtol {b['rtol']:g}, {b['wall_median']:.2f} s, "
                     f"{b['rhs_evals']} RHS, omega error {b['omega_error']:.1e}{ratio}")
    if base is not None:
        smooth = data["T"] / base["h_smooth"]
        lines += ["", f"What the restart costs: at bdf's trusted rtol {base['rtol']:g} the run "
                  f"takes {base['steps']} steps where the smooth beat of one filament would "
                  f"need about {smooth:.0f}: {100 * base['event_share']:.0f} % of the steps, "
                  f"{base['steps_per_event']:.1f} per switch event, are due to the "
                  f"{base['events']} events."]
        keep = data["trusted"].get("bdf-keep")
        if keep is not None:
            change = keep["steps_per_event"] / base["steps_per_event"] - 1.0
            lines.append(
                f"Keeping the history changes that by {100 * change:+.0f} % steps per event "
                f"and {100 * (keep['rhs_evals'] / base['rhs_evals'] - 1):+.0f} % RHS at the "
                "trusted point" + (
                    ": the small steps after an event are set by the switched filament's "
                    "own transient (the error test), not by the history the restart drops."
                    if abs(change) < 0.1 else "."))
        one_step = data["trusted"].get("ros34pw2-block")
        if one_step is not None:
            lines.append(
                f"The one-step method needs {one_step['steps_per_event']:.1f} steps per event "
                f"but {one_step['rhs_evals'] / max(one_step['steps'], 1):.1f} RHS per step "
                f"against bdf's {base['rhs_evals'] / base['steps']:.1f}.")
    lines += ["", "ros34pw2, dense against block W on rows (T = 0.5, rtol 3.16e-6; medians of "
              "3 interleaved runs):", "",
              "| n | dense W: steps / RHS / LUs | s | block W: steps / RHS / LUs | s | "
              "speed-up |", "|---|---|---|---|---|---|"]
    for w in data["w_comparison"]:
        d, b = w["dense"], w["block"]
        lines.append(f"| {w['n']} | {d['steps']} / {d['rhs_evals']} / {d['lu_decompositions']}"
                     f" | {d['wall_median']:.2f} | {b['steps']} / {b['rhs_evals']} / "
                     f"{b['lu_decompositions']} | {b['wall_median']:.2f} | "
                     f"{w['speedup']:.2f}x |")
    return "\n".join(lines) + "\n"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument("--rtols", default=",".join(f"{r:g}" for r in RTOLS))
    p.add_argument("--n", type=int, default=N_ROW, help="filaments in the row (1: one)")
    p.add_argument("--T", type=float, default=T_END, help="end time; omega over [T/2, T]")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--w-sizes", default="2,4,8", help="rows of the dense-vs-block W table")
    p.add_argument("--out", type=Path, default=Path("reports/rows"))
    p.add_argument("--report-only", action="store_true",
                   help="redraw the figure and the report from --out's JSON of --n, no runs")
    args = p.parse_args()
    stem = "restart" if args.n == N_ROW else f"restart_n{args.n}"
    if args.report_only:
        data = json.loads((args.out / f"{stem}.json").read_text())
        figure(data["rows"], data["n"], data["T"], args.out / f"{stem}.png")
        prov = Provenance(**{k: v for k, v in data["provenance"].items()})
        (args.out / f"{stem}.md").write_text(report(data, prov, stem))
        return 0
    variants = [v for v in args.variants.split(",") if v]
    if "bdf-keep" in variants and not KEEP_AVAILABLE:
        print("row_restart: 'bdf-keep' needs benchmarks/experiments/keep_history.patch; "
              "skipped", file=sys.stderr)
        variants.remove("bdf-keep")
    rtols = [float(x) for x in args.rtols.split(",")]
    prov = Provenance.start(" ".join(["python", "benchmarks/row_restart.py", *sys.argv[1:]]))
    scene = row_scene(args.n, 0.7, 0.1, 2.0).validate()
    for v in variants:  # compile / load once, untimed
        run(scene, v, 1e-4, 0.01)
    print("reference: bdf at 1e-8 and 1e-7, ros34pw2 block W at 1e-7", flush=True)
    ref, ref_wall = run(scene, "bdf", 1e-8, args.T)
    window = 0.5 * args.T  # omega over the second half of the run
    reference = omegas(ref, window)
    checks = {}
    for name, variant in (("bdf 1e-7", "bdf"), ("ros34pw2 block W 1e-7", "ros34pw2-block")):
        check, wall = run(scene, variant, 1e-7, args.T)
        checks[name] = {"omega_error": omega_error(omegas(check, window), reference), "wall": wall}
        print(f"  {name}: differs from the reference by {checks[name]['omega_error']:.2e} "
              f"({wall:.0f} s)", flush=True)
    w_table = w_comparison([int(x) for x in args.w_sizes.split(",") if x], 3)
    h_smooth = {r: smooth_step(r) for r in rtols}
    rows: dict[tuple[str, float], dict] = {}
    for rep in range(args.repeats):
        for rtol in rtols:
            for v in variants:
                result, wall = run(scene, v, rtol, args.T)
                s = result.stats
                row = rows.setdefault((v, rtol), {
                    "variant": v, "label": LABELS[v], "rtol": rtol, "walls": [],
                    "steps": s["steps"], "rhs_evals": s["rhs_evals"],
                    "jacobians": s["jacobian_evals"], "lu": s["lu_decompositions"],
                    "rejected": s["rejected_steps"], "events": int(result.event_t.size),
                    "omega_error": omega_error(omegas(result, window), reference)})
                row["walls"].append(wall)
                print(f"[{rep + 1}/{args.repeats}] {LABELS[v]:20s} rtol={rtol:<8g} "
                      f"{wall:7.2f} s  steps={s['steps']} rhs={s['rhs_evals']} "
                      f"omega error={row['omega_error']:.2e}", flush=True)
    out = []
    for (_, rtol), row in rows.items():
        walls = np.array(row.pop("walls"))
        med = float(np.median(walls))
        smooth_steps = args.T / h_smooth[rtol]
        out.append({**row, "wall_median": med, "wall_spread": float(np.ptp(walls) / med),
                    "walls": walls.tolist(), "h_smooth": h_smooth[rtol],
                    "steps_per_event": (row["steps"] - smooth_steps) / row["events"],
                    "rhs_per_event": row["rhs_evals"] / row["events"],
                    "event_share": 1.0 - smooth_steps / row["steps"]})
    best = {v: trusted(out, v) for v in variants}
    args.out.mkdir(parents=True, exist_ok=True)
    data = {"n": args.n, "T": args.T, "window": 0.5 * args.T, "target": TARGET,
            "reference": {"setting": "bdf rtol 1e-8", "omega": reference,
                          "wall": ref_wall, "checks": checks},
            "rows": out, "trusted": best, "w_comparison": w_table,
            "provenance": prov.finish().as_dict()}
    (args.out / f"{stem}.json").write_text(json.dumps(data, indent=1))
    figure(out, args.n, args.T, args.out / f"{stem}.png")
    (args.out / f"{stem}.md").write_text(report(data, prov, stem))
    print(json.dumps({v: (b and {k: b[k] for k in ("rtol", "wall_median", "omega_error")})
                      for v, b in best.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
