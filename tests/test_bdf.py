"""The native variable-order BDF (stokesfil/integrators/bdf.py): its difference algebra, the
order of each fixed-order formula, convergence with its controller, located events,
agreement with ros34pw2, the one-step contract (a step does not touch the committed
history), and work counts.

Order: a variable-step method at a fixed order k has global error ~ steps^-k; measured on
the soft filament (N = 6, K = 100, switch-free to t = 0.8) between rtol 1e-6 and 1e-8 when
this was written: slopes 1.00, 1.99, 2.94 for k = 1, 2, 3.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SOFT_OPTIONS, SWITCH_FREE_T

from stokesfil import observables as obs
from stokesfil import problem
from stokesfil.errors import ParameterError
from stokesfil.integrators import integrate
from stokesfil.integrators.bdf import BDF, rescale_differences
from stokesfil.model.scene import Filament, Scene, pair_scene, single_scene

SOFT = single_scene(**SOFT_OPTIONS)  # switch_free_reference (conftest.py) is its state


def _run(method: BDF, scene, t_end: float, rtol: float):
    return integrate(scene, method, t_end, rtol=rtol, max_steps=10**7)


def _differences(values: np.ndarray, k: int) -> np.ndarray:
    """Backward differences D_0..D_k of values[-1], values[-2], ... (rows)."""
    out = [values[-1]]
    cur = values.copy()
    for _ in range(k):
        cur = cur[1:] - cur[:-1]
        out.append(cur[-1])
    return np.array(out)


@pytest.mark.parametrize("order", [1, 2, 3, 5])
def test_rescaled_differences_are_those_of_the_interpolant_at_the_new_step(order):
    """A polynomial of degree `order` sampled at step h: its differences rescaled by r are
    its differences at step r h (exact for that degree), and r then 1/r is the identity."""
    rng = np.random.default_rng(order)
    coeffs = rng.normal(size=(order + 1, 3))
    h, r = 0.1, 0.37

    def poly(t):
        return np.array([sum(c[j] * t**j for j in range(order + 1)) for c in coeffs.T]).T

    at_h = _differences(poly(1.0 - h * np.arange(order, -1, -1)), order)
    at_rh = _differences(poly(1.0 - r * h * np.arange(order, -1, -1)), order)
    diff = np.zeros((order + 3, 3))
    diff[:order + 1] = at_h
    rescale_differences(diff, order, r)
    np.testing.assert_allclose(diff[:order + 1], at_rh, rtol=0, atol=1e-12)
    rescale_differences(diff, order, 1.0 / r)
    np.testing.assert_allclose(diff[:order + 1], at_h, rtol=0, atol=1e-12)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_fixed_order_formula_has_its_order(order, switch_free_reference):
    """Error ~ steps^-order for BDF capped at `order` with its controller (docstring).
    Newton runs to scipy's tolerance here (newton_fraction=0): with the default bound (1 %
    of the local error test) its error is part of the global error at order 3 (1.5e-6
    instead of 1.3e-7 at rtol 1e-6), which is a property of the solver, not the formula."""
    steps, errors = [], []
    for rtol in (1e-6, 1e-8):
        r = _run(BDF(order, newton_fraction=0.0), SOFT, SWITCH_FREE_T, rtol)
        assert r.event_t.size == 0
        steps.append(r.stats["steps"])
        errors.append(np.abs(r.y_end - switch_free_reference).max())
    slope = -np.log(errors[1] / errors[0]) / np.log(steps[1] / steps[0])
    assert abs(slope - order) < 0.2, (steps, errors)


def test_error_shrinks_with_tolerance(switch_free_reference):
    """Variable order: rtol 1e-4 -> 1e-6 -> 1e-8 gave errors 1.1e-4, 9.3e-7, 6.1e-9 when
    this was written; each 100x of rtol buys at least 50x, and every error is below
    2 rtol."""
    errors = []
    for rtol in (1e-4, 1e-6, 1e-8):
        r = integrate(SOFT, "bdf", SWITCH_FREE_T, rtol=rtol)
        errors.append(np.abs(r.y_end - switch_free_reference).max())
        assert errors[-1] < 2 * rtol, (rtol, errors[-1])
    assert errors[1] < errors[0] / 50 and errors[2] < errors[1] / 50, errors


def test_located_event_is_at_round_off():
    """The base angle at a located switch equals the target to round-off, as for the
    one-step methods (tests/test_integrators.py): the trial steps from y_prev reproduce
    the crossing step with the history from before it."""
    r = integrate(SOFT, "bdf", 1.0, dt=1e-3)
    assert r.event_t.size == 1
    i = np.flatnonzero(r.t == r.event_t[0])[0]
    theta = obs.base_angles(r)[i, 0]
    assert abs(theta - SOFT.filaments[0].theta_right) < 1e-12, theta


def test_switch_times_converge_to_the_reference():
    """Switch times over T = 3 (two switches) against rk4 at dt = 1e-4: within 1e-5 at
    rtol 1e-7 (the bound ros2 and ros34pw2 meet in tests/test_integrators.py), and 10x
    closer at rtol 1e-9 than at 1e-6."""
    ref = integrate(SOFT, "rk4", 3.0, dt=1e-4).event_t
    err = {}
    for rtol in (1e-6, 1e-7, 1e-9):
        r = integrate(SOFT, "bdf", 3.0, rtol=rtol)
        assert r.event_t.size == ref.size == 2
        err[rtol] = np.max(np.abs(r.event_t - ref))
    assert err[1e-7] < 1e-5, err
    assert err[1e-9] < err[1e-6] / 10, err


@pytest.mark.parametrize("scene, t_end, atol", [
    (single_scene(2.0), 2.0, 1e-4),
    (pair_scene(separation=0.7, base_moment=3.0), 1.0, 1e-4),
])
def test_agrees_with_ros34pw2(scene, t_end, atol):
    """Every switch of bdf at rtol 1e-7 within 1e-4 of ros34pw2 at rtol 1e-8 (measured when
    this was written: 1.3e-5 on one filament over 28 switches, 3.1e-6 on the pair at
    M_b = 3 over 76 switches in T = 1), same filaments in the same order."""
    ref = integrate(scene, "ros34pw2", t_end, rtol=1e-8)
    r = integrate(scene, "bdf", t_end, rtol=1e-7)
    assert r.event_t.size == ref.event_t.size > 5
    np.testing.assert_array_equal(r.event_filament, ref.event_filament)
    np.testing.assert_allclose(r.event_t, ref.event_t, rtol=0, atol=atol)


def test_step_leaves_the_committed_history_alone():
    """Two steps of the same size from the same state give the same state bit for bit,
    whatever was tried in between: the driver's trial steps for event location rely on it."""
    method = BDF()
    system = SOFT.system()
    y, alpha = SOFT.initial_state()
    y = np.array(y, dtype=float)
    work = problem.make_work(system)
    mw = method.make_workspace(y.size)
    tols = np.array([1e-6, 1e-6])
    stats = np.zeros(6, dtype=np.int64)
    y1 = np.empty_like(y)
    h = 1e-5
    from stokesfil.integrators.bdf import bdf_after_accept, bdf_step

    for _ in range(8):  # build some history (orders > 1)
        assert bdf_step(system, work, mw, alpha, 0.0, y, h, tols, y1, stats) <= 1.0
        h *= bdf_after_accept(mw, tols)
        y = y1.copy()
    first, second, other = np.empty_like(y), np.empty_like(y), np.empty_like(y)
    e1 = bdf_step(system, work, mw, alpha, 0.0, y, h, tols, first, stats)
    bdf_step(system, work, mw, alpha, 0.0, y, 0.3 * h, tols, other, stats)
    e2 = bdf_step(system, work, mw, alpha, 0.0, y, h, tols, second, stats)
    np.testing.assert_array_equal(first, second)
    assert e1 == e2
    assert not np.array_equal(first, other)
    # the event search's trial states: the step's interpolating polynomial, which runs
    # from the start state (tau = 0) to the step's result (tau = h)
    from stokesfil.integrators.bdf import dense_output

    ends = np.empty_like(y)
    dense_output(mw, h, ends)
    np.testing.assert_allclose(ends, second, rtol=0, atol=1e-14)
    dense_output(mw, 0.0, ends)
    np.testing.assert_allclose(ends, y, rtol=0, atol=1e-14)


def test_work_counts_paper_parameters():
    """Guards the Newton and Jacobian policy (counts, not timings): M_b = 1, T = 2,
    rtol = 1e-5 took 238 steps (13 rejected), 639 RHS, 64 Jacobians and 137 LUs when this
    was written (3 located switches, each a restart at order 1; the event search costs no
    RHS: its trials are the crossing step's interpolating polynomial)."""
    r = integrate(single_scene(1.0), "bdf", 2.0, rtol=1e-5)
    s = r.stats
    assert r.event_t.size == 3
    assert 150 < s["steps"] < 400
    attempts = s["steps"] + s["rejected_steps"]
    assert s["rejected_steps"] < 0.1 * s["steps"]
    assert s["rhs_evals"] < 5 * attempts
    assert s["jacobian_evals"] < 0.5 * attempts
    assert s["jacobian_evals"] <= s["lu_decompositions"] < attempts


def test_has_no_constant_step_mode():
    with pytest.raises(ParameterError, match="bdf"):
        integrate(SOFT, "bdf", 0.1, adaptive=False)


THREE = Scene(filaments=tuple(Filament(base_x=0.7 * k, base_moment=2.0) for k in range(3)))


@pytest.mark.parametrize("scene", [pair_scene(separation=0.7, base_moment=3.0), THREE],
                         ids=["pair", "three"])
def test_block_jacobian_is_the_dense_one_on_its_blocks(scene):
    """The filament blocks M_kk J_k that block-Jacobi BDF forms equal those of the dense
    M J_f to round-off, F(y) equals the RHS, and entries between filaments are untouched."""
    system = scene.system()
    y, alpha = scene.initial_state()
    y = np.asarray(y, dtype=float) + 0.01 * np.random.default_rng(1).standard_normal(y.size)
    n = y.size
    fns = problem.functions_of(system)
    work = problem.make_work(system)
    dense, f_dense = np.empty((n, n)), np.empty(n)
    fns.rhs_and_jacobian(system, work, alpha, y, f_dense, dense)
    blocks = problem.jacobian_blocks(system, n)
    assert blocks.tolist() == list(range(0, n + 1, 2 * system.n_segments))
    block, f_block = np.full((n, n), 7.0), np.empty(n)
    fns.rhs_and_block_jacobian(system, work, alpha, y, blocks, f_block, block)
    scale = np.abs(dense).max()
    inside = np.zeros((n, n), dtype=bool)
    for first, stop in zip(blocks[:-1], blocks[1:], strict=True):
        inside[first:stop, first:stop] = True
    np.testing.assert_allclose(block[inside], dense[inside], rtol=0, atol=1e-13 * scale)
    assert np.all(block[~inside] == 7.0)
    np.testing.assert_allclose(f_block, f_dense, rtol=0, atol=1e-13 * np.abs(f_dense).max())


def test_a_problem_without_blocks_is_one_block():
    from stokesfil.oscillator.model import OscillatorScene

    system = OscillatorScene().system()
    assert problem.jacobian_blocks(system, 4).tolist() == [0, 4]


def test_block_jacobi_is_exact_when_filaments_are_uncoupled():
    """Without hydrodynamic coupling A is block diagonal, so block and dense Newton take the
    same steps: same work counts and switch times to round-off (the root search's trial
    count may differ by a few: its stopping test sees round-off). The pair is one of
    resistive-force theory, whose filaments never interact (and whose compiled code the
    other slender tests share; an uncoupled Stokeslet pair would compile a loop of its own)."""
    scene = pair_scene(separation=0.7, base_moment=3.0, coupled=False, hydrodynamics="rft")
    block = _run(BDF(), scene, 0.5, 1e-6)
    dense = _run(BDF(jacobian="dense"), scene, 0.5, 1e-6)
    for key in ("steps", "rejected_steps", "rhs_evals", "jacobian_evals",
                "lu_decompositions"):
        assert block.stats[key] == dense.stats[key], key
    np.testing.assert_allclose(block.event_t, dense.event_t, rtol=0, atol=1e-12)


def test_block_jacobi_agrees_with_dense_newton_on_the_coupled_pair():
    """Coupled pair, M_b = 3, T = 1: the two iterations solve the same corrector, so every
    switch agrees to the tolerance's order (measured when this was written: 1.5e-6 at
    rtol 1e-7 over 76 switches; the bound is 1e-5), and block-Jacobi needs at most 10 %
    more RHS evaluations (measured: 8,786 against 8,761; +1 % on the T = 20 run at 1e-5)."""
    scene = pair_scene(separation=0.7, base_moment=3.0)
    block = _run(BDF(), scene, 1.0, 1e-7)
    dense = _run(BDF(jacobian="dense"), scene, 1.0, 1e-7)
    assert block.event_t.size == dense.event_t.size > 50
    np.testing.assert_array_equal(block.event_filament, dense.event_filament)
    np.testing.assert_allclose(block.event_t, dense.event_t, rtol=0, atol=1e-5)
    assert block.stats["rhs_evals"] < 1.1 * dense.stats["rhs_evals"]


def test_jacobian_kind_is_checked():
    with pytest.raises(ValueError, match="jacobian must be one of block, dense"):
        BDF(jacobian="sparse")


def test_event_log_and_samples_grow_inside_the_compiled_loop():
    """The compiled loop logs every switch and a sample at it into buffers that start at 256
    events: a pair at M_b = 3 flips ~75 times per T, so T = 4 grows them. Every logged flip
    is a sign change of that filament's alpha between consecutive samples, at the event's
    time, and stop_after_events stops at exactly that many."""
    scene = pair_scene(separation=0.7, base_moment=3.0)
    r = integrate(scene, "bdf", 4.0, rtol=1e-4)
    assert r.event_t.size > 256
    assert np.all(np.diff(r.event_t) >= 0.0)
    for k in (0, 1):
        mine = r.event_t[r.event_filament == k]
        flips = np.flatnonzero(np.diff(r.alpha[:, k]) != 0.0) + 1
        np.testing.assert_array_equal(r.t[flips], mine)
        np.testing.assert_array_equal(r.alpha[flips, k], r.event_alpha[r.event_filament == k])
    stopped = integrate(scene, "bdf", 4.0, rtol=1e-4, stop_after_events=300)
    assert stopped.event_t.size == 300
    np.testing.assert_array_equal(stopped.event_t, r.event_t[:300])
