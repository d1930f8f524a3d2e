"""Compiled timing loops and per-call costs (``stokesfil bench``, ``benchmarks/``).

A compiled function is timed through a compiled loop of many calls, so numba's per-call
argument unboxing does not count; :func:`seconds_per_call` sizes the loop and takes the
minimum over repeats. :func:`component_costs` gives the cost of the pieces of a linearly
implicit step (RHS, Jacobian M J_f, LU of W, one solve) and :func:`time_split` turns a run's
work counts into an estimated split of its time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit

from ... import _numba_cache  # noqa: F401 - installs the cache locator before the njit below
from ...integrators.base import N_STATS, factor_iteration_matrix, make_method_work
from ...integrators.linalg import PIVOT_DTYPE, lu_factor, lu_solve
from ...integrators.native import native_step
from ...kernels.mobility import planar_mobility_product
from ...model.scene import Scene
from ...model.system import (
    filament_blocks,
    make_system_work,
    system_jacobian,
    system_rhs,
    system_rhs_and_block_jacobian,
)


@njit(cache=True)
def repeat_rhs(system, work, alpha, y, out, n_calls):
    """Call system_rhs n_calls times at the same state; returns out[0] (keeps the work)."""
    acc = 0.0
    for _ in range(n_calls):
        system_rhs(system, work, alpha, y, out)
        acc += out[0]
    return acc


@njit(cache=True)
def repeat_mobility_product(kernel, coupling, pos, force, eps, nodes_per_group, out, n_calls):
    """Call planar_mobility_product n_calls times; pos, force, out shape (P, 2)."""
    acc = 0.0
    for _ in range(n_calls):
        planar_mobility_product(kernel, coupling, pos, force, eps, nodes_per_group, out)
        acc += out[0, 0]
    return acc


@njit(cache=True)
def repeat_native_step(system, work, method_work, alpha, y, h, tols, y_out, stats, n_calls):
    """Take n_calls steps of size h from the same state y with a native method's step
    (the compiled dispatch of :mod:`stokesfil.integrators.native`); y is not modified."""
    acc = 0.0
    for _ in range(n_calls):
        acc += native_step(system, work, method_work, alpha, 0.0, y, h, tols, y_out, stats)
        acc += y_out[0]
    return acc


@njit(cache=True)
def repeat_jacobian(system, work, alpha, y, out, n_calls):
    """Call system_jacobian (M J_f, dense M included) n_calls times; out shape (n, n)."""
    acc = 0.0
    for _ in range(n_calls):
        system_jacobian(system, work, alpha, y, out)
        acc += out[0, 0]
    return acc


@njit(cache=True)
def repeat_lu(matrix, scratch, piv, n_calls):
    """Copy matrix into scratch and LU-factor it, n_calls times (copy cost included)."""
    acc = 0.0
    for _ in range(n_calls):
        scratch[:, :] = matrix
        lu_factor(scratch, piv)
        acc += scratch[0, 0]
    return acc


@njit(cache=True)
def repeat_block_jacobian(system, work, alpha, y, blocks, f_out, out, n_calls):
    """Call system_rhs_and_block_jacobian (the filament blocks of A and F) n_calls times."""
    acc = 0.0
    for _ in range(n_calls):
        system_rhs_and_block_jacobian(system, work, alpha, y, blocks, f_out, out)
        acc += out[0, 0]
    return acc


@njit(cache=True)
def repeat_iteration_matrix(method_work, gamma_h, stats, n_calls):
    """Form and factor W = I - gamma_h A by blocks (factor_iteration_matrix) n_calls times."""
    acc = 0.0
    for _ in range(n_calls):
        factor_iteration_matrix(method_work, gamma_h, stats)
        acc += method_work.jac[0, 0]
    return acc


@njit(cache=True)
def repeat_lu_solve(lu, piv, rhs, scratch, n_calls):
    """Solve with a factored matrix n_calls times (rhs copied into scratch each time)."""
    acc = 0.0
    for _ in range(n_calls):
        scratch[:] = rhs
        lu_solve(lu, piv, scratch)
        acc += scratch[0]
    return acc


def component_costs(scene: Scene, target_seconds: float = 0.05,
                    repeats: int = 7) -> dict[str, float]:
    """Seconds per call of the pieces of a step at the scene's initial state: RHS, Jacobian
    M J_f (with the dense M), LU of W = I - gamma h M J_f, and one LU solve; and, for the
    block-Jacobi Newton matrix of bdf (one block per filament), the blocks of A with F
    ("block_jacobian") and the LU of W's blocks, W formed ("block_lu_factor")."""
    system = scene.system()
    work = make_system_work(system)
    y, alpha = scene.initial_state()
    n = y.size
    out = np.empty(n)
    jac = np.empty((n, n))
    system_jacobian(system, work, alpha, y, jac)
    w = np.eye(n) - 1e-4 * jac
    scratch = w.copy()
    piv = np.zeros(n, dtype=PIVOT_DTYPE)
    lu_factor(scratch, piv)
    b = np.ones(n)
    vec = np.empty(n)
    blocks = filament_blocks(system)
    block_work = make_method_work(n, 1, True, blocks)
    block_work.amat[:] = jac
    stats = np.zeros(N_STATS, dtype=np.int64)
    return {
        "block_jacobian": seconds_per_call(
            lambda k: repeat_block_jacobian(system, work, alpha, y, blocks, out,
                                            np.empty((n, n)), k), target_seconds, repeats)[0],
        "block_lu_factor": seconds_per_call(
            lambda k: repeat_iteration_matrix(block_work, 1e-4, stats, k), target_seconds,
            repeats)[0],
        "rhs": seconds_per_call(lambda k: repeat_rhs(system, work, alpha, y, out, k),
                                target_seconds, repeats)[0],
        "jacobian": seconds_per_call(
            lambda k: repeat_jacobian(system, work, alpha, y, jac, k), target_seconds, repeats)[0],
        "lu_factor": seconds_per_call(
            lambda k: repeat_lu(w, np.empty_like(w), np.zeros(n, dtype=PIVOT_DTYPE), k),
            target_seconds, repeats)[0],
        "lu_solve": seconds_per_call(
            lambda k: repeat_lu_solve(scratch, piv, b, vec, k), target_seconds, repeats)[0],
    }


def time_split(record: dict[str, Any], costs: dict[str, float]) -> dict[str, float]:
    """Estimated seconds of a run spent in Jacobians + LU and in RHS evaluations, from its
    work counts and the per-call costs (a method whose W is factored by blocks on this scene,
    at the block costs when they were measured); the rest (solves, vector updates,
    error norms, event handling, Python) is the remainder of the measured wall time."""
    from ...integrators import registry

    st = record.get("stats") or {}
    method = registry.METHODS.get(record.get("integrator"))
    n_filaments = len(record.get("omega") or [])
    by_blocks = (hasattr(method, "factors_by_blocks") and method.factors_by_blocks(n_filaments)
                 and "block_lu_factor" in costs)
    jac_cost = costs["block_jacobian"] if by_blocks else costs["jacobian"]
    lu_cost = costs["block_lu_factor"] if by_blocks else costs["lu_factor"]
    jac = (st.get("jacobian_evals") or 0) * jac_cost
    lu = (st.get("lu_decompositions") or 0) * lu_cost
    rhs = (st.get("rhs_evals") or 0) * costs["rhs"]
    wall = record["wall_seconds"]
    return {"jacobian": jac, "lu": lu, "rhs": rhs, "rest": wall - jac - lu - rhs,
            "wall": wall}


def seconds_per_call(run: Callable[[int], Any], target_seconds: float = 0.2,
                     repeats: int = 3) -> tuple[float, int]:
    """Minimum over ``repeats`` of (time of run(n) / n), n chosen so one run takes about
    target_seconds. Returns (seconds per call, n)."""
    run(1)  # compile / warm caches
    n = 1
    while True:
        t0 = time.perf_counter()
        run(n)
        dt = time.perf_counter() - t0
        if dt >= 0.02 or n >= 1 << 24:
            break
        n *= 4
    n = max(1, int(n * target_seconds / max(dt, 1e-9)))
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(n)
        best = min(best, (time.perf_counter() - t0) / n)
    return best, n
