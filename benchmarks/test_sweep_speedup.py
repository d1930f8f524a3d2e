"""Speed-up of the sweep's process pool over one worker, measured as a user sees it.

Each measurement is one ``stokesfil sweep ... --workers W --quiet`` subprocess into a fresh
store (pool start, kernel cache load and all runs included), the worker counts interleaved
(1, 2, 2, 1, 1, 2, ...) so that a change of machine load hits both alike. Reports the
median and spread of each and the ratio of medians, with the load average before and after.

    python benchmarks/test_sweep_speedup.py --repeats 2 --out reports/sweep/speedup.json
    python benchmarks/test_sweep_speedup.py --grid "--Mb 1,2 --dphi0 0,0.49 --T 5"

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

from stokesfil.studies.engine.provenance import cpu_model, cpu_target

REPO = Path(__file__).resolve().parents[1]
#: the paper's figure 6a grid at T = 20
FIG6A_GRID = "--Mb 0.6:3.0:0.2 --d 0.7 --dphi0 0,0.01,0.49,0.5 --T 20 --Tstar 15"


def _load() -> list[float]:
    return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]] \
        if Path("/proc/loadavg").exists() else []


def time_sweep(grid: str, workers: int, store: Path) -> float:
    """Wall seconds of one sweep subprocess into a fresh store."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "stokesfil", "sweep", *shlex.split(grid),
                    "--workers", str(workers), "--quiet", "--store", str(store)],
                   env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return time.perf_counter() - start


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
            "spread_seconds": {w: max(v) - min(v) for w, v in times.items()},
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
    args = ap.parse_args()
    result = measure(args.grid, repeats=args.repeats)
    text = json.dumps(result, indent=1)
    if args.out:
        Path(args.out).write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
