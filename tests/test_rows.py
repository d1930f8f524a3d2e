"""Rows of filaments: the scene, its observables (event-phase lags, wave number, Kuramoto
order parameter, lock time) and a short run through the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from clihelpers import one_error_line, run_cli

from stokesfil.errors import ParameterError
from stokesfil.model.scene import pair_scene, row_scene
from stokesfil.observables.row import event_phases, row_observables


def test_row_scene_places_filaments_d_apart_each_dphi0_ahead():
    scene = row_scene(5, separation=0.8, phase_difference=0.1, base_moment=2.0).validate()
    assert [f.base_x for f in scene.filaments] == pytest.approx([0.0, 0.8, 1.6, 2.4, 3.2])
    assert [f.phase for f in scene.filaments] == pytest.approx([0.25, 0.35, 0.45, 0.55, 0.65])
    assert scene.system().n_filaments == 5 and scene.needs_coupling
    # the pair is the row of two, field for field
    assert row_scene(2, 0.7, 0.49) == pair_scene(0.7, 0.49)
    random = row_scene(3, phases=[0.0, 0.3, -0.2])
    assert [f.phase for f in random.filaments] == pytest.approx([0.25, 0.55, 0.05])
    with pytest.raises(ParameterError, match="filaments must be an integer in \\[1, 64\\]"):
        row_scene(65)
    with pytest.raises(ParameterError, match="phases must have 3 entries"):
        row_scene(3, phases=[0.0, 0.1])


@pytest.mark.parametrize("argv, message", [
    (["--filaments", "0"], "filaments must be an integer in [1, 64], got 0"),
    (["--filaments", "65"], "filaments must be an integer in [1, 64], got 65"),
    (["--filaments", "4", "--d", "0.3"], "d must be in (0.4, inf), got 0.3"),
    (["--d", "0.7"], "--d and --dphi0 need --filaments 2 or more"),
])
def test_bad_rows_are_one_line_refusals(argv, message, tmp_path, capsys):
    assert run_cli(["run", *argv, "--T", "0.1", "--out", str(tmp_path / "o")]) == 2
    assert message in one_error_line(capsys)


def test_a_metachronal_wave_is_measured_from_the_switch_times():
    """Filament k switches 0.2 later than filament k - 1, bases 0.5 apart: lags -0.2, a
    wave of 0.4 cycles per l travelling towards +x, five phases evenly spread (R ~ 0)."""
    switches = [np.arange(0.0, 20.0, 1.0) + 0.2 * k for k in range(5)]
    row = row_observables(switches, 0.5 * np.arange(5), 10.0, 20.0)
    assert row["neighbour_lags"] == pytest.approx([-0.2] * 4, abs=1e-12)
    assert row["wave_number"] == pytest.approx(0.4) and row["wave_direction"] == "+x"
    assert row["wavelength"] == pytest.approx(2.5) and row["wave_number_spread"] < 1e-12
    assert row["kuramoto_mean"] < 1e-9 and row["locked_from_t"] <= 10.0
    # in phase: no wave, R = 1; a row listed out of x order is sorted by its bases
    same = row_observables([np.arange(0.0, 20.0, 1.0)] * 3, np.array([1.0, 0.0, 2.0]), 5, 20)
    assert same["wave_direction"] == "none (in phase)" and same["kuramoto_mean"] == 1.0
    assert same["filament_order"] == [1, 0, 2]


def test_lags_that_keep_drifting_never_lock_and_too_few_switches_are_not_measured():
    slow = np.arange(0.0, 20.0, 1.0)
    fast = np.arange(0.0, 20.0, 0.9)  # a different frequency: the lag never settles
    row = row_observables([slow, fast, slow], np.arange(3.0), 5.0, 20.0)
    assert row["locked_from_t"] is None and max(row["neighbour_lag_drift"]) > 0.1
    one = row_observables([slow, np.array([3.0]), slow], np.arange(3.0), 5.0, 20.0)
    assert one["note"].startswith("not measured")
    phi = event_phases(np.array([0.5, 1.5, 2.5]), [np.array([1.0, 2.0])])
    assert np.isnan(phi[0, 0]) and phi[1, 0] == pytest.approx(0.5) and np.isnan(phi[2, 0])


def test_a_row_run_writes_its_wave_and_its_figure(tmp_path):
    out = tmp_path / "row"
    assert run_cli(["run", "--filaments", "3", "--Mb", "3", "--d", "0.8", "--dphi0", "0.1",
                    "--T", "1", "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    row = summary["row"]
    assert len(summary["omega"]) == 3 and len(row["neighbour_lags"]) == 2
    assert all(-0.5 <= lag < 0.5 for lag in row["neighbour_lags"])
    assert 0.0 <= row["kuramoto_mean"] <= 1.0 and row["wave_direction"] in ("+x", "-x",
                                                                           "none (in phase)")
    assert (out / "row.png").stat().st_size > 10_000 and "row.png" in summary["files"]


def test_the_row_sweep_kind_stores_the_wave_of_each_start(tmp_path):
    from stokesfil.sweep import Grid, Store, run_sweep
    from stokesfil.sweep.pair import start_phases

    grid = Grid("filament-row", {"filaments": (3,), "Mb": (3.0,), "d": (0.8,),
                                 "start_seed": (0, 1), "T": (0.6,)})
    store = tmp_path / "rows.sqlite"
    summary = run_sweep(grid, store, workers=0, progress=False, log=None)
    assert summary.ok == 2 and summary.failed == 0
    rows = Store(store, readonly=True).rows("filament-row")
    assert sorted(r["params"]["start_seed"] for r in rows) == [0, 1]
    for r in rows:
        assert r["params"]["dphi0"] == 0.0  # not read with a seed: one key per computation
        assert -1.0 / 0.8 <= r["results"]["wave_number"] <= 1.0 / 0.8
        assert 0.0 <= r["results"]["kuramoto"] <= 1.0 and len(r["results"]["neighbour_lags"]) == 2
    from stokesfil.sweep.row import row_sweep_figure

    (figure,) = row_sweep_figure(Store(store, readonly=True).rows(), tmp_path)
    assert figure.name == "rows_wave.png" and figure.stat().st_size > 10_000
    first, second = start_phases(3, 0), start_phases(3, 1)
    assert first[0] == second[0] == 0.0 and not np.allclose(first, second)
    assert start_phases(3, None) is None
