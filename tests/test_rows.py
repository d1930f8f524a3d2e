"""Rows of filaments: the scene, its observables (event-phase lags, wave number, Kuramoto
order parameter, lock time) and a short run through the CLI."""

from __future__ import annotations

import json

import numba
import numpy as np
import pytest
from clihelpers import one_error_line, run_cli

from stokesfil import problem
from stokesfil.errors import ParameterError
from stokesfil.integrators import integrate, registry
from stokesfil.integrators.rosenbrock import RosenbrockW
from stokesfil.kernels.mobility import AllPairs, Blakelet, ThreadedPairs, planar_mobility_product
from stokesfil.model.scene import pair_scene, row_scene, scene_to_json
from stokesfil.observables import left_switch_times
from stokesfil.observables.row import circular_spread, event_phases, phase_lag, row_observables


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
    (["--filaments", "2", "--threads", "0"], "threads must be an integer in [1, "),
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


def test_the_locked_lag_of_a_pair_is_its_circular_mean_and_a_drifting_lag_is_not_locked():
    """Filament 2 switches 0.3 of a period after filament 1: lag -0.3 (it lags), spread 0,
    locked from the start; a lag straddling +-0.5 averages on the circle (not to 0); two
    frequencies drift and are not locked; one switch in the window is not measured."""
    one = np.arange(0.0, 20.0, 1.0)
    lag = phase_lag(one, one + 0.3, 10.0, 20.0)
    assert lag["lag_mean"] == pytest.approx(-0.3, abs=1e-12) and lag["lag_spread"] < 1e-6
    assert lag["lag_locked"] is True and lag["lag_locked_from_t"] <= 10.0
    assert lag["lag_note"] is None and lag["lag_drift"] == pytest.approx(0.0, abs=1e-12)
    anti = phase_lag(one, one + 0.5, 10.0, 20.0)
    assert abs(anti["lag_mean"]) == pytest.approx(0.5, abs=1e-9)
    # a lag alternating between +0.45 and -0.45: its circular mean is -0.5, not 0
    wobble = phase_lag(one, one + np.where(np.arange(one.size) % 2, 0.45, 0.55), 10.0, 20.0)
    assert abs(wobble["lag_mean"]) == pytest.approx(0.5, abs=0.01)
    drift = phase_lag(one, np.arange(0.0, 20.0, 0.93), 10.0, 20.0)
    assert drift["lag_locked"] is False and abs(drift["lag_drift"]) > 0.02
    none = phase_lag(one, np.array([3.0, 12.0]), 10.0, 20.0)
    assert none["lag_mean"] is None and none["lag_locked"] is None
    assert none["lag_note"].startswith("lag not measured")
    assert circular_spread(np.array([0.1, 0.1])) == pytest.approx(0.0, abs=1e-7)
    assert circular_spread(np.array([0.0, 0.25, 0.5, 0.75])) > 1.0  # evenly spread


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


def test_a_mirror_symmetric_row_stays_mirrored_to_round_off():
    """Four filaments, the last two the mirror images of the first two about the row's
    middle (x -> 3 d - x, opposite alpha): the run keeps the mirror to round-off (measured
    4e-15 over 146 switches to T = 3 when this was written), through the simultaneous
    switches of mirror partners; a broken symmetry would be >= the tolerance."""
    d, n_nodes = 0.9, 20
    scene = row_scene(4, d, phases=[0.0, 0.3, 0.8, 0.5], base_moment=2.0).validate()
    y0, alpha0 = (np.array(a, dtype=float) for a in scene.initial_state())
    nodes = y0.reshape(4, n_nodes, 2)
    span = scene.filaments[-1].base_x
    for k in (0, 1):  # filament 3 - k is filament k reflected, exactly
        nodes[3 - k, :, 0] = span - nodes[k, :, 0]
        nodes[3 - k, :, 1] = nodes[k, :, 1]
        alpha0[3 - k] = -alpha0[k]
    result = integrate(scene, t_end=3.0, y0=nodes.reshape(-1), alpha0=alpha0)
    y = result.y.reshape(result.t.size, 4, n_nodes, 2)
    for k in (0, 1):
        assert np.max(np.abs(y[:, 3 - k, :, 0] - (span - y[:, k, :, 0]))) < 1e-10
        assert np.max(np.abs(y[:, 3 - k, :, 1] - y[:, k, :, 1])) < 1e-10
        np.testing.assert_array_equal(result.alpha[:, 3 - k], -result.alpha[:, k])
    assert result.event_t.size >= 100


def test_a_far_apart_row_keeps_its_initial_lags():
    """d = 20: every neighbour lag from the switch events drifts by < 1e-3 over T = 20 (the
    far pair's bound, tests/test_sweep.py) at rtol 1e-5 (measured 7.1e-4; the same row at
    d = 0.9 drifts by 0.18)."""
    scene = row_scene(3, 20.0, phases=[0.0, 0.2, 0.45], base_moment=1.0)
    result = integrate(scene, t_end=20.0, rtol=1e-5)
    switches = [left_switch_times(result, k) for k in range(3)]
    assert min(s.size for s in switches) >= 10
    t = np.linspace(max(s[0] for s in switches), min(s[-1] for s in switches), 200)
    lags = np.diff(event_phases(t, switches), axis=1)
    assert np.max(np.abs(lags - lags[0])) < 1e-3


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two threads")
def test_a_threaded_product_is_the_serial_one_to_round_off():
    """threads = 2 splits the mobility product's target nodes over two threads. Each node's
    sum runs over the same j, but the two compiled loops may vectorize it differently, so
    the product agrees with the serial one to round-off (1e-13 relative), not to the bit.
    The scene's key does not change."""
    serial = row_scene(4, 0.7, 0.1, 2.0)
    threaded = row_scene(4, 0.7, 0.1, 2.0, threads=2)
    assert type(threaded.system().coupling).__name__ == "ThreadedPairs"
    assert scene_to_json(serial) == scene_to_json(threaded)
    rng = np.random.default_rng(4)
    pos = np.ascontiguousarray(np.c_[rng.uniform(0.0, 3.0, 84), rng.uniform(0.0, 1.0, 84)])
    force = np.ascontiguousarray(rng.standard_normal((84, 2)))
    one, two = np.empty_like(force), np.empty_like(force)
    planar_mobility_product(Blakelet(), AllPairs(), pos, force, 0.05, 21, one)
    planar_mobility_product(Blakelet(), ThreadedPairs(2), pos, force, 0.05, 21, two)
    assert np.allclose(one, two, rtol=1e-13, atol=1e-13 * np.abs(one).max())


@pytest.mark.slow  # compiles a driver loop of its own for the threaded scene (~100 s)
@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two threads")
def test_a_threaded_run_agrees_with_the_serial_run_to_round_off():
    """A run of the threaded scene (a loop of its own, which a fresh compile once gave 12
    event-location trials against 11) agrees with the serial run to round-off: the same
    switch events at the same times and the same state, to 1e-9."""
    a = integrate(row_scene(4, 0.7, 0.1, 2.0), "bdf", 0.05, rtol=1e-6)
    b = integrate(row_scene(4, 0.7, 0.1, 2.0, threads=2), "bdf", 0.05, rtol=1e-6)
    assert a.event_t.size == b.event_t.size > 0
    assert np.abs(a.event_t - b.event_t).max() < 1e-9
    assert np.array_equal(a.event_filament, b.event_filament)
    assert np.abs(a.y[-1] - b.y[-1]).max() < 1e-9


def test_rosenbrock_w_is_block_diagonal_from_three_filaments_and_agrees_with_the_dense_w():
    """A W-method keeps its order for any A, so on rows W leaves out the coupling between
    filaments (one LU per filament block); pairs keep the dense W. The row of 3 with the
    block W switches at the dense W's times to within the runs' own errors, with at most
    10 % more steps (measured when this was written, rtol 1e-6, 21 switches: 7.2e-5 apart,
    and 5.5e-5 and 1.2e-4 from bdf at rtol 1e-10; 751 steps against 711; the bound is
    3e-4)."""
    ros = registry.get("ros34pw2")
    pair, row = pair_scene(0.7, 0.49, 2.0), row_scene(3, 0.7, 0.1, 2.0)
    for scene, parts in ((pair, 1), (row, 3)):
        system = scene.system()
        n = int(scene.initial_state()[0].size)
        work = ros.make_workspace(n, problem.jacobian_blocks(system, n))
        assert work.blocks.size - 1 == parts
    dense = RosenbrockW(ros.info)
    dense.min_blocks = None
    by_blocks = integrate(row, ros, 0.6, rtol=1e-6)
    whole = integrate(row, dense, 0.6, rtol=1e-6)
    assert by_blocks.event_t.size == whole.event_t.size > 10
    np.testing.assert_array_equal(by_blocks.event_filament, whole.event_filament)
    np.testing.assert_allclose(by_blocks.event_t, whole.event_t, rtol=0, atol=3e-4)
    assert by_blocks.stats["steps"] < 1.1 * whole.stats["steps"]
