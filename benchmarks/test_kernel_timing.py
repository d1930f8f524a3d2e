"""Mobility product M(pos) f for P planar nodes (the dense O(P^2) core of every RHS)."""

from __future__ import annotations

import numpy as np
import pytest
from benchhelpers import CALLS, record_per_call

from stokesfil.kernels.mobility import AllPairs, Blakelet, mobility_matrix
from stokesfil.studies.bench.timing import repeat_mobility_product


@pytest.mark.benchmark(group="kernel: planar mobility product")
@pytest.mark.parametrize("nodes", [20, 40])
def test_planar_mobility_product(benchmark, nodes):
    rng = np.random.default_rng(7)
    ds = 1.0 / 20
    # one filament of P nodes: a gently curved line above the wall, spacing ds
    s = ds * np.arange(1, nodes + 1)
    pos = np.column_stack([0.1 * np.sin(s), s])
    force = rng.standard_normal((nodes, 2))
    out = np.empty_like(pos)
    args = (Blakelet(), AllPairs(), pos, force, ds, nodes, out)
    benchmark(repeat_mobility_product, *args, CALLS)
    # correctness next to the time: the product equals the dense matrix times f
    dense = mobility_matrix(pos, ds, wall=True, nodes_per_group=nodes)
    err = float(np.max(np.abs(dense @ force.ravel() - out.ravel())))
    benchmark.extra_info.update(nodes=nodes, pair_kernel_calls=nodes * (nodes + 1) // 2,
                                error_vs_dense_matrix=err)
    record_per_call(benchmark, CALLS)
    assert err < 1e-12 * max(1.0, float(np.max(np.abs(out))))
