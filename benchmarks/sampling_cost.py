"""What sampling costs a run: the same run at several sample_dt, interleaved, in one process.

    python benchmarks/sampling_cost.py --method bdf --filaments 1 --repeats 7

runs the scene (M_b, d as given) to T once untimed (compile, cache load), then rounds of one
run per sample_dt (default: 1e-3, the run default, and T, which samples t = 0 and T only),
and prints per sample_dt the median and spread (min-max) of the integration time
(``RunResult.wall_seconds``, the compile excluded) and of the process CPU time, the samples
stored, the sampling's RHS evaluations (``sample_rhs_evals``) and the median time per
sample over the run without samples. The same steps at every sample_dt (printed) show
that sampling does not touch the integration. The machine load is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time


def main() -> int:
    from stokesfil.integrators import integrate
    from stokesfil.model.scene import pair_scene, single_scene

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--method", default="bdf")
    p.add_argument("--rtol", type=float, default=3.16e-6, help="0 for a fixed-step method")
    p.add_argument("--filaments", type=int, choices=(1, 2), default=1)
    p.add_argument("--Mb", type=float, default=1.0)
    p.add_argument("--d", type=float, default=0.7)
    p.add_argument("--T", type=float, default=20.0)
    p.add_argument("--sample-dt", type=float, nargs="+", default=None,
                   help="the intervals compared (default 1e-3 and T)")
    p.add_argument("--repeats", type=int, default=7)
    a = p.parse_args()
    scene = (pair_scene(separation=a.d, base_moment=a.Mb) if a.filaments == 2
             else single_scene(base_moment=a.Mb))
    rtol = a.rtol if a.rtol > 0 else None
    intervals = a.sample_dt or [1e-3, a.T]
    print(f"load before {os.getloadavg()}")
    integrate(scene, a.method, a.T, rtol=rtol, sample_dt=a.T)  # compile / load, untimed
    wall: dict[float, list[float]] = {s: [] for s in intervals}
    cpu: dict[float, list[float]] = {s: [] for s in intervals}
    info: dict[float, tuple] = {}
    for _ in range(a.repeats):
        for s in intervals:
            c0 = time.process_time()
            r = integrate(scene, a.method, a.T, rtol=rtol, sample_dt=s)
            cpu[s].append(time.process_time() - c0)
            wall[s].append(r.wall_seconds)
            info[s] = (r.t.size, r.stats["steps"], r.stats.get("sample_rhs_evals"))
    print(f"load after {os.getloadavg()}")
    base = max(intervals)  # the fewest samples
    for s in intervals:
        med = statistics.median(wall[s])
        per = (med - statistics.median(wall[base])) / max(info[s][0] - info[base][0], 1)
        print(f"sample_dt {s:g}: integration {med:.4f} s [{min(wall[s]):.4f}, "
              f"{max(wall[s]):.4f}], cpu {statistics.median(cpu[s]):.4f} s | samples "
              f"{info[s][0]}, steps {info[s][1]}, sample_rhs_evals {info[s][2]} | "
              f"{per * 1e6:.2f} us per extra sample")
    return 0


if __name__ == "__main__":
    sys.exit(main())
