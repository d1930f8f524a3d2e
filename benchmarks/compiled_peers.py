"""Compiled CVODE against the native bdf and the Python-callback cvode peer (issue "equal
footing", the compiled peers).

On one filament (M_b = 2) and the pair (M_b = 3, d = 0.7, dphi0 = 0.49), both to T = 20 at
one rtol = atol (default 3.16e-6, the package default for both sizes), this runs ``bdf``,
``cvode-compiled``, CVODE's Adams-Moulton compiled the same way (not offered by name:
:data:`stokesfil.integrators.registry.CVODE_ADAMS_COMPILED`) and the ``cvode`` peer
(scikit-sundae, Python callbacks), and on request (``--methods``) ``lsoda-compiled`` (numbalsoda),
in interleaved rounds: every round runs every method on every case once, after one untimed
warm-up run each (the compiles). Times are each run's own loop time
(``RunResult.wall_seconds``: compile and set-up excluded); the table gives their median over
the rounds with the spread (max - min), the ratio of medians to ``bdf`` and the work counts
(identical in every round; CVODE's from its own counters)::

    OPENBLAS_NUM_THREADS=1 python benchmarks/compiled_peers.py --rounds 3 \\
        --out reports/peers/compiled.md
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from stokesfil.integrators import integrate
from stokesfil.integrators.registry import CVODE_ADAMS_COMPILED
from stokesfil.model.scene import pair_scene, single_scene
from stokesfil.studies.engine.provenance import Provenance

CASES = {
    "one filament, M_b = 2": lambda: single_scene(2.0),
    "pair, M_b = 3, d = 0.7, dphi0 = 0.49": lambda: pair_scene(0.7, 0.49, 3.0),
}
METHODS = {"bdf": "bdf", "cvode-compiled": "cvode-compiled",
           "cvode-adams-compiled": CVODE_ADAMS_COMPILED, "cvode": "cvode",
           "lsoda-compiled": "lsoda-compiled"}
DEFAULT_METHODS = ("bdf", "cvode-compiled", "cvode-adams-compiled", "cvode")
COUNTS = ("steps", "rejected_steps", "rhs_evals", "jacobian_evals", "lu_decompositions")


def _name(method) -> str:
    return method if isinstance(method, str) else method.info.name


def measure(rounds: int, t_end: float, rtol: float, methods: tuple = DEFAULT_METHODS
            ) -> dict[str, dict[str, dict]]:
    """case -> method -> {"times": [s], "stats": {...}, "events": int}; methods: names of
    METHODS (bdf first: the ratios are to it)."""
    chosen = [METHODS[m] for m in methods]
    scenes = {case: make() for case, make in CASES.items()}
    results: dict[str, dict[str, dict]] = {case: {} for case in CASES}
    for scene in scenes.values():
        for method in chosen:
            integrate(scene, method, 0.2, rtol=rtol)  # warm-up: compiles
    for r in range(rounds):
        for case, scene in scenes.items():
            for method in chosen:
                run = integrate(scene, method, t_end, rtol=rtol)
                entry = results[case].setdefault(_name(method), {"times": []})
                entry["times"].append(run.wall_seconds)
                entry["stats"] = run.stats
                entry["events"] = int(run.event_t.size)
                print(f"round {r + 1}: {case}: {_name(method)} {run.wall_seconds:.3f} s",
                      flush=True)
    return results


def table(results: dict[str, dict[str, dict]]) -> str:
    lines = []
    for case, by_method in results.items():
        base = statistics.median(by_method["bdf"]["times"])
        lines += [f"\n### {case}\n",
                  "| method | time (s), median | spread (s) | / bdf | steps | rejected | RHS | "
                  "Jacobians | LUs | events |", "|---|---|---|---|---|---|---|---|---|---|"]
        for name, entry in by_method.items():
            times = entry["times"]
            med = statistics.median(times)
            counts = " | ".join("n/a" if entry["stats"].get(k) is None else
                                f"{entry['stats'][k]:,}" for k in COUNTS)
            lines.append(f"| {name} | {med:.3f} | {max(times) - min(times):.3f} | "
                         f"{med / base:.2f} | {counts} | {entry['events']} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--T", type=float, default=20.0)
    parser.add_argument("--rtol", type=float, default=3.16e-6)
    parser.add_argument("--methods", default=",".join(DEFAULT_METHODS),
                        help=f"comma-separated, bdf first, of {', '.join(METHODS)} "
                             f"(lsoda-compiled needs numbalsoda)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    methods = tuple(args.methods.split(","))
    prov = Provenance.start(f"python benchmarks/compiled_peers.py --rounds {args.rounds} "
                            f"--T {args.T:g} --rtol {args.rtol:g} --methods {args.methods}")
    results = measure(args.rounds, args.T, args.rtol, methods)
    prov.finish()
    text = (f"## Compiled peers: rtol = atol = {args.rtol:g}, T = {args.T:g}, "
            f"{args.rounds} interleaved rounds\n\n{prov.markdown()}\n{table(results)}")
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        with args.out.open("a") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
