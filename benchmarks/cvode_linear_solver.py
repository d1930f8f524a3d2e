"""CVODE's dense linear solver: SUNDIALS' own LU against its LAPACK one, by system size (the
choice of ``stokesfil.integrators.sundials.LAPACK_FROM``). cvode-compiled on four scenes at
one tolerance each, both solvers interleaved in 3 rounds (order alternating), median and
range of the wall time, the work counts of each::

    OPENBLAS_NUM_THREADS=1 python benchmarks/cvode_linear_solver.py
"""

from __future__ import annotations

import statistics
import time

from stokesfil.blas import limit_blas_threads
from stokesfil.integrators import integrate, sundials
from stokesfil.model.scene import pair_scene, row_scene, single_scene

#: name: (scene, rtol = atol, T)
CASES = {
    "single N20 (n=40)": (single_scene(2.0), 3.16e-6, 20.0),
    "pair Mb3 (n=80)": (pair_scene(0.7, 0.49, 3.0), 3.16e-5, 20.0),
    "single N60 (n=120)": (single_scene(2.0, n_segments=60), 3.16e-6, 5.0),
    "row8 N20 (n=320)": (row_scene(8, 0.7, 0.25, base_moment=2.0), 3.16e-5, 2.0),
}
SOLVERS = {"dense": 10**9, "lapack": 0}  # LAPACK_FROM that selects each
ROUNDS = 3


def timed(scene, rtol: float, t_end: float, solver: str) -> tuple[float, int, int, int]:
    """(wall s, steps, RHS evaluations, LU decompositions) of one cvode-compiled run."""
    sundials.LAPACK_FROM = SOLVERS[solver]
    t0 = time.perf_counter()
    run = integrate(scene, "cvode-compiled", t_end, rtol=rtol, atol=rtol)
    wall = time.perf_counter() - t0
    return wall, run.stats["steps"], run.stats["rhs_evals"], run.stats["lu_decompositions"]


def describe(runs: list[tuple[float, int, int, int]]) -> str:
    walls = [r[0] for r in runs]
    _, steps, rhs, lus = runs[0]
    return (f"{statistics.median(walls):.3f} s [{min(walls):.3f}-{max(walls):.3f}], "
            f"{steps} steps, {rhs} RHS, {lus} LU")


def main() -> None:
    limit_blas_threads(1)
    kept = sundials.LAPACK_FROM
    try:
        for name, (scene, rtol, t_end) in CASES.items():
            for solver in SOLVERS:  # compile and warm both
                timed(scene, rtol, 0.01, solver)
            runs: dict[str, list] = {solver: [] for solver in SOLVERS}
            for k in range(ROUNDS):
                for solver in (SOLVERS if k % 2 == 0 else reversed(SOLVERS)):
                    runs[solver].append(timed(scene, rtol, t_end, solver))
            ratios = [lap[0] / den[0] for lap, den in zip(runs["lapack"], runs["dense"],
                                                          strict=True)]
            median_ratio = (statistics.median(r[0] for r in runs["lapack"])
                            / statistics.median(r[0] for r in runs["dense"]))
            print(f"{name}, rtol {rtol}, T {t_end}: dense {describe(runs['dense'])} | lapack "
                  f"{describe(runs['lapack'])} | lapack / dense {median_ratio:.3f} (per "
                  f"round {', '.join(f'{r:.3f}' for r in ratios)})", flush=True)
    finally:
        sundials.LAPACK_FROM = kept


if __name__ == "__main__":
    main()
