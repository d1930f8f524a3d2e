"""CPU seconds of each output a pair run writes after its loop, several checkouts interleaved::

    python benchmarks/pair_outputs.py --repeats 7 BEFORE_CHECKOUT . --labels before,after

One process per checkout (PYTHONPATH set to it) integrates the pair of ``stokesfil run
--filaments 2 --Mb 3 --d 0.7 --dphi0 0.49 --T 20`` once, imports what the run has imported
by then (matplotlib among it, as the run's background import does), then, each time the
parent asks, writes every output as ``stokesfil run`` does: each in a child forked from
that process (so every repeat pays a first call, lazy imports included), timed by the
child's user + system CPU seconds (``os.wait4``). The parent asks the checkouts in turn, a
round of each, so load changes hit them alike, and prints per output and checkout the
median and spread of the CPU seconds and the ratio of the medians to the first checkout's.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from checkouts import (
    add_checkout_arguments,
    checkout_env,
    interleaved_rounds,
    median_spread_text,
    parse_checkouts,
    ratio_of_medians,
)

CHILD = r"""
import json, os, sys, tempfile
from stokesfil import cli
from stokesfil.integrators import integrate
from stokesfil.integrators.registry import default_for
from stokesfil.model.scene import pair_scene
method, rtol = default_for(2)
result = integrate(pair_scene(separation=0.7, phase_difference=0.49, base_moment=3.0),
                   method, 20.0, rtol=rtol)
import stokesfil.plotting, stokesfil.plotting.pair  # the run's background import
from stokesfil.plotting import beat_figure
from stokesfil.plotting.pair import pair_figure
writers = {"trajectory.npz": lambda p: cli._save_trajectory(p, result),
           "beat.png": lambda p: beat_figure(result, p, 15.0),
           "pair.png": lambda p: pair_figure(result, p, 15.0)}
out = tempfile.mkdtemp()
print("ready", flush=True)
for _ in sys.stdin:
    times = {}
    for name, write in writers.items():
        pid = os.fork()
        if pid == 0:
            write(os.path.join(out, name))
            os._exit(0)
        _, status, usage = os.wait4(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0, name
        times[name] = usage.ru_utime + usage.ru_stime
    print(json.dumps(times), flush=True)
"""


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_checkout_arguments(p, repeats=7, out="JSON file to write every measurement to")
    a, labels = parse_checkouts(p)
    procs = {}
    for c in a.checkouts:
        # cwd: not a checkout (python -c puts the cwd first on the path)
        procs[c] = subprocess.Popen([sys.executable, "-c", CHILD], env=checkout_env(c),
                                    text=True, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                    cwd=tempfile.gettempdir())
    for c, proc in procs.items():
        if proc.stdout.readline().strip() != "ready":
            raise SystemExit(f"{c}: the child did not start")

    def write_outputs(c: str, _round: int) -> dict[str, float]:
        procs[c].stdin.write("go\n")
        procs[c].stdin.flush()
        return json.loads(procs[c].stdout.readline())

    rounds = interleaved_rounds(
        a.checkouts, a.repeats, write_outputs, lambda r, c, m: f"round {r} {c}: " + ", ".join(
            f"{k} {v:.3f} s" for k, v in m.items()))
    for proc in procs.values():
        proc.stdin.close()
        proc.wait()
    times = rounds.by_checkout
    load0, load1 = rounds.load_before, rounds.load_after
    first = a.checkouts[0]
    names = list(times[first][0])
    print(f"\nCPU seconds per output, median (spread) of {a.repeats} interleaved rounds; load "
          f"{load0[0]:.2f} before, {load1[0]:.2f} after")
    print("| checkout | " + " | ".join(names) + " | " +
          " | ".join(f"{n} / first's" for n in names) + " |")
    print("|---|" + "---|" * (2 * len(names)))
    for c, label in zip(a.checkouts, labels, strict=True):
        column = {n: [t[n] for t in times[c]] for n in names}
        cells = [median_spread_text(column[n], digits=3) for n in names]
        ratios = [f"{ratio_of_medians(column[n], [t[n] for t in times[first]]):.2f}"
                  for n in names]
        print(f"| {label} | " + " | ".join(cells) + " | " + " | ".join(ratios) + " |")
    if a.out:
        Path(a.out).write_text(json.dumps({"load": [load0[0], load1[0]], "times": times,
                                           "labels": labels}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
