"""The lsoda-compiled peer (numbalsoda, an optional extra built with a Fortran compiler):
its one-line message when absent, and (slow: its loop compiles in minutes) the switches it
locates by bisection against compiled CVODE's root finder.

Tolerance: at rtol = atol = 1e-8 both solvers' switch times carry errors of ~1e-7 (the
peers' switch test measured 2e-8 to 9e-8 against ros2 at 1e-9), and the bisection stops at
1e-10, so the switch times must agree within 1e-6.
"""

from __future__ import annotations

import numpy as np
import pytest
from clihelpers import CountedCalls

from stokesfil.errors import ParameterError
from stokesfil.integrators import integrate, lsoda_compiled
from stokesfil.model.scene import single_scene


def test_missing_numbalsoda_gives_one_line_install_hint(monkeypatch):
    monkeypatch.setattr(lsoda_compiled, "available", lambda: False)
    with pytest.raises(ParameterError, match=r"lsoda-compiled needs numbalsoda, .* Fortran "
                                             r"compiler: apt-get install gfortran"):
        integrate(single_scene(2.0), "lsoda-compiled", 0.1)


@pytest.mark.slow
def test_switches_agree_with_compiled_cvode():
    pytest.importorskip("numbalsoda")
    pytest.importorskip("sksundae")
    scene = single_scene(2.0)
    lsoda = integrate(scene, "lsoda-compiled", 0.3, rtol=1e-8)
    cvode = integrate(scene, "cvode-compiled", 0.3, rtol=1e-8)
    assert lsoda.event_t.size >= 3
    np.testing.assert_array_equal(lsoda.event_filament, cvode.event_filament)
    np.testing.assert_allclose(lsoda.event_t, cvode.event_t, rtol=0, atol=1e-6)
    assert lsoda.t.size == cvode.t.size  # the same sample grid
    np.testing.assert_allclose(lsoda.y_end, cvode.y_end, rtol=0, atol=1e-5)
    s = lsoda.stats
    assert s["steps"] is None and s["jacobian_evals"] is None  # numbalsoda reports neither
    assert s["rhs_evals"] > 0 and s["event_location_steps"] > 0


@pytest.mark.slow
def test_the_loop_returns_to_python_after_each_chunk(monkeypatch):
    """A chunk of the sample grid per compiled call (at least one per switch), so a signal
    is handled within a chunk (tests/test_signals.py runs one)."""
    pytest.importorskip("numbalsoda")
    loop = CountedCalls(lsoda_compiled._time_loop())
    monkeypatch.setattr(lsoda_compiled, "_time_loop", lambda: loop)
    result = integrate(single_scene(2.0), "lsoda-compiled", 2.0)
    assert len(result.event_t) >= 10
    assert loop.calls > len(result.event_t)
