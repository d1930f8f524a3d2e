"""The half-space FMM product (stokesfil.kernels.halfspace_fmm) against the exact kernels.

The default run checks the formulas uncompiled (NUMBA_DISABLE_JIT, in a child process:
about two seconds, where compiling the module costs several): the singular half-space
velocity is the regularized Blakelet's limit and vanishes on the wall, the near-pair list is
the brute-force one, and, where FMM3D is installed, the whole product with a near radius
that covers every pair is the exact product to round-off. The slow test runs it compiled on
a carpet and checks the error the report states.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

CHECKS = """
import importlib.util, json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from stokesfil.kernels import halfspace_fmm as H
from stokesfil.kernels.blakelet import regularized_blakelet
rng = np.random.default_rng(4)
x = rng.uniform([-2, -2, 0.05], [2, 2, 1.5], (60, 3))
y = rng.uniform([-2, -2, 0.05], [2, 2, 1.5], (60, 3))
f = rng.standard_normal((60, 3))
out = np.empty(3)
limit = 0.0
scale = 0.0
for k in range(60):
    H.singular_halfspace_velocity(x[k], y[k], f[k], True, out)
    exact = regularized_blakelet(x[k], y[k], 1e-7) @ f[k]
    limit = max(limit, np.abs(out - exact).max())
    scale = max(scale, np.abs(exact).max())
wall = 0.0
for k in range(60):
    on_wall = x[k].copy(); on_wall[2] = 0.0
    H.singular_halfspace_velocity(on_wall, y[k], f[k], True, out)
    wall = max(wall, np.abs(out).max())
pos = rng.uniform([0, 0, 0.05], [1.5, 1.0, 1.0], (40, 3))
starts, neighbours = H.near_pairs(pos, 0.4)
brute = [sorted(int(j) for j in np.flatnonzero(((pos - pos[i]) ** 2).sum(1) < 0.16))
         for i in range(40)]
listed = [list(map(int, neighbours[starts[i]:starts[i + 1]])) for i in range(40)]
result = {"limit": limit / scale, "wall": wall, "pairs_equal": listed == brute}
if importlib.util.find_spec("fmm3dpy") is not None:
    from stokesfil.kernels.mobility import AllPairs, Blakelet, mobility_product_3d
    force = rng.standard_normal(pos.shape)
    exact = np.empty_like(pos)
    mobility_product_3d(Blakelet(), AllPairs(), pos, force, 0.1, 10, exact)
    fast = H.fast_mobility_product_3d(pos, force, 0.1, 3.0, 1e-12)
    result["all_near"] = float(np.abs(fast - exact).max() / np.abs(exact).max())
print(json.dumps(result))
"""


def test_the_singular_kernel_and_the_near_pairs_and_a_product_with_every_pair_near():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", CHECKS, str(Path(__file__).parent)],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["limit"] < 1e-9  # eps = 1e-7: the regularization is below round-off
    assert result["wall"] < 1e-15  # no slip, exactly
    assert result["pairs_equal"]
    if "all_near" in result:  # FMM3D installed: the far field is then taken off entirely
        assert result["all_near"] < 1e-11


@pytest.mark.slow
def test_the_fast_product_of_an_8x8_carpet_is_within_its_stated_error():
    """8x8 carpet at N = 10 (eps = 0.1): near radius 2 l gives a largest component error of
    2.3e-4 of the largest velocity (reports/carpets/halfspace_fmm.md), radius 1 l 1.5e-3;
    the bounds here are twice those."""
    pytest.importorskip("fmm3dpy")
    sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
    from fast_product import carpet_nodes

    from stokesfil.kernels.halfspace_fmm import fast_mobility_product_3d
    from stokesfil.kernels.mobility import AllPairs, Blakelet, mobility_product_3d

    pos, eps = carpet_nodes(8, 10)
    force = np.random.default_rng(1).standard_normal(pos.shape)
    exact = np.empty_like(pos)
    mobility_product_3d(Blakelet(), AllPairs(), pos, force, eps, 10, exact)
    for radius, bound in ((2.0, 5e-4), (1.0, 3e-3)):
        fast = fast_mobility_product_3d(pos, force, eps, radius, 1e-6)
        assert np.abs(fast - exact).max() / np.abs(exact).max() < bound
