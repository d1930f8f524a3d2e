"""First-run time of a command after a fresh install: an empty compile cache, whole process.

What a new user waits for the first time (issue "compile time"): each repeat runs the
command in a fresh ``python -m stokesfil`` process with ``XDG_CACHE_HOME`` pointing at a new
empty directory, so every kernel the command needs is compiled, and times the whole
process. Several checkouts are measured interleaved (a round of every checkout, then the
next round), so load changes hit them alike::

    git worktree add ../stokesfil-before 45cecde
    python benchmarks/compile_time.py --repeats 2 ../stokesfil-before . \
        --out reports/compile_time.md

Prints and writes per checkout every repeat, the median and the spread (max - min), and
the ratio of the medians to the first checkout's; with the CPU model and the load.
"""

from __future__ import annotations

import argparse
import os
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from stokesfil.studies.engine.provenance import cpu_model, cpu_target

DEFAULT_COMMAND = "run --Mb 1 --quiet"


def first_run_seconds(checkout: str, command: list[str]) -> float:
    """Whole-process seconds of ``python -m stokesfil COMMAND`` in checkout, cache empty."""
    return first_run_wall_cpu(checkout, command)[0]


def first_run_wall_cpu(checkout: str, command: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of ``python -m stokesfil COMMAND`` in checkout, cache empty; CPU:
    user + system of the process and its children (the figure writers)."""
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, PYTHONPATH=os.path.abspath(checkout), XDG_CACHE_HOME=cache,
                   OPENBLAS_NUM_THREADS="1")
        env.pop("NUMBA_CACHE_DIR", None)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "stokesfil", *command, "--out", out],
                              env=env, cwd=out, capture_output=True, text=True)
        seconds = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{checkout}: exit {proc.returncode}\n{proc.stderr[-2000:]}")
    return seconds, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("checkouts", nargs="+", help="checkout directories (holding stokesfil/)")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--command", default=DEFAULT_COMMAND,
                   help=f"stokesfil arguments (default {DEFAULT_COMMAND!r}; --out is added)")
    p.add_argument("--out", help="markdown file to write")
    a = p.parse_args()
    command = shlex.split(a.command)
    load0 = os.getloadavg()
    times: dict[str, list[float]] = {c: [] for c in a.checkouts}
    cpu: dict[str, list[float]] = {c: [] for c in a.checkouts}
    for r in range(a.repeats):
        for c in a.checkouts:
            wall, used = first_run_wall_cpu(c, command)
            times[c].append(wall)
            cpu[c].append(used)
            print(f"round {r + 1}: {c}: {wall:.1f} s wall, {used:.1f} s CPU", flush=True)
    load1 = os.getloadavg()
    base = statistics.median(times[a.checkouts[0]])
    base_cpu = statistics.median(cpu[a.checkouts[0]])
    lines = [
        "# First run after a fresh install (compile time)",
        "",
        f"`stokesfil {a.command}` in a fresh process with an empty compile cache, whole "
        f"process, {a.repeats} interleaved repeats per checkout. CPU: {cpu_model()} "
        f"({cpu_target()}), {os.cpu_count()} cores; load {load0[0]:.2f} before, "
        f"{load1[0]:.2f} after.",
        f"Command: `python benchmarks/compile_time.py --repeats {a.repeats} "
        f"{' '.join(a.checkouts)}`",
        "",
        "| checkout | repeats, wall (s) | median (s) | spread (s) | ratio to first | "
        "CPU, repeats (s) | CPU median (s) | CPU ratio to first |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c, ts in times.items():
        med = statistics.median(ts)
        med_cpu = statistics.median(cpu[c])
        lines.append(f"| {c} | {', '.join(f'{t:.1f}' for t in ts)} | {med:.1f} | "
                     f"{max(ts) - min(ts):.1f} | {med / base:.2f} | "
                     f"{', '.join(f'{t:.1f}' for t in cpu[c])} | {med_cpu:.1f} | "
                     f"{med_cpu / base_cpu:.2f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        Path(a.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
