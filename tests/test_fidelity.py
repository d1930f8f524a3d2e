"""The fidelity study (stokesfil.studies.fidelity): its step-limit estimate, the in-phase
settling time, the report, and the forward-Euler step of the ``euler-paper-step`` preset."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from stokesfil.integrators import integrate
from stokesfil.integrators.spectral import spectral_dt_limit
from stokesfil.model import presets
from stokesfil.studies.fidelity.report import markdown
from stokesfil.studies.fidelity.study import (
    PAIRS,
    _q_settling_time,
    euler_dt_limit,
    paper_row,
    preset_scene,
)


def test_generic_step_limit_equals_the_literal_spectral_estimate():
    """euler_dt_limit (through the registered problem functions) = spectral_dt_limit (the
    literal system's own Jacobian) at the straight start: 1.537e-5 (docs: the paper's 2e-5
    is unstable under the literal reading)."""
    scene = preset_scene("literal", 1.0)
    y0, alpha0 = scene.initial_state()
    limit = euler_dt_limit(scene, [(y0, alpha0)])
    assert limit == pytest.approx(spectral_dt_limit(scene.system(), alpha0, y0, method="euler"),
                                  rel=1e-9)
    assert limit == pytest.approx(1.537e-5, rel=2e-3)
    assert limit < presets.PAPER_DT


@pytest.mark.parametrize("name, low, high", [("euler-paper-step", 2.1e-5, 2.3e-5),
                                             ("midpoint-stokeslets", 1e-6, 1e-4)])
def test_step_limits_of_presets(name, low, high):
    """K = 3500 puts the straight-start limit at 2.195e-5, 10 % above the paper's dt; the
    midpoint system is reached through its own registered Jacobian (any finite limit)."""
    scene = preset_scene(name, 1.0)
    limit = euler_dt_limit(scene, [scene.initial_state()])
    assert low < limit < high


def test_euler_paper_step_runs_the_papers_integrator_through_a_switch():
    """Forward Euler, dt = 2e-5, step-end switching, M_b = 3 to T = 0.2 (about 4 beats): the
    run completes with strain < 2 % and omega within 1e-3 relative of ros34pw2's."""
    reading = presets.get("euler-paper-step")
    scene = preset_scene("euler-paper-step", 3.0)
    run = reading.run
    euler = integrate(scene, run["integrator"], 0.2, dt=run["dt"], events=run["events"])
    reference = integrate(scene, "ros34pw2", 0.2)
    from stokesfil import observables as obs

    assert obs.length_error_max(euler) < 0.02
    w_e, w_r = obs.frequency(euler, 0, 0.05), obs.frequency(reference, 0, 0.05)
    assert math.isfinite(w_e) and abs(w_e / w_r - 1) < 1e-3


def _fake_pair(t_end, switches_1, switches_2, a0=(1.0, 1.0)):
    times = np.concatenate([switches_1, switches_2])
    fil = np.concatenate([np.zeros(len(switches_1)), np.ones(len(switches_2))]).astype(int)
    alpha = np.concatenate([a0[0] * (-1.0) ** np.arange(1, len(switches_1) + 1),
                            a0[1] * (-1.0) ** np.arange(1, len(switches_2) + 1)])
    order = np.argsort(times, kind="stable")
    return SimpleNamespace(t_end=t_end, event_t=times[order], event_filament=fil[order],
                           event_alpha=alpha[order], alpha=np.array([a0]))


def test_q_settling_time_of_a_pair_that_locks_in_phase():
    """Filament 2 switches 0.125 after filament 1 (switches every 0.25, so alpha_1 alpha_2
    averages 0) until its last late switch at t = 4.875, then with it. A 1 T window starting
    at t averages -(fraction of it after 4.875), <= -0.5 from t = 4.375 on."""
    s1 = np.arange(0.25, 10.0, 0.25)
    s2 = np.where(s1 < 5.0, s1 + 0.125, s1)
    settle = _q_settling_time(_fake_pair(10.0, s1, s2))
    assert settle == pytest.approx(4.375, abs=0.01)
    never = _q_settling_time(_fake_pair(10.0, s1, s1 + 0.125))
    assert never is None


def test_report_has_a_row_per_preset_and_the_paper_last():
    pair = {"Q": 1.0, "omega1": 18.9, "omega2": 18.9, "in-phase from t": None}
    rows = [{"preset": n, "Sp(0.5)": 1.47 + i * 0.01, "Sp(3)": 4.63, "Sp ratio": 3.1,
             "waviness onset": 1.3, "euler dt limit": 1.5e-5 if i else 2.2e-5,
             "pairs": [pair] * len(PAIRS)} for i, n in enumerate(("literal", "spheres"))]
    text = markdown({"rows": rows, "paper": paper_row(), "grid": [0.5, 3.0],
                     "wall_seconds": 1.0, "load": "1.0"}, "stokesfil fidelity")
    table = [line for line in text.splitlines() if line.startswith("| ")]
    assert table[1].startswith("| `literal`") and table[2].startswith("| `spheres`")
    assert table[-1].startswith("| paper | 1.6 | 4.3 | 2.69 | 1.7")
    assert "Closest to the paper" in text and "Q +1.00; 18.9 / 18.9" in text
    assert "No reading in this table reproduces the paper's in-phase pair" in text


def test_a_model_row_is_labelled_with_its_model_and_n():
    """--hydrodynamics sbt adds the literal mechanics under sbt at MODEL_N: its own row,
    label and preset note, and its runs are built with that model and N."""
    from stokesfil.studies.fidelity.study import MODEL_N, _row_tasks, model_scene, row_name

    assert _row_tasks(["literal"], ("sbt", "stokeslets")) == [
        ("literal", ("stokeslets", 0)), ("literal", ("sbt", MODEL_N))]
    scene = model_scene("literal", 3.0, ("sbt", MODEL_N), (0.7, 0.49))
    assert (scene.hydrodynamics, scene.n_segments, scene.n_filaments) == ("sbt", MODEL_N, 2)
    assert model_scene("literal", 1.0, ("stokeslets", 0)).hydrodynamics == "stokeslets"
    pair = {"Q": 1.0, "omega1": 27.2, "omega2": 27.2, "in-phase from t": None}
    rows = [{"preset": "literal", **extra, "Sp(0.5)": 1.5, "Sp(3)": 5.1, "Sp ratio": 3.4,
             "waviness onset": 1.9, "euler dt limit": 1e-5, "pairs": [pair] * len(PAIRS)}
            for extra in ({}, {"hydrodynamics": "sbt", "N": MODEL_N})]
    assert [row_name(r) for r in rows] == ["literal", "literal + sbt"]
    text = markdown({"rows": rows, "paper": paper_row(), "grid": [0.5, 3.0],
                     "wall_seconds": 1.0, "load": "1.0"}, "stokesfil fidelity")
    assert f"| `literal + sbt` (N = {MODEL_N}) | 1.5 | 5.1 |" in text
    assert "the `literal` mechanics with the `sbt` hydrodynamic model" in text


def _summary(regions: dict[tuple[float, float], str], longer=None) -> dict:
    cells = [{"Mb": mb, "d": d, "mc_count": 20, "region": r} for (mb, d), r in regions.items()]
    return {"setting": {"T": 20.0}, "cells": cells, "longer_horizon_cells": [
        {"Mb": mb, "d": d, "mc_count": 20, "region": r, "T": 80.0}
        for (mb, d), r in (longer or {}).items()]}


def test_map_comparison_counts_areas_and_disagreements_cell_by_cell():
    """Two models on a 2 x 2 grid plus an extra d of one row (the figure-6c-d kind): every
    cell is compared, the area counts only the two-dimensional grid (0.1 x 0.2 a cell), a
    longer horizon replaces its cell, and the paper enters by its M_b band."""
    from stokesfil.studies.fidelity import maps

    a = {(2.0, 0.5): "anti-phase", (2.0, 0.6): "anti-phase", (2.0, 0.55): "anti-phase",
         (2.2, 0.5): "bistable", (2.2, 0.6): "anti-phase"}
    b = {**a, (2.2, 0.5): "anti-phase", (3.0, 0.5): "in-phase"}  # a cell only b has
    out = maps.compare({"x": _summary(a), "y": _summary(b, {(2.2, 0.5): "in-phase"})})
    at_t = out["horizons"]["paper's T"]
    assert len(at_t["cells"]) == 5 and len(at_t["grid"]) == 4
    assert at_t["cell_area"] == pytest.approx(0.02)
    assert at_t["areas"]["x"]["anti-phase"] == pytest.approx(0.06)
    assert at_t["areas"]["y"]["anti-phase"] == pytest.approx(0.08)
    assert at_t["differ"] == [(2.2, 0.5)]
    # at the longest horizon (2.2, 0.5) is at T = 80 for y and at 20 for x: left out
    assert out["horizons"]["longest"]["unequal_horizons"] == 1
    assert (2.2, 0.5) not in out["horizons"]["longest"]["regions"]["y"]
    assert [maps.paper_band(m) for m in (0.6, 2.2, 3.0)] == ["I, then A *", "B", "I"]
    text = "\n".join(maps.markdown(out, {"x": "dir_x", "y": "dir_y"}))
    assert "| 2.2 | B / A |   | A / A | B |" in text
    assert "Cells where the models disagree: 1 of 5: (M_b 2.2, d 0.5: bistable / anti-phase)" \
        in text


def test_fidelity_maps_option_refuses_a_directory_without_a_summary(tmp_path, capsys):
    from clihelpers import one_error_line, run_cli

    assert run_cli(["fidelity", "--report-only", "--maps", f"x={tmp_path}", f"y={tmp_path}",
                    "--out", str(tmp_path)]) == 2
    assert "--maps takes MODEL=DIR with DIR/pair_summary.json" in one_error_line(capsys)


@pytest.mark.slow
def test_chord_switch_removes_the_drift_of_omega_between_n_20_and_40():
    """At eps = 0.05 fixed, M_b = 1: literal omega moves by 3.2e-2 from N = 20 to 40, the
    chord switch (s* = 0.05) by 2.6e-3 (measured; asserted: under a fifth of the literal's,
    and literal's over 1e-2). At N = 80 neither converges (reports/fidelity.md)."""
    from stokesfil.studies.fidelity.n_cause import omega_series

    literal = omega_series("literal", (20, 40), eps=0.05)
    chord = omega_series("chord", (20, 40), eps=0.05, switch_arclength=0.05)
    assert literal["rows"][0]["omega"] == pytest.approx(chord["rows"][0]["omega"], rel=1e-9)
    assert literal["differences"][0] > 1e-2
    assert chord["differences"][0] < 0.2 * literal["differences"][0]
