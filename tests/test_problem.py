"""The problem contract (stokesfil.problem) and the compile-cache key."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from stokesfil import _numba_cache, problem
from stokesfil.model.scene import single_scene
from stokesfil.model.system import switch_functions as planar_switch_functions
from stokesfil.model.system import system_rhs, system_rhs_and_jacobian

REPO = Path(__file__).resolve().parents[1]


def test_planar_system_is_registered_and_its_functions_agree_with_the_model():
    scene = single_scene(1.0, n_segments=6)
    system = scene.system()
    fns = problem.functions_of(system)
    y, alpha = scene.initial_state()
    work = fns.make_work(system)
    direct = np.empty(y.size)
    system_rhs(system, work, alpha, y, direct)
    f_out, jac = np.empty(y.size), np.empty((y.size, y.size))
    fns.rhs_and_jacobian(system, work, alpha, y, f_out, jac)
    np.testing.assert_allclose(f_out, direct, rtol=1e-13, atol=1e-13)
    assert fns.admissible(system, y, 0.05)
    bad = y.copy()
    bad[3] = np.nan
    assert not fns.admissible(system, bad, 0.05)
    assert "finite" in problem.failure_reason(system, bad, 0.05)


def test_an_unregistered_system_is_refused_by_name():
    class Unknown(NamedTuple):
        k: float

    with pytest.raises(TypeError, match="Unknown is not a registered problem"):
        problem.functions_of(Unknown(1.0))


NEW_PROBLEM = '''
"""dy/dt = alpha (a sawtooth between -1 and 1): the smallest problem there is."""
import os
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

from stokesfil import problem
from stokesfil.integrators import integrate


class ScalarSwitch(NamedTuple):
    level: float


@njit(cache=True)
def rhs(system, work, alpha, y, out):
    out[0] = alpha[0]


@njit(cache=True)
def rhs_and_jacobian(system, work, alpha, y, f_out, jac_out):
    f_out[0] = alpha[0]
    jac_out[0, 0] = 0.0


@njit(cache=True)
def switch_functions(system, alpha, y, g):
    g[0] = alpha[0] * (y[0] - alpha[0] * system.level)


@njit(cache=True)
def admissible(system, y, strain_bound):
    return abs(y[0]) <= 10.0


problem.register(ScalarSwitch, problem.ProblemFunctions(
    rhs=rhs, rhs_and_jacobian=rhs_and_jacobian, switch_functions=switch_functions,
    admissible=admissible, make_work=lambda s: np.zeros(1),
    failure_reason=lambda s, y, b: "left |y| <= 10"))


class Scene:
    def system(self):
        return ScalarSwitch(1.0)

    def initial_state(self):
        return np.zeros(1), np.ones(1)


# one method (each compiles the whole driver for this type, about 40 s): ros2 uses every
# function of the contract (the Jacobian too) and the adaptive path with located events
for method, options in (("ros2", {"rtol": 1e-8}),):
    result = integrate(Scene(), method, 5.0, dt=0.3, **options)
    print(method, " ".join(f"{t:.15f}" for t in result.event_t))
'''


def _problem_directory(tmp_path: Path) -> Path:
    """Where the example problem's module and its own compile cache live: next to the
    package's cache, named by the package's compiled source and the module's text, so a
    second run of the test loads the driver compiled for it (about 30 s to compile) and an
    edit of either compiles afresh; ``tmp_path`` when that place cannot be written."""
    key = hashlib.sha1(NEW_PROBLEM.encode()).hexdigest()[:8]
    directory = (_numba_cache.cache_root().parent
                 / f"test-problem-{_numba_cache.compiled_source_digest()}-{key}")
    try:
        directory.mkdir(parents=True, exist_ok=True)
        module = directory / "scalar_switch.py"
        if not module.exists():  # written once: numba's index records the file's mtime
            partial = directory / f"scalar_switch.{os.getpid()}.tmp"
            partial.write_text(NEW_PROBLEM)
            partial.replace(module)  # whole or absent, for a worker that reads it meanwhile
        return directory
    except OSError:
        (tmp_path / "scalar_switch.py").write_text(NEW_PROBLEM)
        return tmp_path


def test_a_new_problem_runs_on_the_same_driver_with_located_events(tmp_path):
    """A problem defined outside the package runs on the same compiled driver and methods.

    Run in a subprocess with its own compile cache: the driver's cache index records every
    problem type it was compiled for, so a type from a module that other processes cannot
    import (a test file) must not enter the package's cache (docs/methods.md).
    """
    directory = _problem_directory(tmp_path)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(directory / "cache"),
           "PYTHONPATH": os.pathsep.join([str(directory), str(REPO)])}
    out = subprocess.run([sys.executable, "-c", "import scalar_switch"], env=env,
                         capture_output=True, text=True, timeout=600, check=True).stdout
    for line in out.splitlines():
        method, *times = line.split()
        # y rises from 0 to 1 (t = 1), falls to -1 (t = 3), rises to 1 (t = 5)
        assert len(times) >= 2, line
        np.testing.assert_allclose([float(t) for t in times], [1.0, 3.0, 5.0][:len(times)],
                                   atol=1e-12)


def test_cache_key_covers_compiled_modules_only():
    root = _numba_cache.PACKAGE_ROOT
    compiled = [p for p in root.rglob("*.py")
                if any(m in p.read_bytes() for m in _numba_cache._COMPILED_MARKERS)]
    names = {p.name for p in compiled}
    assert {"driver.py", "system.py", "blakelet.py", "rosenbrock.py"} <= names
    assert "cli.py" not in names and "solve.py" not in names
    assert _numba_cache.compiled_source_digest() == _numba_cache.compiled_source_digest()


def test_an_overload_compiles_the_function_body_unless_it_has_options_of_its_own():
    """The generic names resolve to the registered function's own body (one compiled level
    fewer), except for a function compiled with options (system_rhs is inline="always"),
    which is called through the forwarding lambda so that it keeps them."""
    def forward():
        return None

    assert problem.direct_implementation(system_rhs_and_jacobian, forward) is (
        system_rhs_and_jacobian.py_func)
    assert problem.direct_implementation(planar_switch_functions, forward) is (
        planar_switch_functions.py_func)
    assert system_rhs.targetoptions.get("inline") == "always"
    assert problem.direct_implementation(system_rhs, forward) is forward
    assert problem.direct_implementation(lambda: None, forward) is forward  # not compiled
