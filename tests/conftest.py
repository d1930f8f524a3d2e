"""Shared test configuration: hypothesis profiles, a headless matplotlib backend, and the
soft filament of the order tests with its switch-free reference state.

Profiles (select with the environment variable HYPOTHESIS_PROFILE):

``ci``
    deterministic (``derandomize=True``: the same examples on every run), a modest number of
    examples, no per-example deadline (the first call of a numba function compiles or loads
    its cache), and ``print_blob=True`` so a failure prints the blob that reproduces it.
``dev``
    random examples (a new draw every run, failures are replayed from the local example
    database), more examples, no deadline.

Without HYPOTHESIS_PROFILE the profile is ``ci`` when the CI environment variable is set and
``dev`` otherwise.
"""

from __future__ import annotations

import os
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")  # before anything imports pyplot: tests never open a window

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ci",
    derandomize=True,
    max_examples=40,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "dev",
    max_examples=100,
    deadline=None,
    print_blob=True,
)

_default_profile = "ci" if os.environ.get("CI") else "dev"
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", _default_profile))


import numpy as np  # noqa: E402
import pytest  # noqa: E402

from stokesfil.integrators import registry  # noqa: E402

#: the soft filament of the order tests (N = 6, K = 100: forward Euler is stable to
#: dt ~ 4.6e-3), switch-free on [0, SWITCH_FREE_T] (its first switch is at t = 0.8387)
SOFT_OPTIONS = {"base_moment": 1.0, "n_segments": 6, "stiffness": 100.0}
SWITCH_FREE_T = 0.8


@pytest.fixture(autouse=True)
def clean_registry(monkeypatch):
    """Every test ends with the integrator registry it started with. A plugin is
    process-wide (``load_plugin``, the CLI's ``--plugin``, the environment variable it sets
    for workers), so without this a plugin loaded by one test joined every later test's
    list of methods in that process (the verification suite runs each registered method).
    The environment variable is set, then deleted, so that its absence is restored too
    (``delenv`` of an absent variable records nothing to undo)."""
    monkeypatch.setattr(registry, "METHODS", dict(registry.METHODS))
    monkeypatch.setattr(registry, "_LOADED_SOURCES", set(registry._LOADED_SOURCES))
    monkeypatch.setenv(registry.PLUGINS_ENV, "")
    monkeypatch.delenv(registry.PLUGINS_ENV)


@pytest.fixture(scope="session")
def switch_free_reference() -> np.ndarray:
    """State of the soft filament at t = 0.8 from scipy's DOP853 at rtol = atol = 1e-13:
    another method and code."""
    from scipy.integrate import solve_ivp

    from stokesfil.model.scene import single_scene
    from stokesfil.model.system import make_system_work, system_rhs

    scene = single_scene(**SOFT_OPTIONS)
    system = scene.system()
    y0, alpha = scene.initial_state()
    work = make_system_work(system)

    def rhs(t, y):
        out = np.empty_like(y)
        system_rhs(system, work, alpha, np.ascontiguousarray(y), out)
        return out

    sol = solve_ivp(rhs, (0.0, SWITCH_FREE_T), y0, method="DOP853", rtol=1e-13, atol=1e-13)
    assert sol.success
    return sol.y[:, -1]


#: test files that compile the problem types the quick verification suite compiles anyway
#: (the constrained tension system, the slender-body one, the 3D filament's forces and
#: mobility, which kernel_reciprocity and operator_3d compile): pytest-xdist runs them on
#: the suite's worker, where they load those kernels from the cache instead of compiling
#: them a second time on the other worker. The 3D files (they also compile the 3D problem's
#: bdf loop, about 20 s) were a group of their own, on the other worker: the 3D kernels,
#: about 7 s, were compiled on both.
QUICK_SUITE_GROUP = ("test_verification.py", "test_hydrodynamics.py", "test_constrained.py",
                     "test_mms_space.py", "test_filament3d.py", "test_geometry.py",
                     "test_verify_scene.py")

#: every compiled time loop the default run uses (one per kind of problem and kind of
#: step, 30 to 100 s each on a cold cache), compiled once, in two processes, before the
#: workers start; the workers then load them from the cache. Each process takes whole
#: kinds of problem (a problem's kernels are compiled by the first of its loops and loaded
#: by the rest, so splitting one kind across processes compiles them twice), and the two
#: take about equal compile time. A loop left out is compiled by the first test that runs
#: it; ``STOKESFIL_TEST_PREWARM=0`` turns this off.
_PREWARM_COMMON = """
from stokesfil.integrators import integrate
from stokesfil.model.scene import single_scene
"""
PREWARM = (
    # the Stokeslet filament under each kind of step and its manufactured solution (rk4,
    # mms_time --quick); the oscillator's rk4 and Rosenbrock-W steps (its kernels are a
    # few lines; its euler and bdf loops, and the midpoint preset's, serve slow tests only)
    """
from stokesfil.model.manufactured import ManufacturedScene
from stokesfil.oscillator.model import single_oscillator
scene = single_scene(1.0)
for method, options in (("bdf", {}), ("euler", {"dt": 1e-6}), ("rk4", {"dt": 1e-6}),
                        ("ros2", {})):
    integrate(scene, method, 1e-5, **options)
integrate(ManufacturedScene(single_scene(1.0, n_segments=6), period=0.1, horizon=0.1),
          "rk4", 1e-5, dt=1e-6, max_strain=1.0)
integrate(single_oscillator(1.0), "rk4", 1e-3, dt=1e-4)
integrate(single_oscillator(1.0), "semi-implicit", 1e-3)
""",
    # the slender-body system (rft and sbt share it) and its manufactured solution, the
    # constrained tension system
    """
from stokesfil.model.manufactured_space import SpaceManufacturedScene
from stokesfil.model.presets import CONVERGENT_SCENE
integrate(single_scene(1.0, n_segments=6, hydrodynamics="rft"), "bdf", 1e-5)
integrate(SpaceManufacturedScene(single_scene(1.0, n_segments=6, hydrodynamics="rft")),
          "bdf", 1e-5, max_strain=1.0)
integrate(single_scene(1.0, n_segments=6, **CONVERGENT_SCENE), "bdf", 1e-5)
""",
)


#: the pre-compile processes pytest_configure started (the controller's config)
_PREWARM_KEY = pytest.StashKey[list]()


def pytest_configure(config):
    """With pytest-xdist on two or more workers, start compiling the shared loops (PREWARM)
    in two processes. The workers start and collect meanwhile (about 5 s each, while one
    pre-compile process is finishing and a core is free); no test is handed out before the
    pre-compile ends (:func:`pytest_xdist_node_collection_finished`). A few seconds when the
    cache is warm; STOKESFIL_TEST_PREWARM=0 turns it off."""
    workers = getattr(config.option, "numprocesses", None)
    if (hasattr(config, "workerinput") or not isinstance(workers, int) or workers < 2
            or os.environ.get("STOKESFIL_TEST_PREWARM") == "0"):
        return
    config.stash[_PREWARM_KEY] = [start_prewarm(_PREWARM_COMMON + part) for part in PREWARM]


def start_prewarm(code: str) -> subprocess.Popen:
    """A pre-compile process running ``code``: its stderr kept for :func:`_finish_prewarm`."""
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def _finish_prewarm(config, abandon: bool = False) -> None:
    """Wait for the pre-compile processes (or, when the session is ending without having
    used them, stop them), once; report a failed one."""
    procs = config.stash.get(_PREWARM_KEY, [])
    config.stash[_PREWARM_KEY] = []
    for proc in procs:
        stopped = abandon and proc.poll() is None
        if stopped:
            proc.kill()
        _, err = proc.communicate()
        if proc.returncode != 0 and not stopped:
            # the tests will show what is wrong; say it here too
            print(f"conftest: pre-compiling failed:\n{err}", file=sys.stderr)


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_node_collection_finished(node, ids):
    """The controller schedules tests once every worker has collected; the first worker to
    finish collecting waits here for the pre-compile, so that no worker compiles a loop that
    is being compiled already."""
    _finish_prewarm(node.config)


def pytest_unconfigure(config):
    _finish_prewarm(config, abandon=True)


#: the test that reruns the ``signals`` tests in a pytest with SIGINT and SIGHUP ignored from
#: birth (tests/test_launch.py)
SIGNALS_RERUN = "test_launch.py::test_the_signal_tests_pass_with_sigint_inherited_as_ignored"


@pytest.hookimpl(trylast=True)  # after -m and -k have deselected theirs
def pytest_collection_modifyitems(config, items):
    """Put the files of the quick suite's compiled problems on one worker (QUICK_SUITE_GROUP),
    and run the ``signals`` tests once: when the session also runs SIGNALS_RERUN, they run
    inside it (with SIGINT inherited as ignored, the harder launch; their children start
    with the default dispositions either way), not a second time here."""
    if any(item.nodeid.endswith(SIGNALS_RERUN) for item in items):
        rerun = [item for item in items if item.get_closest_marker("signals")]
        if rerun:
            config.hook.pytest_deselected(items=rerun)
            items[:] = [item for item in items if not item.get_closest_marker("signals")]
    for item in items:
        if item.path.name in QUICK_SUITE_GROUP:
            item.add_marker(pytest.mark.xdist_group("quick-suite"))
