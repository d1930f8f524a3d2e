"""sf.ode: a scene integrated by hand with scipy's solve_ivp (its own events, a restart with
alpha flipped at each switch) gives the package's omega; the callables agree with the
compiled problem; the observables from switch times are the run summary's.

Tolerance of the hand integration: LSODA at rtol = atol = 1e-8 and the native bdf at 1e-8
locate each switch to ~1e-7 (tests/test_peers.py); over the ~10 late beats of omega's window
that is a relative omega difference of ~1e-7, asserted below 1e-5.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import stokesfil as sf
from stokesfil.errors import ParameterError
from stokesfil.observables import summarize
from stokesfil.problem import rhs_jacobian_fd

OMEGA_RTOL = 1e-5


def by_hand(scene, t_end: float, rtol: float):
    """The docs/methods.md walkthrough: returns the OdeProblem and its event lists."""
    ode = sf.ode(scene)
    alpha = ode.alpha0.copy()
    t, y = 0.0, ode.y0.copy()
    events = []
    for k in range(ode.n_switches):
        def g(t, y, k=k):
            return ode.switch(y, alpha)[k]
        g.terminal, g.direction = True, ode.direction
        events.append(g)
    event_t, event_switch, event_alpha = [], [], []
    while t < t_end:
        sol = solve_ivp(lambda t, y: ode.rhs(t, y, alpha), (t, t_end), y, method="LSODA",
                        jac=lambda t, y: ode.jac(t, y, alpha), rtol=rtol, atol=rtol,
                        events=events)
        if sol.status != 1:  # reached t_end
            break
        t, k = min((te[0], k) for k, te in enumerate(sol.t_events) if te.size)
        y = sol.y_events[k][0].copy()
        for j in ode.flip(alpha, y, k):
            event_t.append(t)
            event_switch.append(j)
            event_alpha.append(alpha[j])
    return ode, event_t, event_switch, event_alpha


def test_solve_ivp_by_hand_gives_the_package_omega():
    scene = sf.single_scene(2.0)
    t_end = 2.0
    ode, event_t, event_switch, event_alpha = by_hand(scene, t_end, 1e-8)
    omega_hand = ode.observables(event_t, event_switch, event_alpha, t_end)["omega"][0]
    run = sf.integrate(scene, "bdf", t_end, rtol=1e-8)
    omega_package = sf.observables.frequency(run, 0)
    assert len(event_t) > 20  # about 13 beats
    assert omega_hand == pytest.approx(omega_package, rel=OMEGA_RTOL)


def test_observables_from_switch_times_are_the_run_summary():
    scene = sf.pair_scene(0.7, 0.49, 2.0)
    run = sf.integrate(scene, "bdf", 3.0)
    ode = sf.ode(scene)
    got = ode.observables(run.event_t, run.event_filament, run.event_alpha, run.t_end)
    want = summarize(run, 0.75 * run.t_end)
    np.testing.assert_allclose(got["omega"], want["omega"], rtol=1e-14)
    assert got["Q"] == pytest.approx(want["Q"], abs=1e-14)
    assert got["lag"] == want["lag"]


def test_callables_are_the_compiled_problem():
    scene = sf.pair_scene(0.7, 0.49, 1.0)
    ode = sf.ode(scene)
    y, alpha = ode.y0, ode.alpha0
    assert y.shape == (ode.n,) and alpha.shape == (ode.n_switches,) == (2,)
    f = ode.rhs(0.0, y, alpha)
    out = np.empty((ode.n, 1))[:, 0]  # a non-contiguous view, as scipy may pass
    ode.rhs_into(y, alpha, out)
    np.testing.assert_array_equal(out, f)
    # the Jacobian is M J_f with the mobility frozen: close to the full one, not equal
    fd = rhs_jacobian_fd(scene.system(), alpha, y)
    jac = ode.jac(0.0, y, alpha)
    assert np.linalg.norm(jac - fd) < 0.05 * np.linalg.norm(fd)
    g = ode.switch(y, alpha)
    assert np.all(g < 0)  # between switches at the start
    assert (ode.rhs_evals, ode.jacobian_evals, ode.switch_evals) == (2, 1, 1)


def test_flip_rule_flips_the_fired_switch_and_leaves_it_strictly_negative():
    scene = sf.single_scene(2.0)
    run = sf.integrate(scene, "bdf", 0.1, rtol=1e-9, stop_after_events=1)
    ode = sf.ode(scene)
    i = int(np.flatnonzero(run.t == run.event_t[0])[0])  # the event state, before the flip
    y, alpha = run.y[i], run.alpha[i - 1].copy()
    assert abs(ode.switch(y, alpha)[0]) < 1e-8
    assert ode.flip(alpha, y, 0) == [0]
    assert alpha[0] == -run.alpha[i - 1, 0]
    half_width = scene.filaments[0].half_width
    assert ode.switch(y, alpha)[0] == pytest.approx(-2 * half_width, abs=1e-7)


def test_bad_start_is_refused():
    scene = sf.single_scene(1.0)
    with pytest.raises(ParameterError, match="y0 must have shape"):
        sf.ode(scene, y0=np.zeros(3))
