"""What a pair run with figures spends outside its integration, in wall and CPU seconds,
several checkouts interleaved (each a fresh process, warm compile cache)::

    python benchmarks/pair_outside.py --repeats 7 BEFORE_CHECKOUT . --labels before,after \
        --out reports/speed/pair_outside.json

Each round runs every checkout once (so load changes hit them alike):
``stokesfil run --filaments 2 --Mb 3 --d 0.7 --dphi0 0.49 --T 20 --quiet`` with its figures,
through ``cli.entry`` as the command runs it, with a probe that notes the main thread's CPU
seconds and the wall seconds of the time loop (from the moment the compiled loop runs, as
summary.json's ``wall_seconds``, to the return of ``integrate``). Measured per run:

- wall: the whole process, the loop (summary.json ``wall_seconds``), outside = the difference;
- CPU: user + system seconds of the process and its children (the figure writers), the
  loop's CPU (the main thread's, where the loop of a pair runs), outside = the difference.
  On a loaded machine the wall times grow with the load; the CPU times much less.

Prints per checkout the median and spread (max - min) of each, and the ratio of each
checkout's median outside time to the first checkout's, per round and over the rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from checkouts import (
    add_checkout_arguments,
    checkout_env,
    children_cpu_seconds,
    exit_on_failure,
    interleaved_rounds,
    median_spread_text,
    parse_checkouts,
    per_round_ratios,
)

PAIR = ["run", "--filaments", "2", "--Mb", "3", "--d", "0.7", "--dphi0", "0.49", "--T", "20",
        "--quiet"]

#: run in the child: the CLI's own entry, with the loop's CPU and wall seconds noted
PROBE = r"""
import atexit, json, sys, time
import stokesfil.integrators as integrators
from stokesfil import cli
record, real = {}, integrators.integrate

def integrate(*args, **kwargs):
    user = kwargs.get("on_running")
    def on_running():
        record["cpu0"], record["wall0"] = time.thread_time(), time.perf_counter()
        if user is not None:
            user()
    kwargs["on_running"] = on_running
    result = real(*args, **kwargs)
    record["loop_cpu"] = time.thread_time() - record.pop("cpu0")
    record["loop_wall"] = time.perf_counter() - record.pop("wall0")
    return result

integrators.integrate = integrate
atexit.register(lambda: print("PROBE " + json.dumps(record)))
sys.argv = ["stokesfil", *sys.argv[1:]]
cli.entry()
"""


def one_run(checkout: str, _round: int = 0) -> dict[str, float]:
    """Wall and CPU seconds of one pair run with figures in checkout."""
    with tempfile.TemporaryDirectory() as out:
        before = children_cpu_seconds()
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", PROBE, *PAIR, "--out", out],
                              env=checkout_env(checkout), cwd=out, capture_output=True,
                              text=True)
        wall = time.perf_counter() - t0
        cpu = children_cpu_seconds() - before
        exit_on_failure(proc, checkout)
        summary = json.loads((Path(out) / "summary.json").read_text())
    probe = json.loads(next(line for line in proc.stdout.splitlines()
                            if line.startswith("PROBE "))[6:])
    loop = summary["wall_seconds"]
    return {"wall": wall, "loop_wall": loop, "outside_wall": wall - loop, "cpu": cpu,
            "loop_cpu": probe["loop_cpu"], "outside_cpu": cpu - probe["loop_cpu"]}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_checkout_arguments(p, repeats=7, out="JSON file to write every measurement to")
    a, labels = parse_checkouts(p)
    for c in a.checkouts:  # warm each checkout's compile cache (and the page cache)
        one_run(c)
    rounds = interleaved_rounds(
        a.checkouts, a.repeats, one_run,
        lambda r, c, m: f"round {r} {c}: wall {m['wall']:.2f} loop {m['loop_wall']:.2f} "
                        f"outside {m['outside_wall']:.2f} s | cpu {m['cpu']:.2f} loop "
                        f"{m['loop_cpu']:.2f} outside {m['outside_cpu']:.2f} s")
    runs, load0, load1 = rounds.by_checkout, rounds.load_before, rounds.load_after
    first = a.checkouts[0]
    print(f"\nload {load0[0]:.2f} before, {load1[0]:.2f} after; {os.cpu_count()} cores; "
          f"median (spread) of {a.repeats} interleaved rounds, seconds")
    print("| checkout | whole wall | loop wall | outside wall | whole CPU | loop CPU | "
          "outside CPU | outside wall / first's | outside CPU / first's |")
    print("|---|---|---|---|---|---|---|---|---|")
    for c, label in zip(a.checkouts, labels, strict=True):
        col = {k: [m[k] for m in runs[c]] for k in runs[c][0]}
        ratios = {k: per_round_ratios(col[k], [m[k] for m in runs[first]])
                  for k in ("outside_wall", "outside_cpu")}
        print("| " + " | ".join([label] + [median_spread_text(v) for v in (
            col["wall"], col["loop_wall"], col["outside_wall"], col["cpu"], col["loop_cpu"],
            col["outside_cpu"], ratios["outside_wall"], ratios["outside_cpu"])]) + " |")
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps({
            "command": PAIR, "load": [load0[0], load1[0]], "cores": os.cpu_count(),
            "labels": dict(zip(a.checkouts, labels, strict=True)), "runs": runs}, indent=1)
            + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
