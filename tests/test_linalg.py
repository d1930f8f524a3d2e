"""The LU factorization and solve of stokesfil.integrators.linalg against numpy.linalg.

Matrices of the kind the Rosenbrock-W methods factor, W = I - gamma h M J_f, from real
scenes (one filament, the pair, three filaments: n = 40, 80, 120) at step sizes from
well conditioned (gamma h = 1e-6) to ill conditioned (gamma h = 1, cond ~ 1e8), plus a
random symmetric positive definite matrix with prescribed condition numbers up to 1e12.
A solve must agree with numpy.linalg.solve to the round-off a backward-stable solve can
promise, |dx| / |x| <= C n eps cond(W); and a NaN or Inf anywhere in W must be reported.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from stokesfil.integrators import integrate
from stokesfil.integrators.linalg import PIVOT_DTYPE, lu_factor, lu_solve, solve
from stokesfil.model.scene import Filament, Scene, pair_scene, single_scene
from stokesfil.model.system import make_system_work, system_jacobian

EPS = np.finfo(float).eps
#: slack on n eps cond (numpy's own solve carries the same error, so the difference is
#: bounded by the sum of both)
SLACK = 4.0


def _w_matrix(scene, gamma_h: float) -> np.ndarray:
    system = scene.system()
    work = make_system_work(system)
    y, alpha = scene.initial_state()
    jac = np.empty((y.size, y.size))
    system_jacobian(system, work, alpha, y, jac)
    return np.eye(y.size) - gamma_h * jac


SCENES = {
    40: single_scene(base_moment=2.0),
    80: pair_scene(separation=0.7, base_moment=2.0),
    120: Scene(filaments=tuple(Filament(base_x=0.7 * k) for k in range(3))),
}


def _check_solve(w: np.ndarray, rng: np.random.Generator) -> float:
    """Relative difference between our solve and numpy's for 3 random right-hand sides;
    asserts it is within SLACK n eps cond(W)."""
    n = w.shape[0]
    lu = w.copy()
    piv = np.zeros(n, dtype=PIVOT_DTYPE)
    assert lu_factor(lu, piv)
    cond = np.linalg.cond(w)
    worst = 0.0
    for _ in range(3):
        b = rng.standard_normal(n)
        x = b.copy()
        lu_solve(lu, piv, x)
        ref = np.linalg.solve(w, b)
        rel = np.linalg.norm(x - ref) / np.linalg.norm(ref)
        worst = max(worst, rel)
        assert rel <= SLACK * n * EPS * cond, (n, cond, rel)
        # and the residual is at round-off of |W| |x| (backward stability)
        resid = np.linalg.norm(w @ x - b) / (np.linalg.norm(w, 2) * np.linalg.norm(x))
        assert resid <= SLACK * n * EPS, (n, cond, resid)
    return worst


@pytest.mark.parametrize("n", sorted(SCENES))
@pytest.mark.parametrize("gamma_h", [1e-6, 1e-4, 1e-2, 1.0])
def test_solve_matches_numpy_on_w_matrices(n, gamma_h):
    w = _w_matrix(SCENES[n], gamma_h)
    assert w.shape == (n, n)
    _check_solve(w, np.random.default_rng(n))


@pytest.mark.parametrize("cond", [1e2, 1e6, 1e10, 1e12])
def test_solve_matches_numpy_on_spd_matrices_of_given_condition(cond):
    # a mobility is symmetric positive definite; its condition grows as eps / ds shrinks
    rng = np.random.default_rng(int(np.log10(cond)))
    n = 80
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    spd = (q * np.geomspace(1.0, 1.0 / cond, n)) @ q.T
    spd = 0.5 * (spd + spd.T)
    _check_solve(spd, rng)


def test_pivoting_is_needed_and_done():
    # a zero leading entry: LU without row interchanges fails here
    w = np.array([[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]])
    b = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(solve(w, b), np.linalg.solve(w, b), rtol=1e-14, atol=1e-15)


def test_singular_matrix_is_reported():
    w = np.array([[1.0, 2.0], [2.0, 4.0]])
    piv = np.zeros(2, dtype=PIVOT_DTYPE)
    assert not lu_factor(w.copy(), piv)
    with pytest.raises(ValueError, match="singular"):
        solve(w, np.ones(2))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("where", [(0, 0), (0, 79), (79, 0), (40, 41), (79, 79)])
def test_nan_or_inf_in_the_matrix_is_reported_not_swallowed(bad, where):
    w = _w_matrix(SCENES[80], 1e-4)
    w[where] = bad
    piv = np.zeros(80, dtype=PIVOT_DTYPE)
    assert not lu_factor(w, piv), f"{bad} at {where} went through the factorization"


def test_rosenbrock_step_reports_a_nan_state_as_a_failed_step():
    # the step with a NaN in y must not return a finite error norm (the driver rejects it)
    from stokesfil.integrators.base import N_STATS
    from stokesfil.integrators.registry import get
    from stokesfil.problem import make_work

    scene = pair_scene(separation=0.7, base_moment=2.0)
    system = scene.system()
    y, alpha = scene.initial_state()
    y = y.copy()
    y[5] = np.nan
    method = get("ros34pw2")
    mw = method.make_workspace(y.size)
    y_out = np.empty_like(y)
    stats = np.zeros(N_STATS, dtype=np.int64)
    err = method.step(system, make_work(system), mw, alpha, 0.0, y, 1e-4,
                      np.array([1e-6, 1e-6]), y_out, stats)
    assert not np.isfinite(err)


def _block_work(amat: np.ndarray, blocks: list[int]):
    from stokesfil.integrators.base import make_method_work

    mw = make_method_work(amat.shape[0], 1, True, np.array(blocks))
    mw.amat[:] = amat
    return mw


@pytest.mark.parametrize("gamma_h", [1e-4, 1.0])
def test_block_factor_and_solve_match_numpy_block_by_block(gamma_h):
    """BDF's block-Jacobi matrix: each filament's diagonal block of W = I - gamma_h A (three
    filaments, n = 120, blocks of 40) factored and solved to the round-off of numpy's solve of
    that block alone; the blocks between filaments are never read."""
    from stokesfil.integrators.base import factor_iteration_matrix, solve_iteration_matrix

    amat = (np.eye(120) - _w_matrix(SCENES[120], gamma_h)) / gamma_h  # A itself
    blocks = [0, 40, 80, 120]
    inside = np.zeros((120, 120), dtype=bool)
    for first, stop in zip(blocks[:-1], blocks[1:], strict=True):
        inside[first:stop, first:stop] = True
    noisy = amat.copy()
    noisy[~inside] = np.nan  # a block solve that read them would be NaN
    mw = _block_work(noisy, blocks)
    stats = np.zeros(6, dtype=np.int64)
    assert factor_iteration_matrix(mw, gamma_h, stats)
    assert stats[4] == 1  # one LU of W, whatever its blocks
    rng = np.random.default_rng(7)
    b = rng.standard_normal(120)
    x = b.copy()
    solve_iteration_matrix(mw, x)
    for first, stop in zip(blocks[:-1], blocks[1:], strict=True):
        block = np.eye(40) - gamma_h * amat[first:stop, first:stop]
        cond = np.linalg.cond(block)
        ref = np.linalg.solve(block, b[first:stop])
        rel = np.linalg.norm(x[first:stop] - ref) / np.linalg.norm(ref)
        assert rel <= SLACK * 40 * EPS * cond, (first, cond, rel)


def test_block_of_given_condition_matches_numpy():
    """An SPD block W_bb of condition 1e10, second of three blocks of different sizes."""
    from stokesfil.integrators.base import factor_iteration_matrix, solve_iteration_matrix

    rng = np.random.default_rng(10)
    m = 30
    q, _ = np.linalg.qr(rng.standard_normal((m, m)))
    spd = (q * np.geomspace(1.0, 1e-10, m)) @ q.T
    spd = 0.5 * (spd + spd.T)
    blocks = [0, 20, 20 + m, 70]
    amat = rng.standard_normal((70, 70))
    amat[20:50, 20:50] = np.eye(m) - spd  # gamma_h = 1: W_bb = spd
    mw = _block_work(amat, blocks)
    assert factor_iteration_matrix(mw, 1.0, np.zeros(6, dtype=np.int64))
    b = rng.standard_normal(70)
    x = b.copy()
    solve_iteration_matrix(mw, x)
    ref = np.linalg.solve(spd, b[20:50])
    rel = np.linalg.norm(x[20:50] - ref) / np.linalg.norm(ref)
    assert rel <= SLACK * m * EPS * 1e10, rel
    for first, stop in ((0, 20), (50, 70)):
        w = np.eye(stop - first) - amat[first:stop, first:stop]
        np.testing.assert_allclose(x[first:stop], np.linalg.solve(w, b[first:stop]),
                                   rtol=1e-10, atol=1e-12)


def test_nan_in_a_block_is_reported():
    from stokesfil.integrators.base import factor_iteration_matrix

    amat = (np.eye(120) - _w_matrix(SCENES[120], 1e-4)) / 1e-4
    amat[10, 50] = np.nan  # between blocks: never read
    mw = _block_work(amat, [0, 40, 80, 120])
    assert factor_iteration_matrix(mw, 1e-4, np.zeros(6, dtype=np.int64))
    amat[45, 50] = np.nan  # inside the second block
    mw = _block_work(amat, [0, 40, 80, 120])
    assert not factor_iteration_matrix(mw, 1e-4, np.zeros(6, dtype=np.int64))


def test_the_lu_and_an_implicit_run_work_without_the_compiler():
    """With NUMBA_DISABLE_JIT (the mode for stepping through the code in a debugger) the LU
    goes through scipy's dgetrf, as numba's LAPACK binding is callable from compiled code
    only: it solves as numpy does, and a bdf run of one filament ends where the compiled one
    does (to 1e-8 of the filament length; the orders of operations differ)."""
    child = (
        "import json, numpy as np\n"
        "from stokesfil.integrators.linalg import solve\n"
        "from stokesfil.integrators import integrate\n"
        "from stokesfil.model.scene import single_scene\n"
        "rng = np.random.default_rng(3)\n"
        "m = rng.standard_normal((7, 7)) + 7 * np.eye(7); b = rng.standard_normal(7)\n"
        "r = integrate(single_scene(base_moment=2.0), 'bdf', 0.002, rtol=1e-6)\n"
        "print(json.dumps({'lu': float(abs(solve(m, b) - np.linalg.solve(m, b)).max()),\n"
        "                  'y': r.y[-1].tolist(), 'steps': r.stats['steps']}))\n")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    proc = subprocess.run([sys.executable, "-c", child], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["lu"] < 1e-12
    compiled = integrate(single_scene(base_moment=2.0), "bdf", 0.002, rtol=1e-6)
    assert out["steps"] > 5
    assert np.abs(np.array(out["y"]) - compiled.y[-1]).max() < 1e-8


def test_a_compiled_run_needs_scipys_lapack_modules_only_not_scipy_linalg():
    """The compiled LU reaches LAPACK through scipy's ``cython_lapack`` module, loaded by
    itself (:func:`stokesfil.blas.load_cython_linalg`): a bdf run in a fresh
    process leaves the package ``scipy.linalg`` (0.18 s of start-up) unimported, and solves
    as numpy does."""
    child = (
        "import json, sys, numpy as np\n"
        "from stokesfil.integrators import integrate\n"
        "from stokesfil.integrators.linalg import solve\n"
        "from stokesfil.model.scene import single_scene\n"
        "r = integrate(single_scene(base_moment=2.0), 'bdf', 0.002, rtol=1e-6)\n"
        "rng = np.random.default_rng(3)\n"
        "m = rng.standard_normal((7, 7)) + 7 * np.eye(7); b = rng.standard_normal(7)\n"
        "err = float(abs(solve(m, b) - np.linalg.solve(m, b)).max())\n"
        "print(json.dumps({'lu': err, 'steps': r.stats['steps'],\n"
        "                  'modules': sorted(k for k in sys.modules\n"
        "                                    if k.startswith('scipy.linalg'))}))\n")
    proc = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["modules"] == ["scipy.linalg.cython_blas", "scipy.linalg.cython_lapack"]
    assert out["lu"] < 1e-12 and out["steps"] > 5
