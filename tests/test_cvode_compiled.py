"""Compiled CVODE (``cvode-compiled``) and the compiled entry points of a problem.

The compiled peer runs the same CVODE with the same options and event rule as the ``cvode``
peer (scikit-sundae, Python callbacks): on the same scene both must make the same RHS and
Jacobian calls, find the same switches and end in the same state (measured: identical to
1e-13 on one filament to T = 0.3 at rtol 1e-6, 731 steps, 1,089 RHS and 28 Jacobians each:
the compiled loop passes CVODE the next sample time as tout after every (re)init, which is
what sets the first-step estimate of the peer's normal-mode solve over its output times).
The tolerance on the state, 1e-10, leaves room for a different order of floating-point
operations in the compiled RHS; a different step sequence would differ by ~rtol.

A new scene compiles its entry points in 30-90 s, so the default run has one compiled scene
(one filament, shared by the tests below through the per-process cache); the pair and the
Adams variant are slow tests.
"""

from __future__ import annotations

import numpy as np
import pytest
from clihelpers import CountedCalls

import stokesfil as sf
from stokesfil import problem
from stokesfil.errors import ParameterError
from stokesfil.integrators import cvode_compiled, integrate, sundials
from stokesfil.integrators.compiled_abi import compiled_problem_for
from stokesfil.integrators.registry import CVODE_ADAMS_COMPILED, names
from stokesfil.model.scene import pair_scene, single_scene

pytest.importorskip("sksundae")
if not sundials.available():
    pytest.skip("scikit-sundae without its SUNDIALS libraries", allow_module_level=True)

STATE_TOL = 1e-10
# one worker compiles the one filament's entry points once and runs every test here
pytestmark = pytest.mark.xdist_group("compiled-one-filament")


@pytest.fixture(scope="module")
def scene():
    return single_scene(2.0)


def _assert_same_run(compiled, peer, tol: float = STATE_TOL) -> None:
    # same algorithm and options: the same work (measured identical); the 1 % leaves room
    # for a step sequence that round-off of a differently compiled RHS moves
    for key in ("steps", "rejected_steps", "rhs_evals", "jacobian_evals"):
        assert compiled.stats[key] == pytest.approx(peer.stats[key], rel=0.01, abs=2), key
    np.testing.assert_array_equal(compiled.event_filament, peer.event_filament)
    np.testing.assert_allclose(compiled.event_t, peer.event_t, rtol=0, atol=tol)
    np.testing.assert_allclose(compiled.y_end, peer.y_end, rtol=0, atol=tol)
    assert compiled.t.size == peer.t.size
    np.testing.assert_allclose(compiled.y, peer.y, rtol=0, atol=tol)


def test_ode_problem_hands_out_the_kept_entry_points(scene):
    """sf.ode(scene).compiled() is the per-process compiled problem of the scene's system:
    its RHS entry point gives the Python callable's dy/dt."""
    ode_problem = sf.ode(scene)
    compiled = ode_problem.compiled()
    assert compiled is compiled_problem_for(ode_problem.system, ode_problem.n,
                                            ode_problem.n_switches)
    y = ode_problem.y0 + 1e-3 * np.cos(np.arange(ode_problem.n))
    out = np.empty(ode_problem.n)
    rhs = compiled.as_ctypes()[0]
    assert rhs(0.0, y.ctypes.data, ode_problem.alpha0.ctypes.data, out.ctypes.data) == 0
    np.testing.assert_allclose(out, ode_problem.rhs(0.0, y, ode_problem.alpha0),
                               rtol=1e-12, atol=1e-12)


def test_a_second_run_of_a_scene_reuses_its_cvode_callbacks_and_repeats_the_run(scene):
    """The CVODE-signature callbacks are compiled once per compiled problem and kept with
    it (compiling them at every run cost 60-70 ms a run); a second run takes the same
    steps to the same state."""
    first = integrate(scene, "cvode-compiled", 0.05, rtol=1e-5, atol=1e-5)
    callbacks = sf.ode(scene).compiled().adapters["cvode"]
    second = integrate(scene, "cvode-compiled", 0.05, rtol=1e-5, atol=1e-5)
    assert sf.ode(scene).compiled().adapters["cvode"] is callbacks
    assert second.stats == first.stats
    np.testing.assert_array_equal(second.y_end, first.y_end)


def test_listed_and_adams_not_offered():
    assert "cvode-compiled" in names()
    assert CVODE_ADAMS_COMPILED.info.name not in names()


def test_same_work_and_answer_as_the_python_callback_peer(scene):
    compiled = integrate(scene, "cvode-compiled", 0.3, rtol=1e-6)
    peer = integrate(scene, "cvode", 0.3, rtol=1e-6)
    assert compiled.event_t.size >= 3  # switches at 0.046, 0.123, 0.193, 0.266
    _assert_same_run(compiled, peer)
    s = compiled.stats
    # CVODE's own counters: each setup factors I - gamma J, a Jacobian is reused
    assert 0 < s["jacobian_evals"] <= s["lu_decompositions"] < s["steps"] < s["rhs_evals"]
    assert s["event_function_evals"] >= s["steps"]


def test_both_cvode_peers_factor_with_lapack_from_its_threshold_and_agree():
    """From sundials.LAPACK_FROM unknowns on, both CVODE peers use SUNDIALS' LAPACK dense
    solver (its own LU is unblocked, several times slower at a few hundred unknowns), and
    they still take the same steps; below it, SUNDIALS' own."""
    scene = single_scene(2.0, n_segments=60)  # 120 unknowns
    assert sundials.uses_lapack(120) and not sundials.uses_lapack(40)
    assert sundials.LAPACK_FROM <= 120 and sundials.api().SUNLinSol_LapackDense is not None
    compiled = integrate(scene, "cvode-compiled", 0.03, rtol=1e-6)
    peer = integrate(scene, "cvode", 0.03, rtol=1e-6)
    assert compiled.event_t.size >= 1
    _assert_same_run(compiled, peer)


def test_entry_points_match_the_problem_functions(scene):
    """The C entry points (compiled_abi) give the problem's RHS, its Jacobian column-major
    and its switch functions."""
    system = scene.system()
    y, alpha = (np.array(a, dtype=float) for a in scene.initial_state())
    y = y + 1e-3 * np.sin(np.arange(y.size))  # off the symmetric start
    rhs, jac, switch = compiled_problem_for(system, y.size, alpha.size).as_ctypes()
    out, g = np.empty(y.size), np.empty(alpha.size)
    columns = np.empty(y.size * y.size)
    assert rhs(0.0, y.ctypes.data, alpha.ctypes.data, out.ctypes.data) == 0
    assert jac(0.0, y.ctypes.data, alpha.ctypes.data, columns.ctypes.data) == 0
    assert switch(0.0, y.ctypes.data, alpha.ctypes.data, g.ctypes.data) == 0
    fns = problem.functions_of(system)
    work = fns.make_work(system)
    f_ref, jac_ref, g_ref = np.empty(y.size), np.empty((y.size, y.size)), np.empty(alpha.size)
    fns.rhs_and_jacobian(system, work, alpha, y, f_ref, jac_ref)
    fns.switch_functions(system, alpha, y, g_ref)
    np.testing.assert_allclose(out, f_ref, rtol=1e-12, atol=1e-12 * np.abs(f_ref).max())
    np.testing.assert_array_equal(columns.reshape(y.size, y.size).T, jac_ref)
    np.testing.assert_array_equal(g, g_ref)
    # a non-finite state is reported as a recoverable failure (1), not returned as NaN
    y[3] = np.nan
    assert rhs(0.0, y.ctypes.data, alpha.ctypes.data, out.ctypes.data) == 1


def test_missing_libraries_give_one_line_install_hint(scene, monkeypatch):
    monkeypatch.setattr(sundials, "available", lambda: False)
    with pytest.raises(ParameterError, match=r"cvode-compiled needs the SUNDIALS libraries "
                                             r"of scikit-sundae: pip install -e '\.\[peers\]'"):
        integrate(scene, "cvode-compiled", 0.1)


def test_step_end_events_refused(scene):
    with pytest.raises(ParameterError, match="events must be 'located'"):
        integrate(scene, "cvode-compiled", 0.1, events="step-end")


@pytest.mark.slow
def test_pair_same_work_and_answer_as_the_python_callback_peer():
    scene = pair_scene(0.7, 0.49, 3.0)
    compiled = integrate(scene, "cvode-compiled", 1.0, rtol=1e-5)
    peer = integrate(scene, "cvode", 1.0, rtol=1e-5)
    assert compiled.event_t.size >= 4
    # measured on Zen 5: the same steps, RHS, Jacobians and rejections, the first 26 of 76
    # switch times within 1e-12; after that the round-off of the two compiled RHS variants
    # (the entry point holds the system as a constant) grows through the coupled beat to
    # 1.8e-8 in the switch times and 3.6e-7 in the state, well inside rtol = 1e-5
    _assert_same_run(compiled, peer, tol=0.1 * 1e-5)


@pytest.mark.slow
def test_adams_finds_the_same_switches(scene):
    """Adams-Moulton takes other steps but locates the same switches (to its tolerance)."""
    adams = integrate(scene, CVODE_ADAMS_COMPILED, 0.3, rtol=1e-8)
    bdf = integrate(scene, "cvode-compiled", 0.3, rtol=1e-8)
    np.testing.assert_array_equal(adams.event_filament, bdf.event_filament)
    np.testing.assert_allclose(adams.event_t, bdf.event_t, rtol=0, atol=1e-6)


def test_the_scratch_loader_rebuilds_nested_scratch_at_the_same_memory():
    """A wrapped problem's scratch holds its inner problem's scratch (the manufactured
    solution's ``inner``): the loader rebuilds both levels over the same arrays; anything
    else than arrays and NamedTuples of them is refused in one line."""
    from typing import NamedTuple

    from stokesfil.integrators.compiled_abi import _scratch_loader

    class Inner(NamedTuple):
        a: np.ndarray
        b: np.ndarray

    class Outer(NamedTuple):
        inner: Inner
        c: np.ndarray

    work = Outer(Inner(np.arange(3.0), np.zeros((2, 2))), np.ones(4))
    loaded = _scratch_loader(work)()
    assert type(loaded) is Outer and type(loaded.inner) is Inner
    loaded.inner.b[1, 0] = 7.0  # the same memory: written through the rebuilt arrays
    assert work.inner.b[1, 0] == 7.0
    assert np.array_equal(loaded.inner.a, work.inner.a) and loaded.c.shape == (4,)
    with pytest.raises(TypeError, match=r"scratch field work\.inner\.a is neither"):
        _scratch_loader(Outer(Inner(np.arange(6.0)[::2], np.zeros(1)), np.ones(1)))


def test_a_method_whose_extra_is_missing_is_named_with_the_extra():
    from stokesfil.integrators.registry import EXTRA_IMPORTS, get, missing_extra

    assert missing_extra("bdf") is None
    for name in names():
        requires = get(name).info.requires
        if requires is None:
            continue
        import importlib.util

        installed = importlib.util.find_spec(EXTRA_IMPORTS[requires]) is not None
        assert (missing_extra(name) is None) == installed
        if not installed:
            assert f"'{requires}'" in missing_extra(name)


def test_the_loop_returns_to_python_every_return_steps_steps(scene, monkeypatch):
    """Without a progress bar too: a signal (Ctrl-C, SIGTERM) is handled there, so a long
    run ends at it within RETURN_STEPS steps, not at T (tests/test_signals.py runs one)."""
    loop = CountedCalls(cvode_compiled._run)
    monkeypatch.setattr(cvode_compiled, "_run", loop)
    result = integrate(scene, "cvode-compiled", 5.0)
    steps = result.stats["steps"]
    assert steps > 2 * cvode_compiled.RETURN_STEPS  # the check below has chunks to count
    assert loop.calls >= steps // cvode_compiled.RETURN_STEPS
