"""Time one pair run in several checkouts of stokesfil, interleaved, each in a fresh process.

How the per-change rows of reports/benchmarks.md were measured: one directory per version
(e.g. ``git worktree add ../v0 26bdb33``; each keeps its own numba cache, so compile the
first time by running this once), then::

    python benchmarks/compare_checkouts.py --repeats 3 --Mb 3 ../v0 ../v1 ../v2

runs v0, v1, v2, v0, v1, v2, ... (a round of every version, then the next round, so load
changes hit all versions alike), each a fresh ``python`` with PYTHONPATH set to the
checkout: an untimed warm-up run of T = 0.05, then the timed run (T = 20 and sample_dt =
1e-3 unless --T / --sample-dt say otherwise; --rtol 0 for a fixed-step method). Prints
per version
the wall and process-CPU times of every repeat, their medians and the ratio of the median
CPU time to the first version's, with the work counts and omega (the same step counts in
two versions mean the change did not touch the numerics). The machine load is printed
before and after.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

from checkouts import (
    add_checkout_arguments,
    checkout_env,
    interleaved_rounds,
    parse_checkouts,
    ratio_of_medians,
)

CHILD = r"""
import json, sys, time
from stokesfil.integrators import integrate
from stokesfil.model.scene import pair_scene, single_scene
from stokesfil.observables import frequency
mb, d, method, rtol = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3], float(sys.argv[4])
scene = (pair_scene(separation=d, base_moment=mb) if sys.argv[5] == "2"
         else single_scene(base_moment=mb))
t_end, sample_dt = float(sys.argv[6]), float(sys.argv[7])
rtol = rtol if rtol > 0 else None  # a fixed-step method takes no tolerance
integrate(scene, method, 0.05, rtol=rtol)
c0, t0 = time.process_time(), time.perf_counter()
r = integrate(scene, method, t_end, rtol=rtol, sample_dt=sample_dt)
print(json.dumps({"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0,
                  "stats": r.stats, "samples": int(r.t.size),
                  "omega": [frequency(r, k, 0.75 * t_end) for k in range(scene.n_filaments)]}))
"""


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_checkout_arguments(p, repeats=3, labels=False)
    p.add_argument("--Mb", type=float, default=3.0)
    p.add_argument("--d", type=float, default=0.7)
    p.add_argument("--method", default="ros34pw2")
    p.add_argument("--rtol", type=float, default=3e-6)
    p.add_argument("--filaments", type=int, choices=(1, 2), default=2,
                   help="2: the pair at separation d (default); 1: one filament")
    p.add_argument("--T", type=float, default=20.0, help="end time of the timed run")
    p.add_argument("--sample-dt", type=float, default=1e-3,
                   help="sampling interval of the timed run (default 1e-3, the run default)")
    a, _ = parse_checkouts(p)

    def timed_run(c: str, _round: int) -> dict:
        out = subprocess.run([sys.executable, "-c", CHILD, str(a.Mb), str(a.d), a.method,
                              str(a.rtol), str(a.filaments), str(a.T), str(a.sample_dt)],
                             cwd=c, env=checkout_env(c, one_blas_thread=False),
                             capture_output=True, text=True, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    rounds = interleaved_rounds(a.checkouts, a.repeats, timed_run)
    print(f"load before {rounds.load_before}")
    print(f"load after {rounds.load_after}")
    runs = rounds.by_checkout
    first_cpu = [r["cpu"] for r in runs[a.checkouts[0]]]
    for c, rs in runs.items():
        cpu = statistics.median(r["cpu"] for r in rs)
        print(f"{c}: wall {[round(r['wall'], 2) for r in rs]} median "
              f"{statistics.median(r['wall'] for r in rs):.2f} s | cpu "
              f"{[round(r['cpu'], 2) for r in rs]} median {cpu:.2f} s "
              f"({ratio_of_medians(first_cpu, [r['cpu'] for r in rs]):.2f}x) | "
              f"{rs[0]['stats']} samples {rs[0]['samples']} omega {rs[0]['omega'][0]:.8f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
