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
import shlex
import statistics
import subprocess
import sys
import tempfile
import time

from checkouts import (
    add_checkout_arguments,
    checkout_env,
    children_cpu_seconds,
    exit_on_failure,
    interleaved_rounds,
    median_spread,
    parse_checkouts,
    print_and_write,
    ratio_of_medians,
)

from stokesfil.studies.engine.provenance import cpu_model, cpu_target

DEFAULT_COMMAND = "run --Mb 1 --quiet"


def first_run_seconds(checkout: str, command: list[str]) -> float:
    """Whole-process seconds of ``python -m stokesfil COMMAND`` in checkout, cache empty."""
    return first_run_wall_cpu(checkout, command)[0]


def first_run_wall_cpu(checkout: str, command: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of ``python -m stokesfil COMMAND`` in checkout, cache empty; CPU:
    user + system of the process and its children (the figure writers)."""
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        env = checkout_env(checkout, XDG_CACHE_HOME=cache)
        env.pop("NUMBA_CACHE_DIR", None)
        before = children_cpu_seconds()
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "stokesfil", *command, "--out", out],
                              env=env, cwd=out, capture_output=True, text=True)
        seconds = time.perf_counter() - t0
        cpu = children_cpu_seconds() - before
    exit_on_failure(proc, checkout)
    return seconds, cpu


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_checkout_arguments(p, repeats=2, labels=False, out="markdown file to write")
    p.add_argument("--command", default=DEFAULT_COMMAND,
                   help=f"stokesfil arguments (default {DEFAULT_COMMAND!r}; --out is added)")
    a, _ = parse_checkouts(p)
    command = shlex.split(a.command)
    rounds = interleaved_rounds(
        a.checkouts, a.repeats, lambda c, _round: first_run_wall_cpu(c, command),
        lambda r, c, m: f"round {r}: {c}: {m[0]:.1f} s wall, {m[1]:.1f} s CPU")
    load0, load1 = rounds.load_before, rounds.load_after
    times = {c: [m[0] for m in ms] for c, ms in rounds.by_checkout.items()}
    cpu = {c: [m[1] for m in ms] for c, ms in rounds.by_checkout.items()}
    first = a.checkouts[0]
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
        med, spread = median_spread(ts)
        lines.append(f"| {c} | {', '.join(f'{t:.1f}' for t in ts)} | {med:.1f} | "
                     f"{spread:.1f} | {ratio_of_medians(ts, times[first]):.2f} | "
                     f"{', '.join(f'{t:.1f}' for t in cpu[c])} | "
                     f"{statistics.median(cpu[c]):.1f} | "
                     f"{ratio_of_medians(cpu[c], cpu[first]):.2f} |")
    print_and_write(lines, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
