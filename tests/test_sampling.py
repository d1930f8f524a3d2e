"""Trajectory samples: the state at t = 0, at every multiple of sample_dt, at every switch
event and at T, for every registered method (the registry parametrizes the tests, so a new
method is checked without being named here); inside a step each method's own interpolant
(docs/methods.md, "Sampling")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from clihelpers import skip_without_extra

from stokesfil.integrators import integrate, registry
from stokesfil.integrators.driver import hermite
from stokesfil.integrators.registry import get, names
from stokesfil.model.scene import single_scene

#: a soft filament (N = 6, K = 100) that switches several times in a short run
SOFT = single_scene(3.0, n_segments=6, stiffness=100.0)
#: an end time that is not a multiple of SAMPLE_DT
T_END = 0.4537
SAMPLE_DT = 0.01
#: the reference: scipy's Radau at rtol = atol = 1e-11, sampled by its own dense output
REFERENCE_RTOL = 1e-11


def _needs(name: str) -> None:
    skip_without_extra(get(name).info.requires)


def multiple_samples(result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, y, alpha) of the samples that are not event states (an event sample is at an
    event time and carries the new alpha; a multiple at an event time keeps the old one)."""
    keep = np.ones(result.t.size, dtype=bool)
    for t_event in np.unique(result.event_t):
        at = np.flatnonzero(result.t == t_event)
        keep[at[-1]] = False  # the event state is recorded after the flip
    return result.t[keep], result.y[keep], result.alpha[keep]


@pytest.fixture(scope="module")
def reference():
    return integrate(SOFT, "scipy-radau", T_END, rtol=REFERENCE_RTOL, atol=REFERENCE_RTOL,
                     sample_dt=SAMPLE_DT)


@pytest.fixture(scope="module")
def runs():
    return {}


def _run(runs: dict, name: str):
    if name not in runs:
        runs[name] = integrate(SOFT, name, T_END, sample_dt=SAMPLE_DT)
    return runs[name]


@pytest.mark.parametrize("name", names())
def test_samples_are_the_multiples_of_sample_dt_and_t_end(name, runs):
    _needs(name)
    r = _run(runs, name)
    assert r.event_t.size >= 4  # the scene switches during the run
    t, _, _ = multiple_samples(r)
    k = np.arange(int(np.floor(T_END / SAMPLE_DT)) + 1)
    # exactly k * sample_dt (the same floating-point product), then T, which is not one
    np.testing.assert_array_equal(t, np.append(k * SAMPLE_DT, T_END))
    assert r.t[-1] == T_END and np.array_equal(r.y[-1], r.y_end)
    assert np.all(np.diff(r.t) >= 0.0)
    # every event has its sample: the event state with the new alpha
    for i, t_event in enumerate(r.event_t):
        at = np.flatnonzero(r.t == t_event)
        assert at.size >= 1
        assert r.alpha[at[-1], r.event_filament[i]] == r.event_alpha[i]


@pytest.mark.parametrize("name", names())
def test_a_sample_takes_the_mode_of_its_side_of_the_switch(name, runs):
    """A multiple of sample_dt before an event carries the mode before it (it comes from
    the step on that side), one after it the mode after it: nothing is taken from an
    interpolant across the switch."""
    _needs(name)
    r = _run(runs, name)
    t, _, alpha = multiple_samples(r)
    alpha0 = r.alpha[0]
    for ts, a in zip(t, alpha, strict=True):
        expected = alpha0.copy()
        for te, k, ak in zip(r.event_t, r.event_filament, r.event_alpha, strict=True):
            if te < ts:
                expected[k] = ak
        np.testing.assert_array_equal(a, expected, err_msg=f"sample at t={ts}")


#: the samples' error against the reference, at most this many times the run's own error at
#: T (a step end, no interpolation), plus the reference's error: measured on this scene 0.5
#: (euler) to 2.2 (scipy-radau) times; an interpolant of too low an order fails it (linear
#: interpolation in ros34pw2's steps of 3e-3 errs by ~h^2 |y''| / 8 ~ 1e-3 l, 100 times its
#: error), and so would a sample taken from a step end near the multiple
INTERPOLATION_FACTOR = 5.0
REFERENCE_ERROR = 1e-9


@pytest.mark.parametrize("name", names())
def test_interpolated_samples_agree_with_a_tight_reference(name, runs, reference):
    _needs(name)
    r = _run(runs, name)
    t, y, _ = multiple_samples(r)
    t_ref, y_ref, _ = multiple_samples(reference)
    np.testing.assert_array_equal(t, t_ref)
    # switch times differ by the methods' errors, and the state right after a switch moves
    # fast: compare where neither run has switched within 2 sample_dt
    near = np.zeros(t.size, dtype=bool)
    for te in np.concatenate([r.event_t, reference.event_t]):
        near |= np.abs(t - te) < 2 * SAMPLE_DT
    assert (~near).sum() >= t.size // 3
    error = np.abs(y[~near] - y_ref[~near]).max()
    end_error = np.abs(r.y_end - reference.y_end).max()
    assert error <= INTERPOLATION_FACTOR * end_error + REFERENCE_ERROR, (
        f"{name}: max sample error {error:.3g} l, error at T {end_error:.3g} l")


@pytest.mark.parametrize("name", names())
def test_a_sample_interval_longer_than_t_keeps_the_start_and_the_end(name):
    """--sample-dt 5 on a run of T = 0.1 once held t = 0 only."""
    _needs(name)
    r = integrate(SOFT, name, 0.03, sample_dt=5.0)
    assert r.event_t.size == 0
    np.testing.assert_array_equal(r.t, [0.0, 0.03])
    assert np.array_equal(r.y[-1], r.y_end) and np.array_equal(r.y[0], SOFT.initial_state()[0])


def test_cubic_hermite_is_exact_for_cubics():
    """The interpolant the methods without a continuous extension sample with reproduces a
    cubic exactly (so its error is O(h^4))."""
    def poly(x):
        return np.array([1.0 - 2 * x + 3 * x ** 3, 0.5 * x ** 2 - x ** 3])

    def deriv(x):
        return np.array([-2.0 + 9 * x ** 2, x - 3 * x ** 2])

    t0, h = 0.3, 0.7
    out = np.empty(2)
    for theta in (0.0, 0.1, 0.5, 0.77, 1.0):
        hermite(poly(t0), deriv(t0), poly(t0 + h), deriv(t0 + h), h, theta, out)
        np.testing.assert_allclose(out, poly(t0 + theta * h), rtol=0, atol=1e-14)


def test_a_plugin_method_samples_as_the_registered_ones(reference):
    """A user's stepping plugin (tests/plugins/heun_euler.py, adaptive Heun-Euler) gets the
    same samples from the plugin driver: the multiples and T, each on its side of a
    switch, from the cubic Hermite interpolant of its steps."""
    (name,) = registry.load_plugin(str(Path(__file__).parent / "plugins" / "heun_euler.py"))
    runs: dict = {}
    test_samples_are_the_multiples_of_sample_dt_and_t_end(name, runs)
    test_a_sample_takes_the_mode_of_its_side_of_the_switch(name, runs)
    test_interpolated_samples_agree_with_a_tight_reference(name, runs, reference)
    test_a_sample_interval_longer_than_t_keeps_the_start_and_the_end(name)
    assert runs[name].stats["sample_rhs_evals"] > 0
