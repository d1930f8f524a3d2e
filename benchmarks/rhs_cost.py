"""Per-RHS cost on this CPU, and whether the mobility loops vectorize here (issue "speed",
per-CPU costs).

The same source runs at different speeds per CPU mostly through how wide LLVM vectorizes
the mobility loops for the host (numba compiles for the machine it runs on). For the
benchmark scenes (one filament and the pair at d = 0.7, N = 20, M_b = 3, at their start)
this measures, in one process: the compiled right-hand side, the mobility product alone and
the mobility matrix (median of 7 rounds of timed calls, with the spread; the RHS inside a
compiled loop, as the integrators call it, the mobility loops from Python), and reads the
machine code numba generated for the two mobility loops: how many packed square roots
(the regularized kernel's ``sqrt``) use 256-bit ``ymm`` or 512-bit ``zmm`` registers,
128-bit ``xmm`` ones, or are scalar. Appends one row per run to ``reports/rhs_cost.md``
(one row per CPU model), so the table collects the machines it was run on::

    OPENBLAS_NUM_THREADS=1 python benchmarks/rhs_cost.py --out reports/rhs_cost.md
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np
from benchhelpers import in_compiled_loop, per_call
from numba import njit

from stokesfil import problem
from stokesfil.kernels.mobility import _PRODUCTS, planar_mobility_matrix, planar_mobility_product
from stokesfil.model.scene import pair_scene, single_scene
from stokesfil.studies.engine.provenance import Provenance, cpu_model, cpu_target

HEADER = ("| CPU | numba target | commit | load | one filament RHS (us) | pair RHS (us) | "
          "pair mobility product (us) | pair mobility matrix (us) | product sqrt: ymm/zmm, "
          "xmm, scalar | matrix sqrt: ymm/zmm, xmm, scalar |")


def sqrt_widths(dispatcher, args) -> tuple[str, int, int]:
    """(wide, xmm, scalar): the count of packed 256/512-bit double square roots with the
    register kind they use (``2 ymm``: 4 wide, ``2 zmm``: 8 wide), and the counts of packed
    128-bit and scalar ones, in the machine code of ``dispatcher`` for ``args``, compiled
    afresh with its own options (numba does not keep the machine code of a version loaded
    from its disk cache)."""
    options = {k: v for k, v in dispatcher.targetoptions.items() if k != "cache"}
    fresh = njit(**options)(dispatcher.py_func)
    fresh(*args)
    asm = "\n".join(fresh.inspect_asm().values())
    packed = re.findall(r"\bv?sqrtpd\s+[^\n]*", asm)
    kinds = [reg for line in packed for reg in ("zmm", "ymm") if reg in line]
    wide = f"{len(kinds)} {'/'.join(sorted(set(kinds)))}".strip()
    return wide, len(packed) - len(kinds), len(re.findall(r"\bv?sqrtsd\b", asm))


def rhs_cost(scene) -> tuple[float, float]:
    system = scene.system()
    fns = problem.functions_of(system)
    work = fns.make_work(system)
    y, alpha = (np.ascontiguousarray(a, dtype=float) for a in scene.initial_state())
    return in_compiled_loop(system, work, alpha, y, np.empty_like(y))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="reports/rhs_cost.md")
    a = ap.parse_args()
    prov = Provenance.start("OPENBLAS_NUM_THREADS=1 python benchmarks/rhs_cost.py")
    single, single_spread = rhs_cost(single_scene(3.0))
    pair = pair_scene(separation=0.7, base_moment=3.0)
    pair_rhs, pair_spread = rhs_cost(pair)
    system = pair.system()
    y, _ = pair.initial_state()
    pos = np.ascontiguousarray(np.asarray(y, float).reshape(-1, 2))
    force = np.ones_like(pos)
    out = np.empty_like(pos)
    matrix = np.empty((pos.size, pos.size))
    group = pos.shape[0] // pair.n_filaments
    product_args = (system.kernel, system.coupling, pos, force, system.eps, group, out)
    matrix_args = (system.kernel, system.coupling, pos, system.eps, group, matrix)
    product, product_spread = per_call(planar_mobility_product, product_args)
    dense, dense_spread = per_call(planar_mobility_matrix, matrix_args)
    prov.finish()
    # planar_mobility_product dispatches by the coupling's type to a compiled loop: read
    # that loop's machine code
    widths_p = sqrt_widths(_PRODUCTS[type(system.coupling)], product_args)
    widths_m = sqrt_widths(planar_mobility_matrix, matrix_args)
    load = "/".join(f"{v:.2f}" for v in (prov.load_start or [])[:1] + (prov.load_end or [])[:1])
    commit = (prov.commit or "?")[:12] + (" (dirty)" if prov.dirty else "")
    row = (f"| {cpu_model()} | {cpu_target()} | `{commit}` | {load or '?'} | "
           f"{single * 1e6:.2f} (±{single_spread * 5e5:.2f}) | "
           f"{pair_rhs * 1e6:.2f} (±{pair_spread * 5e5:.2f}) | "
           f"{product * 1e6:.2f} (±{product_spread * 5e5:.2f}) | "
           f"{dense * 1e6:.2f} (±{dense_spread * 5e5:.2f}) | "
           f"{', '.join(map(str, widths_p))} | {', '.join(map(str, widths_m))} |")
    print(row)
    path = Path(a.out)
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(
            "# Per-RHS cost per CPU\n\n"
            "One row per run of `OPENBLAS_NUM_THREADS=1 python benchmarks/rhs_cost.py` "
            "(a new machine adds its row). Scenes at their start: one filament and the "
            "pair at d = 0.7, N = 20, M_b = 3, the wall on. Times: median of 7 rounds of "
            "timed calls in one process, ± half the spread (max - min). The sqrt columns "
            "count the double square roots in the machine code of the mobility loops: "
            "packed in 256/512-bit registers (vectorized 4 or 8 wide), packed in 128-bit "
            "ones (2 wide), scalar.\n\n" + HEADER + "\n" + "|---" * 10 + "|\n")
    with path.open("a") as f:
        f.write(row + "\n")
    print(f"appended to {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
