"""CVODE's dense linear solver: SUNDIALS' own LU against its LAPACK one, by system size (the
choice of ``stokesfil.integrators.sundials.LAPACK_FROM``). cvode-compiled on four scenes at
one tolerance each, both solvers interleaved in 3 rounds (order alternating), median and
range of the wall time, work counts of each::

    OPENBLAS_NUM_THREADS=1 python benchmarks/cvode_linear_solver.py
"""

import statistics
import time

from stokesfil.blas import limit_blas_threads
from stokesfil.integrators import integrate, sundials
from stokesfil.model.scene import pair_scene, row_scene, single_scene

limit_blas_threads(1)
cases = {
  "single N20 (n=40)": (single_scene(2.0), 3.16e-6, 20.0),
  "pair Mb3 (n=80)": (pair_scene(0.7, 0.49, 3.0), 3.16e-5, 20.0),
  "single N60 (n=120)": (single_scene(2.0, n_segments=60), 3.16e-6, 5.0),
  "row8 N20 (n=320)": (row_scene(8, 0.7, 0.25, base_moment=2.0), 3.16e-5, 2.0),
}
rows = {}
for name, (scene, rtol, T) in cases.items():
    res = {}
    for variant in ("dense", "lapack"):
        sundials.LAPACK_FROM = 10**9 if variant == "dense" else 0
        integrate(scene, "cvode-compiled", 0.01, rtol=rtol, atol=rtol)  # warm
    for rnd in range(3):
        for variant in ("dense", "lapack") if rnd % 2 == 0 else ("lapack", "dense"):
            sundials.LAPACK_FROM = 10**9 if variant == "dense" else 0
            t = time.perf_counter()
            r = integrate(scene, "cvode-compiled", T, rtol=rtol, atol=rtol)
            res.setdefault(variant, []).append((time.perf_counter() - t, r.stats["steps"], r.stats["rhs_evals"], r.stats["lu_decompositions"]))
    d, l = res["dense"], res["lapack"]
    md, ml = statistics.median(x[0] for x in d), statistics.median(x[0] for x in l)
    ratios = [a[0] / b[0] for a, b in zip(l, d)]
    print(f"{name}: rtol {rtol} T {T}: dense {md:.3f} s [{min(x[0] for x in d):.3f}-{max(x[0] for x in d):.3f}] steps {d[0][1]} rhs {d[0][2]} LU {d[0][3]} | lapack {ml:.3f} s [{min(x[0] for x in l):.3f}-{max(x[0] for x in l):.3f}] steps {l[0][1]} rhs {l[0][2]} LU {l[0][3]} | lapack/dense median {ml/md:.3f}, per round {[round(x,3) for x in ratios]}", flush=True)
