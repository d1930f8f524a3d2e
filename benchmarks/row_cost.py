"""How the cost of a row grows with its number of filaments n (issue "rows", cost growth).

For n = 2, 4, 8, 16, 32 filaments (N = 20, d = 0.7, M_b = 2, phases 0.1 apart), measured
in one process: the compiled right-hand side (the dense mobility product, O((n N)^2)) in a
compiled loop, the right-hand side with the per-filament Jacobian blocks (n blocks of 2N x
2N: O(n N^3) for their LUs in BDF) called from Python (about 10 us of numba's dispatch
included), each the median of 7 rounds of timed calls; and a run of T_RUN with bdf
at its default pair tolerance: accepted steps, RHS evaluations, switch events (each a
restart of BDF's history) per unit time, wall time per step and per run. Growth exponents
are least-squares slopes of log cost on log n over n >= 4.

    OPENBLAS_NUM_THREADS=1 python benchmarks/row_cost.py --out reports/rows
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from benchhelpers import in_compiled_loop, per_call

from stokesfil import problem
from stokesfil.integrators import integrate
from stokesfil.model.scene import row_scene
from stokesfil.studies.engine.provenance import Provenance

SIZES = (2, 4, 8, 16, 32)
T_RUN = 0.5


def measure(n: int) -> dict:
    scene = row_scene(n, 0.7, 0.1, 2.0).validate()
    system = scene.system()
    fns = problem.functions_of(system)
    work = fns.make_work(system)
    y, alpha = (np.ascontiguousarray(a, dtype=float) for a in scene.initial_state())
    out = np.empty_like(y)
    jac = np.zeros((y.size, y.size))
    blocks = problem.jacobian_blocks(system, y.size)
    rhs = in_compiled_loop(system, work, alpha, y, out)[0]
    block = per_call(fns.rhs_and_block_jacobian,
                     (system, work, alpha, y, blocks, out, jac))[0]
    integrate(scene, None, 0.01)  # compiled code loaded
    t0 = time.perf_counter()
    r = integrate(scene, None, T_RUN)
    wall = time.perf_counter() - t0
    return {"n": n, "unknowns": int(y.size), "rhs_s": rhs, "rhs_block_jacobian_s": block,
            "steps": r.stats["steps"], "rhs_evals": r.stats["rhs_evals"],
            "lu": r.stats["lu_decompositions"], "events": int(r.event_t.size),
            "events_per_T": r.event_t.size / T_RUN, "run_s": wall,
            "step_s": wall / max(r.stats["steps"], 1), "integrator": r.integrator,
            "rtol": r.settings.get("rtol")}


def slope(ns, values) -> float:
    ns, values = np.asarray(ns, float), np.asarray(values, float)
    keep = ns >= 4
    return float(np.polyfit(np.log(ns[keep]), np.log(values[keep]), 1)[0])


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = [r["n"] for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for key, label in (("rhs_s", "RHS"), ("rhs_block_jacobian_s", "RHS + block Jacobian"),
                       ("step_s", "bdf step (run average)")):
        axes[0].loglog(ns, [r[key] for r in rows], "o-", label=label)
    ref = np.array(ns, float)
    axes[0].loglog(ref, rows[0]["rhs_s"] * (ref / ref[0]) ** 2, "k--", lw=0.8, label="n^2")
    axes[0].set_xlabel("filaments n")
    axes[0].set_ylabel("seconds")
    axes[0].legend(fontsize=8)
    axes[0].set_title("cost per call", fontsize=10)
    axes[1].loglog(ns, [r["events_per_T"] for r in rows], "s-", label="switch events / T")
    axes[1].loglog(ns, [r["steps"] / T_RUN for r in rows], "o-", label="bdf steps / T")
    axes[1].loglog(ns, [r["run_s"] / T_RUN for r in rows], "^-", label="wall s / T")
    axes[1].set_xlabel("filaments n")
    axes[1].legend(fontsize=8)
    axes[1].set_title(f"a run (M_b = 2, T = {T_RUN:g}, bdf)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--out", default="reports/rows")
    a = ap.parse_args()
    sizes = [int(v) for v in a.sizes.split(",")]
    prov = Provenance.start(f"OPENBLAS_NUM_THREADS=1 python benchmarks/row_cost.py --out {a.out}")
    rows = []
    for n in sizes:
        rows.append(measure(n))
        print(json.dumps(rows[-1]), flush=True)
    prov.finish()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    figure(rows, out / "cost.png")
    ns = [r["n"] for r in rows]
    growth = {k: slope(ns, [r[k] for r in rows])
              for k in ("rhs_s", "rhs_block_jacobian_s", "steps", "events_per_T", "step_s",
                        "run_s")}
    lines = ["# Rows: how the cost grows with the number of filaments", "",
             prov.markdown(), "",
             f"Row of n filaments, N = 20, d = 0.7, M_b = 2, phases 0.1 apart; runs to "
             f"T = {T_RUN:g} with {rows[0]['integrator']} at rtol {rows[0]['rtol']:g} (the "
             "default for two or more filaments). RHS: in a compiled loop; RHS + block "
             "Jacobian: called from Python (about 10 us of numba's dispatch included); "
             "medians of 7 rounds. Exponents: "
             "least-squares slope of log cost on log n over n >= 4.", "",
             "| n | unknowns | RHS | RHS + block Jacobian | steps | RHS evals | LUs | events/T "
             "| s/step | run (s) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['n']} | {r['unknowns']} | {r['rhs_s'] * 1e6:.1f} us | "
                     f"{r['rhs_block_jacobian_s'] * 1e6:.1f} us | {r['steps']} | "
                     f"{r['rhs_evals']} | {r['lu']} | {r['events_per_T']:.0f} | "
                     f"{r['step_s'] * 1e6:.0f} us | {r['run_s']:.2f} |")
    lines += ["", "Growth exponents (cost ~ n^p): " + ", ".join(
        f"{k} {v:.2f}" for k, v in growth.items()) + ".", "", "![cost](cost.png)", ""]
    (out / "cost.md").write_text("\n".join(lines))
    (out / "cost.json").write_text(json.dumps({"rows": rows, "growth": growth,
                                               "provenance": prov.as_dict()}, indent=1))
    print(f"wrote {out / 'cost.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
