"""The per-run cost of every native method on square carpets (issue 36 item 5): what
``carpet_cost.py`` measures for bdf, for euler, rk4, semi-implicit, ros2, ros34pw2 and bdf.

Carpets of 2x2, 4x4 and 8x8 filaments at N = 10 and 20 (d = 0.7, M_b = 2, all in phase,
the wall on, the 3D problem), each method at the settings a user gets without options (its
default dt or rtol), to T = 0.5. Per run: wall seconds, accepted steps, RHS evaluations,
Jacobians and LUs where the method forms them, switch events, and the wall time per RHS
evaluation (the RHS plus the method's own work per RHS). Every method is compiled for the
3D problem by one untimed run first. A run predicted over ``--budget`` seconds (from a
warm-up run of T = 0.02, scaled to T = 0.5) is skipped, and says so, as is a size whose
smaller carpet of the same N was skipped. The repeats are interleaved (every run of a round
before the next round); entries are medians with the spread (max - min).

    OPENBLAS_NUM_THREADS=1 python benchmarks/carpet_methods.py --out reports/carpets

writes carpet_methods.json and carpet_methods.md there (``--report-only`` rewrites the md).
"""

from __future__ import annotations

import time

from benchhelpers import measured_report, report_parser
from carpet_cost import SEGMENTS, T_RUN, T_WARM, build
from checkouts import median_spread

from stokesfil.errors import StokesfilError
from stokesfil.integrators import integrate

METHODS = ("euler", "rk4", "semi-implicit", "ros2", "ros34pw2", "bdf")
SIDES = (2, 4, 8)  # carpet_cost's, without the 16 the scenes refuse


def scene_of(side: int, n_segments: int):
    """The side x side carpet of carpet_cost.py."""
    return build(side, n_segments)[0]


def one_run(scene, method: str, t_end: float) -> dict:
    t0 = time.perf_counter()
    r = integrate(scene, method, t_end)
    wall = time.perf_counter() - t0
    s = r.stats
    return {"run_s": wall, "steps": int(s["steps"]), "rhs_evals": int(s["rhs_evals"]),
            "jacobians": s.get("jacobian_evals"), "lu": s.get("lu_decompositions"),
            "events": int(r.event_t.size), "dt": r.settings.get("dt"),
            "rtol": r.settings.get("rtol")}


def measure(rounds: int, budget: float) -> dict:
    small = scene_of(2, 10)
    for method in METHODS:  # compile each loop for the 3D problem, untimed
        t0 = time.perf_counter()
        integrate(small, method, 1e-4)
        print(f"  compiled {method} for the 3D problem in {time.perf_counter() - t0:.1f} s",
              flush=True)
    plan = []
    for method in METHODS:
        for n_seg in SEGMENTS:
            skipped_smaller = False
            for side in SIDES:
                case = {"method": method, "side": side, "N": n_seg, "filaments": side * side,
                        "unknowns": 3 * side * side * n_seg}
                if skipped_smaller:
                    case["skipped"] = "its smaller carpet of the same N was skipped"
                else:
                    scene = scene_of(side, n_seg)
                    try:
                        warm = one_run(scene, method, T_WARM)
                    except StokesfilError as exc:
                        case["skipped"] = f"the warm-up run failed: {exc}"
                    else:
                        predicted = warm["run_s"] * T_RUN / T_WARM
                        case["predicted_s"] = predicted
                        if predicted > budget:
                            case["skipped"] = (f"predicted {predicted:.0f} s (its T = {T_WARM:g} "
                                               f"run scaled to T = {T_RUN:g}) > budget "
                                               f"{budget:g} s")
                        else:
                            case["scene"] = scene
                skipped_smaller = "skipped" in case
                print(f"  {method} {side}x{side} N={n_seg}: "
                      f"{case.get('skipped', 'to run')}", flush=True)
                plan.append(case)
    for r in range(rounds):
        for case in plan:
            if "scene" in case:
                try:
                    case.setdefault("runs", []).append(one_run(case["scene"], case["method"],
                                                               T_RUN))
                except StokesfilError as exc:
                    case["failed"] = str(exc)
                    case.pop("scene")
        print(f"  round {r + 1}/{rounds} done", flush=True)
    rows = []
    for case in plan:
        case.pop("scene", None)
        runs = case.pop("runs", [])
        if runs:
            median, spread = median_spread([x["run_s"] for x in runs])
            case.update({k: runs[-1][k] for k in runs[-1] if k != "run_s"})
            case.update(run_s=median, run_spread_s=spread, rounds=len(runs),
                        same_counts=all(x["steps"] == runs[0]["steps"] for x in runs),
                        per_rhs_ms=median / runs[-1]["rhs_evals"] * 1e3)
        rows.append(case)
    return {"T": T_RUN, "budget_s": budget, "rounds": rounds, "rows": rows}


def _count(v) -> str:
    return "-" if v is None else f"{v:,}"


def report(data: dict) -> str:
    lines = ["# Every native method on square carpets: the cost of a run", "",
             "Command: `OPENBLAS_NUM_THREADS=1 python benchmarks/carpet_methods.py --out "
             "reports/carpets`.", "", data.get("provenance", ""), "",
             f"Each method at its default settings to T = {data['T']:g}; medians of "
             f"{data['rounds']} interleaved rounds (spread max - min); budget "
             f"{data['budget_s']:g} s a run. Per RHS: the run's wall time over its RHS "
             "evaluations (the RHS and the method's own work).", "",
             "| method | carpet | N | unknowns | setting | run (s) | steps | RHS evals | "
             "Jacobians | LUs | switch events | per RHS (ms) | same counts |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        head = f"| {r['method']} | {r['side']}x{r['side']} | {r['N']} | {r['unknowns']:,} | "
        if "run_s" not in r:
            why = r.get("failed") or r.get("skipped", "")
            lines.append(head + f"- | {why} | | | | | | | |")
            continue
        setting = f"dt {r['dt']:g}" if r.get("dt") and not r.get("rtol") else \
            f"rtol {r['rtol']:g}"
        lines.append(head + f"{setting} | {r['run_s']:.3g} (±{r['run_spread_s']:.2g}) | "
                     f"{r['steps']:,} | {r['rhs_evals']:,} | {_count(r['jacobians'])} | "
                     f"{_count(r['lu'])} | {r['events']} | {r['per_rhs_ms']:.3g} | "
                     f"{'yes' if r['same_counts'] else 'no'} |")
    lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = report_parser(__doc__)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--budget", type=float, default=90.0)
    args = parser.parse_args()
    measured_report(args, "carpet_methods",
                    "OPENBLAS_NUM_THREADS=1 python benchmarks/carpet_methods.py",
                    lambda: measure(args.rounds, args.budget), report)


if __name__ == "__main__":
    main()
