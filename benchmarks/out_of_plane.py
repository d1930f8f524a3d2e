"""Is the planar beat of one filament stable to perturbations out of its plane?
(docs/model.md §10; the table is reports/carpets/out_of_plane.md.)

One filament at the paper's parameters (N = 20, K = 5000, eps = ds, wall, drive axis e2),
started straight at the mean angle with alpha = +1 and leaned out of the x-z plane by
``--lean`` rad (the node y-coordinates are then ds * j * sin(lean)), run on the 3D problem
with bdf at rtol --rtol, atol --atol for --beats beats (2 * beats switch events, or
T = 1.5 x beats periods of the planar beat, whichever comes first). The
out-of-plane amplitude is A(t) = RMS over the free nodes of their y-coordinates. Its log is
averaged over each beat (between two left switches), and the growth rate sigma (per T) is
the least-squares slope of those beat means against the beats' mid times over the beats
after --skip (the in-plane transient from the straight start). Per beat the amplitude is
multiplied by exp(sigma P), P the mean period of the fitted beats: < 1 decays (the planar
beat is stable), > 1 grows. The spread is the largest deviation of the beat means from the
fitted line, in log units. Only beats whose mean amplitude is below --cap enter the fit
(the linear regime: at larger amplitudes the filament leaves its plane altogether). Two
more runs at --check-Mb: at --lean / 10 (the rate of the linearized dynamics does not
depend on the amplitude) and without the wall (whether the wall causes what is seen). The
rigid-lean fraction says how much of the out-of-plane shape is a rigid rotation about the
base (:func:`lean_fraction`).

    OPENBLAS_NUM_THREADS=1 python benchmarks/out_of_plane.py --out reports/carpets
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from stokesfil.integrators import integrate
from stokesfil.model.scene import single_scene
from stokesfil.observables import left_switch_times


def amplitude(result) -> np.ndarray:
    """A(t) (S,): RMS of the free nodes' y-coordinates (l) at each sample of a 3D run."""
    y = result.y.reshape(result.y.shape[0], -1, 3)[:, :, 1]
    return np.sqrt(np.mean(y * y, axis=1))


def lean_fraction(result, cap: float) -> float:
    """How much of the out-of-plane shape is a rigid lean about the base: (y . s)^2 /
    (|y|^2 |s|^2) over the free nodes (s their arclengths) at the last sample whose
    amplitude is below ``cap`` (1: y proportional to s)."""
    below = np.nonzero(amplitude(result) < cap)[0]
    y = result.y[below[-1]].reshape(-1, 3)[:, 1]
    s = np.arange(1, y.size + 1, dtype=float)
    return float((y @ s) ** 2 / ((y @ y) * (s @ s)))


def growth_rate(result, skip: int, cap: float = math.inf) -> dict:
    """sigma (1/T), the per-beat factor exp(sigma P), P and the fit's spread (module
    docstring), from the beats after ``skip`` left switches whose mean amplitude is below
    ``cap`` (l)."""
    switches = left_switch_times(result, 0)
    log_a = np.log(np.maximum(amplitude(result), 1e-300))
    mids, means = [], []
    for t0, t1 in zip(switches[skip:], switches[skip + 1:], strict=False):
        inside = (result.t >= t0) & (result.t < t1)
        if inside.sum() >= 3 and np.mean(log_a[inside]) < math.log(cap):
            mids.append(0.5 * (t0 + t1))
            means.append(float(np.mean(log_a[inside])))
    mids, means = np.array(mids), np.array(means)
    if mids.size < 3:
        return {"sigma": math.nan, "factor": math.nan, "period": math.nan,
                "spread": math.nan, "beats": int(mids.size)}
    slope, intercept = np.polyfit(mids, means, 1)
    period = float(np.mean(np.diff(switches[skip:skip + mids.size + 1])))
    return {"sigma": float(slope), "factor": float(math.exp(slope * period)),
            "period": period, "spread": float(np.max(np.abs(means - (slope * mids + intercept)))),
            "beats": int(mids.size), "amplitude_start": float(math.exp(means[0])),
            "amplitude_end": float(math.exp(means[-1]))}


def measure(mb: float, lean: float, beats: int, skip: int, rtol: float, atol: float,
            n_segments: int, cap: float, wall: bool = True) -> dict:
    scene = single_scene(mb, n_segments=n_segments, lean=lean, wall=wall)
    # a first short planar run gives the period, so that the samples resolve every beat
    probe = integrate(single_scene(mb, n_segments=n_segments, wall=wall), "bdf", 1e3,
                      stop_after_events=4, rtol=1e-5)
    period = float(np.diff(left_switch_times(probe, 0))[-1]) if left_switch_times(
        probe, 0).size >= 2 else 2.0 * float(np.diff(probe.event_t)[-1])
    seconds = time.perf_counter()
    # T bounds the run once the filament has left its plane (its beat then slows a lot)
    result = integrate(scene, "bdf", 1.5 * beats * period, rtol=rtol, atol=atol,
                       sample_dt=period / 40,
                       stop_after_events=2 * beats + 1, max_steps=10**7)
    seconds = time.perf_counter() - seconds
    row = {"Mb": mb, "lean": lean, "wall": scene.wall, "T": float(result.t_end),
           "wall_s": seconds, "steps": result.stats["steps"],
           "lean_fraction": lean_fraction(result, cap),
           **growth_rate(result, skip, cap)}
    print(json.dumps(row), flush=True)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--Mb", default="0.6,1,1.4,1.8,2.2,2.6,3")
    parser.add_argument("--lean", type=float, default=1e-4)
    parser.add_argument("--check-Mb", type=float, default=2.2,
                        help="M_b of the runs at lean / 10 and without the wall (0: none)")
    parser.add_argument("--beats", type=int, default=60)
    parser.add_argument("--skip", type=int, default=10)
    parser.add_argument("--cap", type=float, default=1e-2)
    parser.add_argument("--rtol", type=float, default=1e-7)
    parser.add_argument("--atol", type=float, default=1e-10)
    parser.add_argument("--N", type=int, default=20)
    parser.add_argument("--out", type=Path, default=Path("reports/carpets"))
    args = parser.parse_args(argv)
    common = (args.beats, args.skip, args.rtol, args.atol, args.N, args.cap)
    rows = [measure(float(m), args.lean, *common) for m in args.Mb.split(",")]
    checks = ([measure(args.check_Mb, args.lean / 10, *common),
               measure(args.check_Mb, args.lean, *common, wall=False)]
              if args.check_Mb else [])
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"command": "python benchmarks/out_of_plane.py " + " ".join(argv or sys.argv[1:]),
            "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
            "load": os.getloadavg()[0], "N": args.N, "rtol": args.rtol, "atol": args.atol,
            "beats": args.beats, "skip": args.skip, "cap": args.cap, "lean": args.lean}
    (args.out / "out_of_plane.json").write_text(
        json.dumps({"meta": meta, "rows": rows, "checks": checks}, indent=1) + "\n")
    lines = ["| M_b | period P (T) | sigma (1/T) | factor per beat exp(sigma P) | fit spread "
             "(log) | A first -> last fitted beat | beats fitted | rigid-lean fraction | T run | "
             "wall (s) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows + checks:
        tag = "" if r in rows else (f" (lean {r['lean']:g})" if r["wall"] else " (no wall)")
        lines.append(f"| {r['Mb']:g}{tag} | {r['period']:.4g} | {r['sigma']:+.4g} | "
                     f"{r['factor']:.4f} | {r['spread']:.2g} | {r['amplitude_start']:.3g} -> "
                     f"{r['amplitude_end']:.3g} | {r['beats']} | {r['lean_fraction']:.4f} | "
                     f"{r['T']:.4g} | "
                     f"{r['wall_s']:.0f} |")
    (args.out / "out_of_plane_table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
