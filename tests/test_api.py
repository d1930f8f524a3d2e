"""The public Python API (``import stokesfil as sf``) and the example shown in the README."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stokesfil as sf

README = Path(__file__).resolve().parents[1] / "README.md"
PUBLIC = ("Scene", "Filament", "single_scene", "pair_scene", "integrate", "RunResult",
          "observables")


def readme_example() -> str:
    """The Python block under the README's 'Python API' heading."""
    text = README.read_text()
    section = text.split("## Python API", 1)[1]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "README: no python block under '## Python API'"
    return match.group(1)


def test_import_is_lazy():
    """``import stokesfil`` loads no model or integrator module (nothing is compiled) and
    not numba either (the compiled modules install its cache locator themselves)."""
    code = ("import sys, stokesfil; "
            "print(sorted(m for m in sys.modules if m.startswith('stokesfil.') "
            "or m.split('.')[0] == 'numba'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=README.parent).stdout
    assert out.strip() == "[]"


def test_public_names():
    assert set(PUBLIC) <= set(sf.__all__) and set(PUBLIC) <= set(dir(sf))
    from stokesfil.integrators.result import RunResult
    from stokesfil.integrators.solve import integrate
    from stokesfil.model.scene import Filament, Scene, pair_scene, single_scene

    assert (sf.Scene, sf.Filament, sf.single_scene, sf.pair_scene, sf.integrate,
            sf.RunResult) == (Scene, Filament, single_scene, pair_scene, integrate, RunResult)
    assert callable(sf.observables.frequency)
    with pytest.raises(AttributeError, match="no_such_name"):
        sf.no_such_name  # noqa: B018


def test_readme_example_runs_and_gives_the_limit_cycle_frequency(capsys):
    namespace: dict = {}
    exec(compile(readme_example(), "README.md", "exec"), namespace)
    result, omega, nodes = namespace["result"], namespace["omega"], namespace["nodes"]
    assert isinstance(result, sf.RunResult)
    # the limit-cycle omega at M_b = 1 (reports/verification.md, limit_cycle_independent_of_ic:
    # 0.65653 cycles/T over [15, 20]); this short run's window [2, 6] holds 5 left switches
    assert omega == pytest.approx(0.6565, rel=2e-3)
    assert nodes.shape == (result.t.size, 21, 2)
    assert np.allclose(nodes[:, 0], [0.0, 0.0])  # the base node stays at the wall
    seg = np.hypot(*np.diff(nodes, axis=1).T)
    assert np.abs(seg - 0.05).max() < 0.02 * 0.05  # inextensible to the 2 % strain bound
    assert result.event_t.size >= 6 and result.t_end == 6.0
    assert "omega = 0.65" in capsys.readouterr().out


def test_a_pair_scene_runs_through_the_same_api():
    scene = sf.pair_scene(0.7, 0.49, 1.0)
    result = sf.integrate(scene, "ros34pw2", 0.5, sample_dt=0.01)
    assert result.alpha.shape[1] == 2 and result.y.shape[1] == 4 * scene.n_segments
    q = sf.observables.sync_order_parameter(result, t_from=0.1)
    assert -1.0 <= q <= 1.0


@pytest.mark.parametrize("method", ["bdf", "scipy-lsoda"])
def test_on_running_is_called_once_after_on_start(method):
    """integrate(on_running=...) is called once, after on_start: for a native method after
    its first compiled chunk (the CLI imports matplotlib then), for a peer at its start."""
    calls = []
    sf.integrate(sf.single_scene(2.0), method, 0.05, on_start=lambda: calls.append("start"),
                 on_running=lambda: calls.append("running"))
    assert calls == ["start", "running"]
