"""Speed-up of the sweep's process pool over one worker, measured as a user sees it.

Each measurement is one ``stokesfil sweep ... --workers W --quiet`` subprocess into a fresh
store (pool start, kernel cache load and all runs included), the worker counts interleaved
(1, 2, 2, 1, 1, 2, ...) so that a change of machine load hits both alike. Reports the
median and spread of each and the ratio of medians, with the load average before and after.

    python benchmarks/test_sweep_speedup.py --repeats 2 --out reports/sweep/speedup.json
    python benchmarks/test_sweep_speedup.py --grid "--Mb 1,2 --dphi0 0,0.49 --T 5"
    python benchmarks/test_sweep_speedup.py --grid "$SHORT" --repeats 6 \
        --checkouts /path/to/before,.        # several checkouts, every one in every round

With ``--checkouts`` each round runs every checkout at 1 and at 2 workers (the order of the
worker counts alternating between rounds); it reports per checkout and worker count the
median and spread of the wall seconds and of the CPU seconds of the sweep and its workers,
and the speed-up (1 worker over 2) per round and of the medians. ``SHORT`` (the grid of
8 pair runs of about 0.4 to 1 s on an idle Zen 5 core) is :data:`SHORT_GRID`.

The test (marked slow: ``pytest benchmarks -m slow -k speedup``) runs a small grid and checks
that both worker counts store the same rows; it asserts no time.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from checkouts import (
    checkout_env,
    children_cpu_seconds,
    interleaved_rounds,
    median_spread,
    per_round_ratios,
    ratio_of_medians,
)

from stokesfil.studies.engine.provenance import cpu_model, cpu_target

REPO = Path(__file__).resolve().parents[1]
#: the paper's figure 6a grid at T = 20
FIG6A_GRID = "--Mb 0.6:3.0:0.2 --d 0.7 --dphi0 0,0.01,0.49,0.5 --T 20 --Tstar 15"
#: 8 short pair runs (0.4 to 1 s each on an idle Zen 5 core)
SHORT_GRID = "--Mb 2,3 --d 0.7 --dphi0 0,0.1,0.25,0.49 --T 8 --Tstar 6"


def _load() -> list[float]:
    return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]] \
        if Path("/proc/loadavg").exists() else []


def time_sweep(grid: str, workers: int, store: Path, checkout: Path = REPO) -> float:
    """Wall seconds of one sweep subprocess into a fresh store."""
    return time_sweep_cpu(grid, workers, store, checkout)[0]


def time_sweep_cpu(grid: str, workers: int, store: Path,
                   checkout: Path = REPO) -> tuple[float, float]:
    """(wall, CPU) seconds of one sweep subprocess of ``checkout`` into a fresh store; CPU:
    user + system of the sweep and its workers."""
    env = checkout_env(str(Path(checkout).resolve()), one_blas_thread=False)
    before = children_cpu_seconds()
    start = time.perf_counter()
    # cwd: the store's directory, not a checkout (python -m puts the cwd first on the path)
    subprocess.run([sys.executable, "-m", "stokesfil", "sweep", *shlex.split(grid),
                    "--workers", str(workers), "--quiet", "--store", str(store)],
                   env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                   cwd=Path(store).parent)
    return time.perf_counter() - start, children_cpu_seconds() - before


def compare_checkouts(grid: str, checkouts: list[str], repeats: int) -> dict:
    """Every checkout at 1 and 2 workers in every round (module docstring)."""
    with tempfile.TemporaryDirectory() as tmp:
        for i, c in enumerate(checkouts):  # warm each checkout's compile cache
            time_sweep_cpu(grid, 1, Path(tmp) / f"warm_{i}.sqlite", c)

        def both_worker_counts(c: str, r: int) -> dict[int, tuple[float, float]]:
            """(wall, CPU) seconds by worker count, their order alternating between rounds."""
            measured = {}
            for w in ((1, 2) if r % 2 == 0 else (2, 1)):
                store = Path(tmp) / f"r{r}_c{checkouts.index(c)}_w{w}.sqlite"
                measured[w] = wall, used = time_sweep_cpu(grid, w, store, c)
                print(f"round {r + 1} {c} workers {w}: {wall:.2f} s wall, {used:.2f} s "
                      "CPU", file=sys.stderr, flush=True)
            return measured

        rounds = interleaved_rounds(checkouts, repeats, both_worker_counts)
    seconds = {c: {w: [m[w][0] for m in ms] for w in (1, 2)}
               for c, ms in rounds.by_checkout.items()}
    cpu = {c: {w: [m[w][1] for m in ms] for w in (1, 2)} for c, ms in rounds.by_checkout.items()}
    out = {"grid": grid, "repeats": repeats, "load_before": list(rounds.load_before),
           "load_after": list(rounds.load_after), "cores": os.cpu_count(), "cpu": cpu_model(),
           "cpu_target": cpu_target(), "seconds": seconds, "cpu_seconds": cpu, "checkouts": {}}
    for c in checkouts:
        wall = {w: median_spread(v) for w, v in seconds[c].items()}
        per_round = per_round_ratios(seconds[c][1], seconds[c][2])
        speedup_median, speedup_spread = median_spread(per_round)
        out["checkouts"][c] = {
            "median_wall": {w: m for w, (m, _) in wall.items()},
            "spread_wall": {w: s for w, (_, s) in wall.items()},
            "median_cpu": {w: statistics.median(v) for w, v in cpu[c].items()},
            "speedup_of_medians": ratio_of_medians(seconds[c][1], seconds[c][2]),
            "speedup_per_round": per_round,
            "speedup_median": speedup_median, "speedup_spread": speedup_spread}
    return out


def measure(grid: str, workers: tuple[int, ...] = (1, 2), repeats: int = 2,
            keep: Path | None = None) -> dict:
    """Interleaved timings; stores go to a temporary directory (or ``keep``)."""
    order = []
    for r in range(repeats):
        order += list(workers) if r % 2 == 0 else list(reversed(workers))
    times: dict[int, list[float]] = {w: [] for w in workers}
    load_before = _load()
    with tempfile.TemporaryDirectory() as tmp:
        where = keep or Path(tmp)
        for i, w in enumerate(order):
            times[w].append(time_sweep(grid, w, where / f"speedup_{i}_w{w}.sqlite"))
            print(f"workers {w}: {times[w][-1]:.1f} s", file=sys.stderr, flush=True)
    med = {w: statistics.median(v) for w, v in times.items()}
    base = workers[0]
    return {"grid": grid, "order": order, "seconds": times, "median_seconds": med,
            "spread_seconds": {w: median_spread(v)[1] for w, v in times.items()},
            "speedup_vs_first": {w: med[base] / med[w] for w in workers},
            "load_before": load_before, "load_after": _load(), "cores": os.cpu_count(),
            "cpu": cpu_model(), "cpu_target": cpu_target()}


@pytest.mark.slow
def test_pool_and_single_worker_store_the_same_rows(tmp_path):
    from stokesfil.sweep import Store

    grid = "--Mb 1,2 --dphi0 0,0.49 --T 2 --Tstar 1"
    for w in (1, 2):
        time_sweep(grid, w, tmp_path / f"w{w}.sqlite")
    rows = [{r["key"]: {k: v for k, v in r["results"].items() if k != "integrate_seconds"}
             for r in Store(tmp_path / f"w{w}.sqlite", readonly=True).rows()} for w in (1, 2)]
    assert len(rows[0]) == 4 and rows[0] == rows[1]  # bit for bit, timing aside


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", default=FIG6A_GRID, help="sweep flags (default: figure 6a)")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", help="write the result as JSON here")
    ap.add_argument("--checkouts", help="comma-separated checkout directories to compare "
                    "(default: this one alone, as before)")
    args = ap.parse_args()
    if args.checkouts:
        result = compare_checkouts(args.grid, args.checkouts.split(","), args.repeats)
    else:
        result = measure(args.grid, repeats=args.repeats)
    text = json.dumps(result, indent=1)
    if args.out:
        Path(args.out).write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
