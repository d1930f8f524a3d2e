"""The half-space FMM product against the exact one, carpets 2x2 .. 16x16 (issue 36, item 5):
its error and its cost at every size.

``stokesfil.kernels.halfspace_fmm.fast_mobility_product_3d`` (a Stokes FMM over the nodes
and their mirror points, a Laplace FMM over the mirror points, pairs closer than a near
radius corrected to the regularized kernel) against the exact all-pairs product
(``mobility_product_3d`` with the wall kernel), on the carpets of ``fast_product.py``
(square, spacing 0.7, start-shaped filaments, random forces from a fixed seed). Per size
and near radius: the relative error of the fast velocities (largest component error over
the largest exact component, and RMS over RMS), the near pairs per node, and the median
time of each product over ``--repeats`` interleaved calls (the far field, its FMMs, on its
own too). One thread each (OMP_NUM_THREADS=1).

    OMP_NUM_THREADS=1 python benchmarks/halfspace_fmm.py --out reports/carpets

writes halfspace_fmm.json and halfspace_fmm.md there (``--report-only`` rewrites the md).
Needs ``pip install fmm3dpy`` (not a dependency of the package).
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before fmm3dpy loads its OpenMP runtime

import numpy as np  # noqa: E402
from benchhelpers import measured_report, report_parser  # noqa: E402
from carpet_cost import slope  # noqa: E402  benchmarks/ (this script's directory)
from fast_product import carpet_nodes  # noqa: E402

from stokesfil.kernels import halfspace_fmm  # noqa: E402
from stokesfil.kernels.mobility import AllPairs, Blakelet, mobility_product_3d  # noqa: E402

SIDES = (2, 4, 8, 16)
SEGMENTS = (10, 20)
NEAR_RADII = (1.0, 2.0)
PRECISION = 1e-6


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def measure(repeats: int, precision: float) -> dict:
    rng = np.random.default_rng(1)
    rows = []
    for n_seg in SEGMENTS:
        for side in SIDES:
            pos, eps = carpet_nodes(side, n_seg)
            force = np.ascontiguousarray(rng.standard_normal(pos.shape))
            exact = np.empty_like(pos)

            def run_exact(pos=pos, force=force, eps=eps, n_seg=n_seg, exact=exact):
                mobility_product_3d(Blakelet(), AllPairs(), pos, force, eps, n_seg, exact)

            run_exact()
            exact_s = median_time(run_exact, repeats)
            for radius in NEAR_RADII:
                pairs = halfspace_fmm.near_pairs(pos, radius)
                fast = halfspace_fmm.fast_mobility_product_3d(pos, force, eps, radius,
                                                              precision, pairs=pairs)
                fast_s = median_time(lambda pos=pos, force=force, eps=eps, r=radius, p=pairs:
                                     halfspace_fmm.fast_mobility_product_3d(
                                         pos, force, eps, r, precision, pairs=p), repeats)
                far_s = median_time(lambda pos=pos, force=force:
                                    halfspace_fmm.far_field(pos, force, precision), repeats)
                row = {"side": side, "filaments": side * side, "N": n_seg,
                       "nodes": int(pos.shape[0]), "eps": eps, "near_radius": radius,
                       "near_per_node": pairs[1].size / pos.shape[0],
                       "exact_s": exact_s, "fast_s": fast_s, "far_field_s": far_s,
                       "max_rel_error": float(np.abs(fast - exact).max() / np.abs(exact).max()),
                       "rms_rel_error": float(np.sqrt(np.mean((fast - exact) ** 2))
                                              / np.sqrt(np.mean(exact ** 2)))}
                rows.append(row)
                print(f"  {side}x{side} N={n_seg} P={row['nodes']} radius {radius:g}: exact "
                      f"{exact_s * 1e3:.2f} ms, fast {fast_s * 1e3:.2f} ms, error "
                      f"{row['max_rel_error']:.1e}", flush=True)
    return {"precision": precision, "repeats": repeats, "rows": rows}


def report(data: dict) -> str:
    rows = data["rows"]
    lines = ["# The half-space FMM product against the exact one", "",
             "Command: `OMP_NUM_THREADS=1 python benchmarks/halfspace_fmm.py --out "
             "reports/carpets` (needs `pip install fmm3dpy`).", "",
             data.get("provenance", ""), "",
             f"FMM precision {data['precision']:g}; times are medians of {data['repeats']} "
             "calls, one thread each. Error: the largest component error over the largest "
             "exact component, and RMS over RMS.", "",
             "| carpet | N | nodes P | eps (l) | near radius (l) | near pairs per node | "
             "exact (ms) | fast (ms) | of which FMMs (ms) | exact / fast | max error | "
             "RMS error |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['side']}x{r['side']} | {r['N']} | {r['nodes']:,} | {r['eps']:g} | "
            f"{r['near_radius']:g} | {r['near_per_node']:.0f} | {r['exact_s'] * 1e3:.2f} | "
            f"{r['fast_s'] * 1e3:.1f} | {r['far_field_s'] * 1e3:.1f} | "
            f"{r['exact_s'] / r['fast_s']:.2f} | {r['max_rel_error']:.1e} | "
            f"{r['rms_rel_error']:.1e} |")
    lines += ["", "Growth over the carpets 4x4 .. 16x16 (time ~ P^k):", ""]
    for n_seg in SEGMENTS:
        for radius in NEAR_RADII:
            sel = [r for r in rows if r["N"] == n_seg and r["near_radius"] == radius
                   and r["side"] >= 4]
            p = [r["nodes"] for r in sel]
            lines.append(f"- N = {n_seg}, near radius {radius:g}: exact P^"
                         f"{slope(p, [r['exact_s'] for r in sel]):.2f}, fast P^"
                         f"{slope(p, [r['fast_s'] for r in sel]):.2f}")
    lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = report_parser(__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--precision", type=float, default=PRECISION)
    args = parser.parse_args()
    measured_report(args, "halfspace_fmm", "OMP_NUM_THREADS=1 python benchmarks/halfspace_fmm.py",
                    lambda: measure(args.repeats, args.precision), report,
                    omp_num_threads=os.environ.get("OMP_NUM_THREADS"))


if __name__ == "__main__":
    main()
