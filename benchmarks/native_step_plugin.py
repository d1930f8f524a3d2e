"""Probe: can a user's own compiled (numba) step run inside the package's compiled driver
without editing the package? (docs/methods.md, "A compiled step of your own").

The native driver picks a method's step at compile time from the class of its scratch
(``stokesfil.integrators.native.STEPS``: scratch class -> step), so a module outside the
package can add its own scratch class and step to that table and hand a ``NativeMethod``
object to ``stokesfil.integrate``. This script writes such a module (Heun's method) to a
temporary directory and runs it in fresh processes:

1. first run: the driver's time loop is compiled for the new scratch type (the whole loop,
   with the user's step inlined): the compile cost;
2. a second process: the loop comes from the package's disk cache;
3. the step's weights edited (0.5, 0.5 -> 0.6, 0.4: a different method) and run again: if
   the switch times are unchanged, the cached loop still holds the old step (numba keys the
   loop on its types and on the driver's source, not on the user's file).

It also times the same method as a Python plugin (tests/plugins/heun.py) on the same run,
and runs the edited weights as a Python plugin (tests/plugins/broken_heun.py) to tell
which method step 3 ran::

    PYTHONPATH=. python benchmarks/native_step_plugin.py

The three runs use a temporary ``NUMBA_CACHE_DIR`` (so step 1 compiles every kernel of the
run, not the loop alone): a loop compiled for a type of a module outside the package,
stored in the package's own cache, names that module in the cache index, and every later
process that does not load the module then fails to read the index ("No module named
...": every native run fails) - the probe must not do that to the real cache.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STEP_MODULE = '''
from numba import njit
from stokesfil import problem
from stokesfil.integrators import native
from stokesfil.integrators.base import RHS_EVALS, MethodInfo, MethodWork, NativeMethod


class ProbeHeunWork(MethodWork):
    __slots__ = ()


@njit(cache=True)
def probe_heun_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats):
    n = y.shape[0]
    k1, stage = method_work.stages[0], method_work.stages[1]
    problem.rhs(system, work, alpha, y, k1)
    for i in range(n):
        stage[i] = y[i] + h * k1[i]
    problem.rhs(system, work, alpha, stage, y_out)
    stats[RHS_EVALS] += 2
    for i in range(n):
        y_out[i] = y[i] + h * (B1 * k1[i] + B2 * y_out[i])
    return 0.0


native.STEPS[ProbeHeunWork] = native.StepFunctions(probe_heun_step)


class ProbeHeun(NativeMethod):
    info = MethodInfo("probe-heun", 2, "explicit", False, "Heun, compiled", default_dt=1e-4,
                      stability_radius=2.0)
    step = staticmethod(probe_heun_step)
    work_class = ProbeHeunWork
    n_stages = 2
'''

RUN = '''
import sys, time
from stokesfil.integrators import registry
import stokesfil as sf
module = registry._import_source(sys.argv[1])
scene = sf.single_scene(2.0, n_segments=8)
t0 = time.perf_counter()
sf.integrate(scene, module.ProbeHeun(), 0.01, dt=1e-4)
first = time.perf_counter() - t0
t0 = time.perf_counter()
run = sf.integrate(scene, module.ProbeHeun(), 0.5, dt=1e-4)
print(first, time.perf_counter() - t0, *run.event_t[:3])
'''

PYTHON_PLUGIN = '''
import sys, time
from stokesfil.integrators import registry
import stokesfil as sf
name = registry.load_plugin(sys.argv[1])[0]
scene = sf.single_scene(2.0, n_segments=8)
t0 = time.perf_counter()
run = sf.integrate(scene, name, 0.5, dt=1e-4)
print(time.perf_counter() - t0, *run.event_t[:3])
'''


def _run(script: str, arg: str, cache_dir: str | None = None) -> list[float]:
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", script, arg], capture_output=True, text=True,
                         check=True, env=env)
    return [float(x) for x in out.stdout.split()]


def main() -> int:
    from stokesfil.studies.engine.provenance import cpu_model, cpu_target

    print(f"CPU {cpu_model()} (numba target {cpu_target()}), load {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "probe_heun.py"
        path.write_text("B1, B2 = 0.5, 0.5\n" + STEP_MODULE)
        cache = str(Path(tmp) / "numba-cache")
        first = _run(RUN, str(path), cache)
        second = _run(RUN, str(path), cache)
        time.sleep(1.1)  # a new modification time for the edited file
        path.write_text("B1, B2 = 0.6, 0.4\n" + STEP_MODULE)
        edited = _run(RUN, str(path), cache)
    plugins = Path(__file__).parents[1] / "tests" / "plugins"
    heun = _run(PYTHON_PLUGIN, str(plugins / "heun.py"))
    broken = _run(PYTHON_PLUGIN, str(plugins / "broken_heun.py"))
    print(f"1. empty cache: first call {first[0]:.1f} s (compile), run T = 0.5 at dt 1e-4 "
          f"{first[1]:.3f} s; switches {first[2:]}")
    print(f"2. second process: first call {second[0]:.2f} s, run {second[1]:.3f} s")
    to_old = max(abs(a - b) for a, b in zip(edited[2:], heun[1:], strict=True))
    to_new = max(abs(a - b) for a, b in zip(edited[2:], broken[1:], strict=True))
    verdict = ("STALE: the cached loop ran the old step" if to_old < to_new
               else "recompiled: it ran the edited step")
    print(f"3. step edited to weights 0.6, 0.4: first call {edited[0]:.2f} s; switches "
          f"{edited[2:]}, {to_old:.1e} from the old method's, {to_new:.1e} from the edited "
          f"one's ({verdict})")
    print(f"Python plugin heun, same run: {heun[0]:.3f} s ({heun[0] / first[1]:.0f}x the "
          f"compiled step); switches {heun[1:]}")
    print(f"Python plugin broken-heun (weights 0.6, 0.4): switches {broken[1:]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
