"""Every registered integrator is complete: a method missing a piece fails here.

Registering a method is one module plus one entry in ``stokesfil/integrators/registry.py``
(docs/methods.md, "Adding a method"); this test iterates the registry, so a new method is
checked without being named here.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from clihelpers import skip_without_extra

from stokesfil.integrators import integrate
from stokesfil.integrators.base import STAT_NAMES, MethodInfo, NativeMethod
from stokesfil.integrators.native import STEPS
from stokesfil.integrators.registry import (
    COMPILED_PEERS,
    DEFAULT_INTEGRATOR,
    LSODA_COMPILED,
    METHODS,
    get,
    names,
)
from stokesfil.integrators.result import DEFAULTS, RunResult
from stokesfil.model.scene import single_scene

TREATMENTS = {"explicit", "linearly implicit", "implicit"}
KINDS = {"native", "peer"}
#: a soft filament (N = 6, K = 100) on which every method runs a short horizon cheaply
TINY = single_scene(1.0, n_segments=6, stiffness=100.0)
TINY_T = 0.05


@pytest.mark.parametrize("name", names())
def test_method_info_is_complete(name):
    method = get(name)
    info = method.info
    assert isinstance(info, MethodInfo)
    assert info.name == name
    assert isinstance(info.order, int) and info.order >= 1
    assert info.treatment in TREATMENTS
    assert isinstance(info.adaptive, bool)
    assert info.kind in KINDS
    assert info.summary and "\n" not in info.summary
    if info.adaptive:
        assert info.default_rtol is not None and 0 < info.default_rtol < 1
    else:
        assert info.default_dt is not None and 0 < info.default_dt < 1
    if info.kind == "native" and info.adaptive:
        # the step-size controller needs the order of the embedded estimate
        assert info.error_order is not None and 1 <= info.error_order < info.order + 1
    if info.treatment == "explicit":
        assert info.stability_radius is None or info.stability_radius > 0


@pytest.mark.parametrize("name", [n for n in names() if get(n).info.kind == "native"])
def test_native_method_maps_to_its_compiled_step(name):
    method = get(name)
    assert isinstance(method, NativeMethod)
    assert method.work_class in STEPS, f"{name}: {method.work_class.__name__} has no step"
    assert STEPS[method.work_class].step is method.step
    work = method.make_workspace(12)
    assert type(work) is method.work_class
    assert work.stages.shape == (method.n_stages, 12)
    if method.needs_jacobian:
        assert work.jac.shape == (12, 12) and work.piv.shape == (12,)


def test_every_step_function_is_used_by_a_method():
    used = {get(n).work_class for n in names() if get(n).info.kind == "native"}
    assert used == set(STEPS)


def test_defaults_name_registered_methods():
    assert DEFAULT_INTEGRATOR in METHODS and DEFAULTS["integrator"] == DEFAULT_INTEGRATOR
    from stokesfil.integrators.registry import default_for, defaults_by_size

    sizes = defaults_by_size()
    assert set(sizes) == {"single", "pair"}
    assert sizes["single"][0] == DEFAULT_INTEGRATOR
    for name, rtol in sizes.values():
        assert name in METHODS and (rtol is None or 0 < rtol < 1)
    assert default_for(1) == sizes["single"] and default_for(2) == sizes["pair"]
    assert default_for(3) == sizes["pair"]


def test_integrate_without_a_method_uses_the_default_of_the_scene_size():
    from stokesfil.integrators import integrate
    from stokesfil.integrators.registry import default_for
    from stokesfil.model.scene import pair_scene, single_scene

    for scene in (single_scene(base_moment=2.0), pair_scene(separation=0.7, base_moment=2.0)):
        name, rtol = default_for(scene.n_filaments)
        result = integrate(scene, t_end=1e-3)
        assert result.integrator == name and result.settings["rtol"] == rtol


#: peers whose entry points compile for each new scene (30-90 s): slow here, and the default
#: run checks cvode-compiled in tests/test_cvode_compiled.py
COMPILED = {*COMPILED_PEERS, LSODA_COMPILED}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in COMPILED
                                  else n for n in names()])
def test_tiny_run_returns_a_complete_run_result(name):
    info = get(name).info
    skip_without_extra(info.requires)
    result = integrate(TINY, name, TINY_T, sample_dt=0.01)
    assert isinstance(result, RunResult)
    assert result.integrator == name
    assert set(STAT_NAMES) <= set(result.stats)  # peers add counts of their own
    if name != LSODA_COMPILED:  # numbalsoda does not report its steps
        assert result.stats["steps"] is not None and result.stats["steps"] > 0
    assert result.stats["rhs_evals"] is not None and result.stats["rhs_evals"] > 0
    assert result.t[0] == 0.0 and result.t_end == pytest.approx(TINY_T)
    assert result.y.shape == (result.t.size, 2 * TINY.n_segments)
    assert np.all(np.isfinite(result.y)) and np.array_equal(result.y[-1], result.y_end)
    assert result.alpha.shape == (result.t.size, 1)
    if info.adaptive:
        assert result.settings["rtol"] == info.default_rtol
    else:
        assert result.settings["dt"] == info.default_dt


def test_registry_module_is_the_single_lookup():
    """``integrate`` and the CLI resolve names through the registry, not their own tables."""
    solve = importlib.import_module("stokesfil.integrators.solve")
    assert solve.registry.get is get


def test_integrators_command_prints_the_default_of_each_scene_size(capsys):
    from stokesfil.cli import main
    from stokesfil.integrators.registry import defaults_by_size

    assert main(["integrators"]) == 0
    out = capsys.readouterr().out
    for size, (name, rtol) in defaults_by_size().items():
        line = next(x for x in out.splitlines() if x.strip().startswith(size))
        assert name in line and f"rtol={rtol:g}" in line
