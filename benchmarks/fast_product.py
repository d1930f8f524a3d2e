"""Would a fast mobility product pay for carpets? (issue 36, item 5: the measurement that
decides it)

The exact 3D product (``kernels.mobility.mobility_product_3d``: the regularized Stokeslet
with the wall images, every node on every node, one thread) against a *lower bound* on what
a fast product would cost: the FMM3D library's Stokes FMM (``fmm3dpy.stfmm3d``, one OpenMP
thread) of the singular free-space Stokeslet alone, on the same nodes and forces. A
half-space product built on it (Gimbutas, Greengard & Veerapaneni, J. Fluid Mech. 2015:
the wall's images as extra sources, a few Laplace or Stokes FMMs over twice the points) and
corrected for the regularization near each node (the blob differs from the singular kernel
within a few eps, and every node within that of the wall sees its own image) costs more
than this bound: at least the FMM of 2P points and the near-field correction.

Geometry: square carpets of side x side filaments, spacing d = 0.7, N segments each (P =
side^2 N nodes), every filament in the bent start shape of ``single_scene`` (M_b = 2),
forces drawn from a fixed seed; sizes beyond the scenes' 64-filament cap are built here
directly (the product does not care).

The two are timed interleaved: each round times every size's exact product and its FMM
once (about ``--seconds`` each) before the next round; reported are the medians over the
rounds with the spread (max - min), their ratio, the FMM's relative error against the
exact *singular* sum at the requested precision (checked on the smallest sizes, where the
direct singular sum is cheap), and the crossover: the smallest P at which the bound is
faster than the exact product.

    OMP_NUM_THREADS=1 python benchmarks/fast_product.py --out reports/carpets

writes fast_product.json and fast_product.md there (``--report-only`` rewrites the md).
Needs ``pip install fmm3dpy`` (not a dependency of the package).
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before fmm3dpy loads its OpenMP runtime

import numpy as np  # noqa: E402

try:
    import fmm3dpy
except ImportError:  # not a dependency of the package
    raise SystemExit("benchmarks/fast_product.py needs FMM3D's Python package: "
                     "pip install fmm3dpy") from None
from benchhelpers import measured_report, report_parser  # noqa: E402
from carpet_cost import slope  # noqa: E402  benchmarks/ (this script's directory)
from checkouts import median_spread  # noqa: E402

from stokesfil.kernels.mobility import AllPairs, Blakelet, mobility_product_3d  # noqa: E402
from stokesfil.model.scene import single_scene  # noqa: E402

SEPARATION = 0.7
SIDES = (2, 4, 8, 16, 24, 32)
SEGMENTS = (10, 20)
FMM_PRECISIONS = (1e-3, 1e-6)
#: sizes whose direct singular sum checks the FMM's error (P <= this)
ERROR_CHECK_NODES = 5000
#: the growth exponents are fitted over P >= this
FIT_FROM = 2560


def carpet_nodes(side: int, n_segments: int) -> tuple[np.ndarray, float]:
    """(P, 3) nodes of a side x side square carpet of start-shaped filaments, and eps."""
    scene = single_scene(2.0, n_segments=n_segments)
    y, _ = scene.initial_state()
    shape = np.asarray(y, float).reshape(-1, 2)  # nodes 1..N of one filament, (x, z)
    eps = float(scene.system().eps)
    blocks = []
    for j in range(side):
        for i in range(side):
            block = np.zeros((shape.shape[0], 3))
            block[:, 0] = shape[:, 0] + i * SEPARATION
            block[:, 1] = j * SEPARATION
            block[:, 2] = shape[:, 1]
            blocks.append(block)
    return np.ascontiguousarray(np.vstack(blocks)), eps


def exact_product(pos, force, eps, kernel, n_segments, out) -> None:
    mobility_product_3d(kernel, AllPairs(), pos, force, eps, n_segments, out)


def fmm_product(pos_t, force_t, precision):
    return fmm3dpy.stfmm3d(eps=precision, sources=pos_t, stoklet=force_t, ifppreg=1).pot


def timed(fn, seconds: float, once: float) -> float:
    calls = max(1, int(seconds / max(once, 1e-9)))
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls


def measure(rounds: int, seconds: float) -> dict:
    cases = []
    rng = np.random.default_rng(1)
    for n_seg in SEGMENTS:
        for side in SIDES:
            pos, eps = carpet_nodes(side, n_seg)
            force = np.ascontiguousarray(rng.standard_normal(pos.shape))
            case = {"side": side, "N": n_seg, "nodes": int(pos.shape[0]), "eps": eps,
                    "pos": pos, "force": force, "pos_t": np.asfortranarray(pos.T),
                    "force_t": np.asfortranarray(force.T), "out": np.empty_like(pos)}
            cases.append(case)
    for case in cases:  # compile once, and one untimed call of each to size the loops
        t0 = time.perf_counter()
        exact_product(case["pos"], case["force"], case["eps"], Blakelet(), case["N"],
                      case["out"])
        case["exact_once"] = time.perf_counter() - t0
        case["fmm_once"] = {}
        for p in FMM_PRECISIONS:
            t0 = time.perf_counter()
            fmm_product(case["pos_t"], case["force_t"], p)
            case["fmm_once"][p] = time.perf_counter() - t0
        case["exact_times"], case["fmm_times"] = [], {p: [] for p in FMM_PRECISIONS}
        print(f"  warmed {case['side']}x{case['side']} N={case['N']} P={case['nodes']}: "
              f"exact {case['exact_once'] * 1e3:.2f} ms", flush=True)
    for r in range(rounds):
        for case in cases:
            case["exact_times"].append(timed(
                lambda c=case: exact_product(c["pos"], c["force"], c["eps"], Blakelet(),
                                             c["N"], c["out"]), seconds, case["exact_once"]))
            for p in FMM_PRECISIONS:
                case["fmm_times"][p].append(timed(
                    lambda c=case, p=p: fmm_product(c["pos_t"], c["force_t"], p), seconds,
                    case["fmm_once"][p]))
        print(f"  round {r + 1}/{rounds} done", flush=True)
    rows = []
    for case in cases:
        row = {"side": case["side"], "N": case["N"], "nodes": case["nodes"],
               "filaments": case["side"] ** 2}
        row["exact_s"] = dict(zip(("median", "spread"), median_spread(case["exact_times"]),
                                  strict=True))
        for p in FMM_PRECISIONS:
            med, spr = median_spread(case["fmm_times"][p])
            row[f"fmm_{p:g}_s"] = {"median": med, "spread": spr}
            row[f"exact_over_fmm_{p:g}"] = row["exact_s"]["median"] / med
        if case["nodes"] <= ERROR_CHECK_NODES:
            # the FMM's own error: against FMM3D's direct sum of the same singular kernel
            direct = fmm3dpy.st3ddir(eps=1e-15, sources=case["pos_t"],
                                     stoklet=case["force_t"], targets=case["pos_t"],
                                     ifppregtarg=1).pottarg
            for p in FMM_PRECISIONS:
                pot = fmm_product(case["pos_t"], case["force_t"], p)
                row[f"fmm_{p:g}_error"] = float(np.linalg.norm(pot - direct)
                                                / np.linalg.norm(direct))
        rows.append(row)
    return {"rows": rows, "rounds": rounds, "seconds_per_timing": seconds}


def crossover(rows: list[dict], key: str, n_seg: int) -> int | None:
    for row in sorted((r for r in rows if r["N"] == n_seg), key=lambda r: r["nodes"]):
        if row[key] > 1.0:
            return row["nodes"]
    return None


def report(data: dict) -> str:
    rows = data["rows"]
    lines = [
        "# Would a fast mobility product pay for carpets? (issue 36, item 5)",
        "",
        f"{data['provenance']}",
        "",
        "`OMP_NUM_THREADS=1 python benchmarks/fast_product.py --out reports/carpets` "
        f"({data['rounds']} interleaved rounds of about {data['seconds_per_timing']} s per "
        "timing; median and spread = max - min). Exact: the package's 3D product with the "
        "wall images (every node on every node, one thread). Bound: FMM3D's Stokes FMM of "
        "the singular free-space Stokeslet alone on the same nodes (one thread), which a "
        "half-space fast product (images, regularization corrected near each node) can "
        "only exceed.",
        "",
        "| carpet | N | nodes P | exact product ms | FMM bound 1e-3 ms | FMM bound 1e-6 ms "
        "| exact / bound (1e-3) | exact / bound (1e-6) | FMM error 1e-3 / 1e-6 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        err = (f"{r['fmm_0.001_error']:.1e} / {r['fmm_1e-06_error']:.1e}"
               if "fmm_0.001_error" in r else "-")
        cells = [f"{r['side']}x{r['side']}", str(r["N"]), f"{r['nodes']:,}"]
        for key in ("exact_s", "fmm_0.001_s", "fmm_1e-06_s"):
            cells.append(f"{r[key]['median'] * 1e3:.3g} (±{r[key]['spread'] * 1e3 / 2:.2g})")
        cells += [f"{r['exact_over_fmm_0.001']:.2f}", f"{r['exact_over_fmm_1e-06']:.2f}", err]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", f"Growth in P (least-squares slope of log time on log P over P >= {FIT_FROM:,}, "
              "where the FMM has left its direct-sum regime; both N):"]
    for key, label in (("exact_s", "exact product"), ("fmm_0.001_s", "FMM bound, 1e-3"),
                       ("fmm_1e-06_s", "FMM bound, 1e-6")):
        pts = [(r["nodes"], r[key]["median"]) for r in rows if r["nodes"] >= FIT_FROM]
        lines.append(f"- {label}: P^{slope(*zip(*pts, strict=True)):.2f}")
    lines += ["", "Crossover (smallest P where the bound beats the exact product):"]
    for n_seg in SEGMENTS:
        for p in FMM_PRECISIONS:
            c = crossover(rows, f"exact_over_fmm_{p:g}", n_seg)
            where = "none up to the largest size" if c is None else f"P = {c:,}"
            lines.append(f"- N = {n_seg}, FMM precision {p:g}: {where}")
    lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = report_parser(__doc__)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=0.2)
    args = parser.parse_args()
    measured_report(args, "fast_product", "OMP_NUM_THREADS=1 python benchmarks/fast_product.py",
                    lambda: measure(args.rounds, args.seconds), report,
                    omp_num_threads=os.environ.get("OMP_NUM_THREADS"))


if __name__ == "__main__":
    main()
