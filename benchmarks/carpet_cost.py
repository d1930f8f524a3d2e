"""How the cost of a square carpet grows with its size (issue 36 item 5, the measurement).

For square carpets of 2x2, 4x4, 8x8 filaments (16x16 is refused by MAX_FILAMENTS = 64 and
reported as such) at N = 10 and N = 20 segments (d = 0.7, M_b = 2, all in phase, the wall
on, the 3D problem), measured in one process with the compile excluded (every size warmed
once before any timing):

- one RHS inside a compiled loop (``benchhelpers.repeat_rhs``), seconds per call;
- one RHS with the dense Jacobian (``rhs_and_jacobian``, called from Python: about 10 us of
  numba's dispatch included), seconds per call;
- a bdf run (default tolerance) over T = 0.5: wall seconds, accepted steps, RHS
  evaluations, Jacobians, switch events and steps per switch event; a size whose run is
  predicted over ``--budget`` seconds (from a warm-up run of T = 0.02, scaled by 25, after
  one untimed run that compiles bdf) is skipped, and says so; a size whose prediction from
  the smaller carpet of the same N (grown as n^2) exceeds 3 budgets gets no warm-up run.

The repeats are interleaved: round r times every size once before round r + 1 starts, so a
change of the machine's load spreads over the sizes instead of biasing one. Each entry is
the median over the rounds with the spread (max - min). The growth exponents are
least-squares slopes of log time on log n, n = 3 F N the unknowns (F filaments), over the
sizes of one N and over all sizes together.

    OPENBLAS_NUM_THREADS=1 python benchmarks/carpet_cost.py --out reports/carpets

writes cost.json, cost.png and cost.md there (``--report-only`` rewrites the last two from
cost.json).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
from benchhelpers import repeat_rhs
from checkouts import median_spread

from stokesfil import problem
from stokesfil.errors import StokesfilError
from stokesfil.integrators import integrate
from stokesfil.model.scene import carpet_scene
from stokesfil.studies.engine.provenance import Provenance, cpu_model, cpu_target

#: (carpet side, N) of the measured sizes; the side 16 is tried and reported refused
SIDES = (2, 4, 8, 16)
SEGMENTS = (10, 20)
SEPARATION = 0.7
BASE_MOMENT = 2.0
T_RUN = 0.5
T_WARM = 0.02


def build(side: int, n_segments: int):
    """(scene, system, functions, work, y (n,), alpha (F,)) of the side x side carpet."""
    scene = carpet_scene(side, side, separation=SEPARATION, base_moment=BASE_MOMENT,
                         n_segments=n_segments).validate()
    system = scene.system()
    fns = problem.functions_of(system)
    work = fns.make_work(system)
    y, alpha = (np.ascontiguousarray(a, dtype=float) for a in scene.initial_state())
    return scene, system, fns, work, y, alpha


def time_rhs(case: dict, seconds: float) -> float:
    """Seconds of one RHS in a compiled loop of about ``seconds``."""
    calls = max(1, int(seconds / max(case["rhs_once"], 1e-9)))
    t0 = time.perf_counter()
    repeat_rhs(case["system"], case["work"], case["alpha"], case["y"], case["out"], calls)
    return (time.perf_counter() - t0) / calls


def time_jacobian(case: dict, seconds: float) -> float:
    """Seconds of one RHS + dense Jacobian (from Python) over about ``seconds``."""
    calls = max(1, int(seconds / max(case["jac_once"], 1e-9)))
    fn = case["fns"].rhs_and_jacobian
    t0 = time.perf_counter()
    for _ in range(calls):
        fn(case["system"], case["work"], case["alpha"], case["y"], case["out"], case["jac"])
    return (time.perf_counter() - t0) / calls


def run_bdf(scene) -> dict:
    """One bdf run of T_RUN at its default tolerance: wall seconds and counters."""
    t0 = time.perf_counter()
    r = integrate(scene, "bdf", T_RUN)
    wall = time.perf_counter() - t0
    s = r.stats
    events = int(r.event_t.size)
    return {"run_s": wall, "steps": int(s["steps"]), "rhs_evals": int(s["rhs_evals"]),
            "jacobians": int(s["jacobian_evals"]), "lu": int(s["lu_decompositions"]),
            "events": events, "steps_per_event": s["steps"] / events if events else None}


def summary(values: list[float]) -> dict:
    median, spread = median_spread(values)
    return {"median": median, "spread": spread, "rounds": len(values)}


def slope(ns, ts) -> float:
    """Least-squares slope of log t on log n (nan with fewer than two points)."""
    if len(ns) < 2:
        return float("nan")
    return float(np.polyfit(np.log(np.asarray(ns, float)), np.log(np.asarray(ts, float)),
                            1)[0])


def figure(rows: list[dict], fits: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    styles = {"rhs_s": ("RHS", "o"), "jacobian_s": ("RHS + dense Jacobian", "s"),
              "run_s": ("bdf run, T = 0.5", "^")}
    colors = {10: "tab:blue", 20: "tab:orange"}
    for key, (label, marker) in styles.items():
        for n_seg in SEGMENTS:
            pts = [(r["unknowns"], r[key]["median"], r[key]["spread"]) for r in rows
                   if r["N"] == n_seg and r.get(key)]
            if not pts:
                continue
            n, t, e = (np.array(v, float) for v in zip(*pts, strict=True))
            ax.errorbar(n, t, yerr=e / 2, marker=marker, ls="none", color=colors[n_seg],
                        label=f"{label}, N = {n_seg}")
        fit = fits.get(key)
        if fit and np.isfinite(fit["exponent"]):
            n = np.array([min(r["unknowns"] for r in rows), max(r["unknowns"] for r in rows)],
                         float)
            ax.plot(n, np.exp(fit["intercept"]) * n ** fit["exponent"], color="grey",
                    ls={"rhs_s": "-", "jacobian_s": "--", "run_s": ":"}[key], lw=1,
                    label=f"fit {label}: n^{fit['exponent']:.2f}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ticks = sorted({r["unknowns"] for r in rows})
    ax.set_xticks(ticks, [str(t) for t in ticks])
    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.set_xlabel("unknowns n = 3 F N")
    ax.set_ylabel("seconds")
    ax.set_title(f"square carpets, d = {SEPARATION}, M_b = {BASE_MOMENT:g} (median, ±spread/2)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def fmt(entry: dict | None, scale: float = 1e3) -> str:
    """'median (±spread/2)' in ms of a summary, or '-'."""
    if not entry:
        return "-"
    return f"{entry['median'] * scale:.3g} (±{entry['spread'] * scale / 2:.2g})"


def write_markdown(record: dict, path: Path) -> None:
    """reports/carpets/cost.md from the record of cost.json."""
    fits = record["fits"]

    def exponent(key: str) -> str:
        fit = fits.get(key)
        return f"{fit['exponent']:.2f} ({fit['points']} points)" if fit and \
            np.isfinite(fit["exponent"]) else "-"

    lines = [
        "# The cost of a square carpet (issue 36 item 5, measurement)", "",
        f"Square carpets at d = {SEPARATION}, M_b = {BASE_MOMENT:g}, all in phase, the wall "
        "on, the 3D problem (docs/model.md §10); n = 3 F N unknowns. One process; the "
        "compile excluded (every size warmed once first, bdf compiled by one untimed run). "
        f"RHS: in a compiled loop; RHS + dense Jacobian (`rhs_and_jacobian`): from Python "
        f"(about 10 us of dispatch included). Each is the median over {record['rounds']} "
        "interleaved rounds (round r times every size once before round r + 1), ± half the "
        f"spread (max - min); each round times a block of about {record['seconds']} s (at "
        f"least one call). bdf: default tolerance, T = {T_RUN}, "
        f"{record['run_rounds']} interleaved runs, wall median ± half the spread; counts "
        "of the first run (`same` says whether every run had the same counts).", "",
        f"CPU: {record['cpu']} (numba target, `llvmlite.binding.get_host_cpu_name()` and "
        f"features: {record['numba_target']}); commit "
        f"`{(record['commit'] or '?')[:12]}`{' (dirty)' if record['dirty'] else ''}. "
        "Load average (1, 5, 15 min) at start "
        f"{', '.join(f'{v:.2f}' for v in record['load_start'])}, at end "
        f"{', '.join(f'{v:.2f}' for v in record['load_end'])}. The reading of these "
        "numbers is in reports/carpets/README.md (written by hand).", "",
        "    OPENBLAS_NUM_THREADS=1 PYTHONPATH=$PWD python benchmarks/carpet_cost.py --out "
        "reports/carpets",
        "", "(from the checkout, with it on PYTHONPATH; it writes cost.json, cost.png and "
        "this file; `--report-only` rewrites the last two from cost.json.)", "",
        "| carpet | N | F | n | RHS (ms) | RHS + dense Jacobian (ms) | bdf run T = 0.5 (s) | "
        "steps | RHS evals | Jacobians | LUs | switch events | steps per event | same |",
        "|---" * 14 + "|"]
    for r in record["rows"]:
        c = r.get("run_counts")
        run = (f"{r['run_s']['median']:.3g} (±{r['run_s']['spread'] / 2:.2g})"
               if r.get("run_s") else f"skipped: {r.get('run_skipped')}")
        counts = "- | - | - | - | - | - | -"
        if c:
            per_event = "-" if c["steps_per_event"] is None else f"{c['steps_per_event']:.1f}"
            counts = (f"{c['steps']} | {c['rhs_evals']} | {c['jacobians']} | {c['lu']} | "
                      f"{c['events']} | {per_event} | "
                      f"{'yes' if r['run_counts_same'] else 'no'}")
        lines.append(f"| {r['side']}x{r['side']} | {r['N']} | {r['F']} | {r['unknowns']} | "
                     f"{fmt(r['rhs_s'])} | {fmt(r['jacobian_s'])} | {run} | {counts} |")
    for r in record["refused"]:
        lines.append(f"| {r['side']}x{r['side']} | {r['N']} | {r['side'] ** 2} | "
                     f"{3 * r['side'] ** 2 * r['N']} | refused: {r['reason']} |" + " |" * 9)
    lines += ["", "Growth exponents p of time ~ n^p (least-squares slope of log time on "
              "log n):", "",
              "| quantity | all sizes | N = 10 only | N = 20 only |", "|---|---|---|---|"]
    for key, label in (("rhs_s", "RHS"), ("jacobian_s", "RHS + dense Jacobian"),
                       ("run_s", "bdf run T = 0.5")):
        lines.append(f"| {label} | {exponent(key)} | {exponent(key + '@N=10')} | "
                     f"{exponent(key + '@N=20')} |")
    lines += ["", "Figure: `cost.png` (medians with ± half the spread, the all-size fits as "
              "grey lines). Data: `cost.json`.", ""]
    path.write_text("\n".join(lines))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="reports/carpets", help="folder of cost.json, cost.png")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    ap.add_argument("--run-rounds", type=int, default=3,
                    help="interleaved rounds of the bdf runs (default 3)")
    ap.add_argument("--seconds", type=float, default=0.3,
                    help="seconds of each timed block of calls (default 0.3)")
    ap.add_argument("--budget", type=float, default=60.0,
                    help="skip a bdf run predicted longer than this (s; default 60)")
    ap.add_argument("--report-only", action="store_true",
                    help="rewrite cost.md and cost.png from the folder's cost.json; measure "
                    "nothing")
    ap.add_argument("--sides", default=",".join(map(str, SIDES)),
                    help="carpet sides, comma-separated (default 2,4,8,16)")
    a = ap.parse_args()
    sides = [int(v) for v in a.sides.split(",")]
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.report_only:
        record = json.loads((out / "cost.json").read_text())
        figure(record["rows"], record["fits"], out / "cost.png")
        write_markdown(record, out / "cost.md")
        print(f"wrote {out / 'cost.md'} and {out / 'cost.png'}")
        return 0
    prov = Provenance.start("OPENBLAS_NUM_THREADS=1 python benchmarks/carpet_cost.py")
    load_start = os.getloadavg()
    cases, refused = [], []
    for side in sides:
        for n_seg in SEGMENTS:
            try:
                scene, system, fns, work, y, alpha = build(side, n_seg)
            except StokesfilError as exc:
                refused.append({"side": side, "N": n_seg, "reason": str(exc).splitlines()[0]})
                continue
            case = {"side": side, "N": n_seg, "F": side * side, "unknowns": int(y.size),
                    "scene": scene, "system": system, "fns": fns, "work": work, "y": y,
                    "alpha": alpha, "out": np.empty_like(y),
                    "jac": np.zeros((y.size, y.size))}
            # warm: compile (or load) once, then one timed call of each as the scale
            t0 = time.perf_counter()
            repeat_rhs(system, work, alpha, y, case["out"], 1)
            fns.rhs_and_jacobian(system, work, alpha, y, case["out"], case["jac"])
            case["warm_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            repeat_rhs(system, work, alpha, y, case["out"], 1)
            case["rhs_once"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            fns.rhs_and_jacobian(system, work, alpha, y, case["out"], case["jac"])
            case["jac_once"] = time.perf_counter() - t0
            print(f"{side}x{side} N={n_seg}: n={y.size} warm {case['warm_s']:.1f} s, "
                  f"RHS {case['rhs_once']:.2e} s, RHS+J {case['jac_once']:.2e} s", flush=True)
            cases.append(case)
    rhs = {id(c): [] for c in cases}
    jac = {id(c): [] for c in cases}
    for r in range(a.rounds):
        for c in cases:
            rhs[id(c)].append(time_rhs(c, a.seconds))
            jac[id(c)].append(time_jacobian(c, a.seconds))
        print(f"round {r + 1}/{a.rounds} done", flush=True)
    # bdf runs: warm each (T_WARM), predict, then interleaved rounds of the ones that fit
    runs = {id(c): [] for c in cases}
    skipped = {}
    if cases:  # compile (or load) bdf on this problem once, untimed
        integrate(cases[0]["scene"], "bdf", T_WARM)
    last_run: dict[int, tuple[int, float]] = {}  # N -> (unknowns, predicted run s)
    for c in sorted(cases, key=lambda c: c["unknowns"]):
        if c["N"] in last_run:  # from the smaller carpet of the same N, grown as n^2
            n_prev, s_prev = last_run[c["N"]]
            guess = s_prev * (c["unknowns"] / n_prev) ** 2
            if guess > 3 * a.budget:
                skipped[id(c)] = (f"predicted {guess:.0f} s (the smaller carpet's predicted "
                                  f"run grown as n^2) > 3 x budget {a.budget:.0f} s; no "
                                  f"warm-up run")
                last_run[c["N"]] = (c["unknowns"], guess)
                continue
        t0 = time.perf_counter()
        try:
            integrate(c["scene"], "bdf", T_WARM)
        except StokesfilError as exc:
            skipped[id(c)] = f"warm-up run failed: {str(exc).splitlines()[0]}"
            continue
        predicted = (time.perf_counter() - t0) * T_RUN / T_WARM
        c["predicted_run_s"] = predicted
        last_run[c["N"]] = (c["unknowns"], predicted)
        print(f"{c['side']}x{c['side']} N={c['N']}: bdf run predicted {predicted:.1f} s",
              flush=True)
        if predicted > a.budget:
            skipped[id(c)] = (f"predicted {predicted:.0f} s (warm-up of T = {T_WARM} x "
                              f"{T_RUN / T_WARM:.0f}) > budget {a.budget:.0f} s")
    for r in range(a.run_rounds):
        for c in cases:
            if id(c) in skipped:
                continue
            try:
                runs[id(c)].append(run_bdf(c["scene"]))
            except StokesfilError as exc:
                skipped[id(c)] = f"run failed: {str(exc).splitlines()[0]}"
        print(f"run round {r + 1}/{a.run_rounds} done", flush=True)
    load_end = os.getloadavg()
    prov.finish()
    rows = []
    for c in cases:
        row = {k: c[k] for k in ("side", "N", "F", "unknowns", "warm_s")}
        row["rhs_s"] = summary(rhs[id(c)])
        row["jacobian_s"] = summary(jac[id(c)])
        done = runs[id(c)]
        if done and id(c) not in skipped:
            row["run_s"] = summary([d["run_s"] for d in done])
            row["run_counts"] = done[0]
            row["run_counts_same"] = all(
                {k: v for k, v in d.items() if k != "run_s"}
                == {k: v for k, v in done[0].items() if k != "run_s"} for d in done)
        else:
            row["run_skipped"] = skipped.get(id(c), "not run")
        rows.append(row)
    fits = {}
    for key in ("rhs_s", "jacobian_s", "run_s"):
        pts = [(r["unknowns"], r[key]["median"]) for r in rows if r.get(key)]
        if len(pts) >= 2:
            n, t = zip(*pts, strict=True)
            p = np.polyfit(np.log(np.asarray(n, float)), np.log(np.asarray(t, float)), 1)
            fits[key] = {"exponent": float(p[0]), "intercept": float(p[1]), "points": len(pts)}
        for n_seg in SEGMENTS:
            pts = [(r["unknowns"], r[key]["median"]) for r in rows
                   if r.get(key) and r["N"] == n_seg]
            fits[f"{key}@N={n_seg}"] = {"exponent": slope(*zip(*pts, strict=True))
                                       if len(pts) >= 2
                                       else float("nan"), "points": len(pts)}
    record = {"cpu": cpu_model(), "numba_target": cpu_target(), "commit": prov.commit,
              "dirty": prov.dirty, "load_start": list(load_start), "load_end": list(load_end),
              "rounds": a.rounds, "run_rounds": a.run_rounds, "seconds": a.seconds,
              "budget": a.budget, "rows": rows, "refused": refused, "fits": fits}
    (out / "cost.json").write_text(json.dumps(record, indent=1, default=float) + "\n")
    figure(rows, fits, out / "cost.png")
    write_markdown(record, out / "cost.md")
    print(json.dumps({"fits": fits, "refused": refused}, indent=1))
    print(f"wrote {out / 'cost.json'}, {out / 'cost.png'} and {out / 'cost.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
