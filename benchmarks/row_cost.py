"""How the cost of a row grows with its number of filaments n (issue "rows", cost growth).

For n = 2, 4, 8, 16, 32, 64 filaments (N = 20, d = 0.7, M_b = 2, phases 0.1 apart), measured
in one process: the compiled right-hand side (the dense mobility product, O((n N)^2)) in a
compiled loop, the right-hand side with the per-filament Jacobian blocks (n blocks of 2N x
2N: O(n N^3) for their LUs in BDF) called from Python (about 10 us of numba's dispatch
included), each the median of 7 rounds of timed calls; and for every method a run of T_RUN
at its trusted setting (the cheapest that meets omega error 1e-3, and every tighter one
does too, on the pair at M_b = 2 in the committed work-precision study,
``reports/work_precision.json``; a row's own trusted setting may be tighter): accepted
steps, RHS evaluations, Jacobians, LUs, switch events per unit time (each a restart of
BDF's history), wall time per step, per beat of filament 1 and per run, and the share of
the run spent in RHS evaluations (RHS count times the compiled RHS cost, the threaded one
for ``bdf+threads``). The methods run
one after the other at each n; ``bdf+threads`` is bdf with the mobility product on two
threads (the scene's ``threads``, the same result to the bit), and the per-call table
gives the RHS both ways. A method whose next run would exceed ``--budget`` seconds (its
last run, grown as its last two runs grew and at least as n^2) is skipped, and says so. Growth
exponents are least-squares slopes of log cost on log n over n >= 4.

    OPENBLAS_NUM_THREADS=1 python benchmarks/row_cost.py --out reports/rows
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numba
import numpy as np
from benchhelpers import in_compiled_loop, per_call

from stokesfil import problem
from stokesfil.errors import StokesfilError
from stokesfil.integrators import integrate
from stokesfil.model.scene import row_scene
from stokesfil.studies.bench.analysis import cheapest_meeting
from stokesfil.studies.engine.provenance import Provenance

SIZES = (2, 4, 8, 16, 32, 64)
T_RUN = 0.5
#: the work-precision case whose trusted settings the rows use
SETTINGS_CASE = "pair-Mb2"


def trusted_settings(path: Path, methods: list[str]) -> dict[str, dict]:
    """method -> {"setting": text, "rtol" or "dt": value} of its trusted cheapest setting on
    SETTINGS_CASE in the work-precision study at path."""
    best = cheapest_meeting(json.loads(path.read_text())["records"], SETTINGS_CASE)
    missing = [m for m in methods if m not in best]
    if missing:
        raise SystemExit(f"{path} has no trusted setting of {', '.join(missing)} on "
                         f"{SETTINGS_CASE} (it has {', '.join(best)})")
    return {m: {"setting": best[m]["setting"], "rtol": best[m]["rtol"],
                "dt": best[m]["dt"] if best[m]["rtol"] is None else None} for m in methods}


#: the threads of the threaded product (``--threads``), where numba has them
THREADS = min(2, numba.config.NUMBA_NUM_THREADS)


def per_call_costs(n: int) -> dict:
    """The RHS serial and threaded, and the RHS with the block Jacobian (serial), per call."""
    costs = {}
    for threads in dict.fromkeys((1, THREADS)):
        scene = row_scene(n, 0.7, 0.1, 2.0, threads=threads).validate()
        system = scene.system()
        fns = problem.functions_of(system)
        work = fns.make_work(system)
        y, alpha = (np.ascontiguousarray(a, dtype=float) for a in scene.initial_state())
        out = np.empty_like(y)
        numba.set_num_threads(threads)
        costs[threads] = in_compiled_loop(system, work, alpha, y, out)[0]
        if threads == 1:
            jac = np.zeros((y.size, y.size))
            blocks = problem.jacobian_blocks(system, y.size)
            block = per_call(fns.rhs_and_block_jacobian,
                             (system, work, alpha, y, blocks, out, jac))[0]
    return {"n": n, "unknowns": int(y.size), "rhs_s": costs[1],
            "rhs_threaded_s": costs[THREADS], "rhs_block_jacobian_s": block}


def measure(n: int, method: str, setting: dict, rhs_s: float) -> dict:
    """One run of T_RUN of the row of n with the method at its setting (``bdf+threads``:
    bdf with the product on THREADS threads)."""
    threads = THREADS if method.endswith("+threads") else 1
    method = method.removesuffix("+threads")
    scene = row_scene(n, 0.7, 0.1, 2.0, threads=threads).validate()
    kw = {"rtol": setting["rtol"], "atol": setting["rtol"]} if setting["rtol"] else \
        {"dt": setting["dt"]}
    row = {"n": n, "method": method + ("+threads" if threads > 1 else ""),
           "setting": setting["setting"]}
    try:
        integrate(scene, method, min(0.01, 64 * (setting["dt"] or 0.01)), **kw)  # loaded
        t0 = time.perf_counter()
        r = integrate(scene, method, T_RUN, **kw)
    except StokesfilError as exc:
        return {**row, "status": str(exc).splitlines()[0]}
    wall = time.perf_counter() - t0
    stats = r.stats
    beats = int(np.sum(r.event_filament == 0)) / 2.0
    return {**row, "status": "ok", "steps": stats["steps"], "rhs_evals": stats["rhs_evals"],
            "jacobians": stats["jacobian_evals"], "lu": stats["lu_decompositions"],
            "events": int(r.event_t.size), "events_per_T": r.event_t.size / T_RUN,
            "run_s": wall, "step_s": wall / max(stats["steps"], 1),
            "beat_s": wall / beats if beats else None,
            "rhs_share": stats["rhs_evals"] * rhs_s / wall}


def predicted_seconds(earlier: list[dict], n: int) -> float | None:
    """A method's run time at n from its last run, grown as its last two runs grew (at
    least as n^2, the product's growth); None before its first run."""
    if not earlier:
        return None
    last = earlier[-1]
    power = 2.0
    if len(earlier) > 1:
        prev = earlier[-2]
        power = max(power, np.log(last["run_s"] / prev["run_s"]) / np.log(last["n"] / prev["n"]))
    return last["run_s"] * (n / last["n"]) ** power


def slope(ns, values) -> float:
    """Least-squares slope of log value on log n over n >= 4 (nan with fewer than two)."""
    ns, values = np.asarray(ns, float), np.asarray(values, float)
    keep = ns >= 4
    if keep.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(ns[keep]), np.log(values[keep]), 1)[0])


def figure(costs: list[dict], runs: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = [c["n"] for c in costs]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    for key, label in (("rhs_s", "RHS"), ("rhs_threaded_s", f"RHS, {THREADS} threads"),
                       ("rhs_block_jacobian_s", "RHS + block Jacobian")):
        axes[0].loglog(ns, [c[key] for c in costs], "o-", label=label)
    ref = np.array(ns, float)
    axes[0].loglog(ref, costs[0]["rhs_s"] * (ref / ref[0]) ** 2, "k--", lw=0.8, label="n^2")
    axes[0].set_xlabel("filaments n")
    axes[0].set_ylabel("seconds per call")
    axes[0].legend(fontsize=8)
    axes[0].set_title("cost per call", fontsize=10)
    for method in dict.fromkeys(r["method"] for r in runs):
        ok = [r for r in runs if r["method"] == method and r["status"] == "ok"]
        label = f"{method} {ok[0]['setting']}" if ok else method
        axes[1].loglog([r["n"] for r in ok], [r["beat_s"] for r in ok], "o-", label=label)
        axes[2].loglog([r["n"] for r in ok], [r["steps"] / T_RUN for r in ok], "o-",
                       label=method)
    axes[2].loglog(ns, [next(r["events_per_T"] for r in runs if r["n"] == n
                             and r["status"] == "ok") for n in ns], "k^--",
                   label="switch events")
    axes[1].set_xlabel("filaments n")
    axes[1].set_ylabel("wall seconds per beat of filament 1")
    axes[1].legend(fontsize=7)
    axes[1].set_title(f"a run (M_b = 2, d = 0.7, T = {T_RUN:g})", fontsize=10)
    axes[2].set_xlabel("filaments n")
    axes[2].set_ylabel("per unit time")
    axes[2].legend(fontsize=7)
    axes[2].set_title("steps and switch events per unit time", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--methods", default="bdf,bdf+threads,ros34pw2,euler,scipy-lsoda,cvode")
    ap.add_argument("--budget", type=float, default=240.0,
                    help="skip a method at the next n when its run there would take more "
                    "than this many seconds (predicted from its last two runs)")
    ap.add_argument("--settings-from", default="reports/work_precision.json",
                    help="the work-precision study whose trusted settings (on "
                    f"{SETTINGS_CASE}) the runs use")
    ap.add_argument("--out", default="reports/rows")
    a = ap.parse_args()
    sizes = [int(v) for v in a.sizes.split(",")]
    methods = a.methods.split(",")
    settings = trusted_settings(Path(a.settings_from),
                                [m.removesuffix("+threads") for m in methods])
    settings.update({m: settings[m.removesuffix("+threads")] for m in methods})
    prov = Provenance.start("OPENBLAS_NUM_THREADS=1 python benchmarks/row_cost.py "
                            f"--sizes {a.sizes} --methods {a.methods} --budget {a.budget:g} "
                            f"--out {a.out}")
    costs, runs = [], []
    done: dict[str, list[dict]] = {}
    for n in sizes:
        costs.append(per_call_costs(n))
        print(json.dumps(costs[-1]), flush=True)
        for method in methods:
            guess = predicted_seconds(done.get(method, []), n)
            if guess is not None and guess > a.budget:
                runs.append({"n": n, "method": method, "setting": settings[method]["setting"],
                             "status": f"skipped: over the {a.budget:g} s budget "
                             f"(~{guess:.0f} s)"})
            else:
                rhs = costs[-1]["rhs_threaded_s" if method.endswith("+threads") else "rhs_s"]
                runs.append(measure(n, method, settings[method], rhs))
                if runs[-1]["status"] == "ok":
                    done.setdefault(method, []).append(runs[-1])
            print(json.dumps(runs[-1]), flush=True)
    prov.finish()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    figure(costs, runs, out / "cost.png")
    ns = [c["n"] for c in costs]
    growth = {k: slope(ns, [c[k] for c in costs])
              for k in ("rhs_s", "rhs_threaded_s", "rhs_block_jacobian_s")}
    method_growth = {}
    for method in methods:
        ok = [r for r in runs if r["method"] == method and r["status"] == "ok"]
        if len({r["n"] for r in ok if r["n"] >= 4}) >= 2:
            method_growth[method] = {k: slope([r["n"] for r in ok], [r[k] for r in ok])
                                     for k in ("steps", "events_per_T", "step_s", "run_s")}
    lines = ["# Rows: how the cost grows with the number of filaments", "",
             prov.markdown(), "",
             f"Row of n filaments, N = 20, d = 0.7, M_b = 2, phases 0.1 apart; runs to "
             f"T = {T_RUN:g}, each method at its trusted setting on the pair at M_b = 2 "
             f"({a.settings_from}: the cheapest setting that meets omega error 1e-3 there, "
             "every tighter one too; a row's own trusted setting may be tighter), the "
             "methods one after the other at each n, one run each. RHS: in a compiled loop; "
             "RHS + block Jacobian: called from Python (about 10 us of numba's dispatch "
             "included); medians of 7 rounds. RHS share: RHS evaluations times the compiled "
             "RHS cost over the run's wall time. Exponents: least-squares slope of log cost "
             "on log n over n >= 4.", "",
             f"| n | unknowns | RHS | RHS, product on {THREADS} threads | speed-up | RHS + block "
             "Jacobian |", "|---|---|---|---|---|---|"]
    for c in costs:
        lines.append(f"| {c['n']} | {c['unknowns']} | {c['rhs_s'] * 1e6:.1f} us | "
                     f"{c['rhs_threaded_s'] * 1e6:.1f} us | "
                     f"{c['rhs_s'] / c['rhs_threaded_s']:.2f}x | "
                     f"{c['rhs_block_jacobian_s'] * 1e6:.1f} us |")
    lines += ["", "Per call: " + ", ".join(f"{k} ~ n^{v:.2f}" for k, v in growth.items())
              + ".", "",
              "| n | method | setting | steps | RHS | Jacobians | LUs | events/T | s/step | "
              "s/beat | run (s) | RHS share |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        if r["status"] != "ok":
            lines.append(f"| {r['n']} | {r['method']} | {r['setting']} | {r['status']} "
                         "| | | | | | | | |")
            continue
        beat = "" if r["beat_s"] is None else f"{r['beat_s']:.3g}"
        lines.append(f"| {r['n']} | {r['method']} | {r['setting']} | {r['steps']} | "
                     f"{r['rhs_evals']} | {r['jacobians']} | {r['lu']} | "
                     f"{r['events_per_T']:.0f} | {r['step_s'] * 1e6:.0f} us | {beat} | "
                     f"{r['run_s']:.2f} | {100 * r['rhs_share']:.0f} % |")
    lines += ["", "Growth exponents of a run (cost ~ n^p):", "",
              "| method | steps | events/T | s/step | run |", "|---|---|---|---|---|"]
    for method, g in method_growth.items():
        lines.append(f"| {method} | {g['steps']:.2f} | {g['events_per_T']:.2f} | "
                     f"{g['step_s']:.2f} | {g['run_s']:.2f} |")
    paying = [c for c in costs if c["rhs_s"] > c["rhs_threaded_s"]]
    if THREADS > 1:
        lines += ["", f"The product on {THREADS} threads against the serial one, per call: "
                  + ", ".join(f"{c['rhs_s'] / c['rhs_threaded_s']:.2f}x at n = {c['n']}"
                              for c in costs)
                  + (f"; it pays from n = {paying[0]['n']}" if paying else "; it never pays")
                  + ". Whole runs, bdf+threads against bdf: "
                  + ", ".join(f"{b['run_s'] / t['run_s']:.2f}x at n = {b['n']}"
                              for b in runs if b["method"] == "bdf" and b["status"] == "ok"
                              for t in runs if t["method"] == "bdf+threads"
                              and t["n"] == b["n"] and t["status"] == "ok") + "."]
    if "ros34pw2" in methods:
        lines += ["", "ros34pw2 (like every Rosenbrock-W method) factors W one filament "
                  "block at a time from n = 3 (a W-method keeps its order for any A); pairs "
                  "keep the dense W. Dense against block W side by side: "
                  "reports/rows/restart.md."]
    lines += ["", "![cost](cost.png)", ""]
    (out / "cost.md").write_text("\n".join(lines))
    (out / "cost.json").write_text(json.dumps(
        {"per_call": costs, "runs": runs, "growth": growth, "method_growth": method_growth,
         "settings": settings, "provenance": prov.as_dict()}, indent=1))
    print(f"wrote {out / 'cost.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
