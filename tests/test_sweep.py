"""Sweeps: grids, the store (kills, growth, refusals), executors (pool, dask, SIGKILL) and
the pair physics the sweep maps (mirror symmetry, far-apart pairs)."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from clihelpers import (
    alive,
    descendants,
    one_error_line,
    row_count,
    run_cli,
    skip_without_extra,
)

from stokesfil import observables as obs
from stokesfil.integrators import integrate, registry
from stokesfil.model.scene import pair_scene, single_scene
from stokesfil.sweep import Grid, Store, StoreError, get_kind, parse_values, run_sweep
from stokesfil.sweep.pair import SAMPLE_DT
from stokesfil.sweep.store import SCHEMA_VERSION

REPO = Path(__file__).resolve().parents[1]
#: tiny pair runs (milliseconds each) for the store and engine tests
TINY = {"N": (10,), "T": (0.6,), "Tstar": (0.3,)}
RESULT_KEYS = ("Q", "omega_1", "omega_2", "dphi_end", "steps", "rhs_evals")




def by_key(rows):
    return {r["key"]: r for r in rows}


#: a run repeated in another process agrees to round-off, but not always bit for bit: after
#: this process has run other tests (tests/test_kernels.py is enough) one pair run here took
#: 1044 RHS evaluations against 1040 in a fresh process, its end state differing in the last
#: digit; the adaptive controller then accepts one step differently. So values are compared
#: to 1e-9 and work counts to two steps of ros34pw2 (8 RHS evaluations) or 1 %.
VALUE_RTOL = 1e-9
WORK_RTOL = 0.01
WORK_ATOL = 8


def assert_same_results(rows_a, rows_b) -> None:
    """Same keys, one row each, equal parameters, results equal to round-off (the
    tolerances above); a result not measured (None) in one store is None in the other."""
    a, b = by_key(rows_a), by_key(rows_b)
    assert len(a) == len(rows_a) and len(b) == len(rows_b)
    assert set(a) == set(b)
    for key in a:
        assert a[key]["status"] == b[key]["status"] == "ok", (a[key]["error"], b[key]["error"])
        assert a[key]["params"] == b[key]["params"]
        for name in RESULT_KEYS:
            va, vb = a[key]["results"][name], b[key]["results"][name]
            if va is None or vb is None:
                # not measured (a tiny run may see fewer than two left switches on one CPU
                # and more on another): missing equals missing, never a number
                assert va is None and vb is None, (name, va, vb)
            elif isinstance(va, float):
                assert va == pytest.approx(vb, rel=VALUE_RTOL, abs=VALUE_RTOL), name
            else:
                assert va == pytest.approx(vb, rel=WORK_RTOL, abs=WORK_ATOL), name


# ---------------------------------------------------------------------------- grids

def test_ranges_include_stop_and_are_canonical():
    mb = get_kind("filament-pair").param("Mb")
    values = parse_values(mb, "0.6:3.0:0.2")
    assert len(values) == 13 and values[0] == 0.6 and values[-1] == 3.0
    assert values[6] == 1.8  # 0.6 + 6 * 0.2 = 1.8000000000000003 before rounding
    assert parse_values(mb, "3.0:0.6:-0.6") == (3.0, 2.4, 1.8, 1.2, 0.6)
    assert parse_values(mb, "1,2,1,0.5:0.5:1") == (1.0, 2.0, 0.5)


@pytest.mark.parametrize("argv, words", [
    (["--Mb", "3:1:0.2"], "wrong sign"),
    (["--Mb", "1:2:0"], "step 0"),
    (["--Mb", ""], "empty"),
    (["--Mb", "1,,2"], "empty"),
    (["--d", "0.4"], "(0.4, inf)"),
    (["--d", "0.3:0.8:0.1"], "(0.4, inf)"),
    (["--frobnicate", "1"], "unrecognized arguments: --frobnicate"),
    (["--N", "10.5"], "integer"),
    (["--mc", "-1"], "--mc"),
    (["--mc", "2", "--seed", "-1"], "--seed"),
    (["--Tstar", "30"], "--Tstar must be below --T"),
    (["--kind", "filament", "--d", "0.7"], "not a parameter of kind filament"),
])
def test_bad_grids_exit_2_with_one_line(tmp_path, capsys, argv, words):
    store = tmp_path / "s.sqlite"
    code = run_cli(["sweep", *argv, "--store", str(store), "--quiet"])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.out == ""
    assert len(captured.err.strip().splitlines()) == 1, captured.err
    assert words in captured.err
    assert not store.exists()


def test_store_path_must_be_sqlite(tmp_path, capsys):
    assert run_cli(["sweep", "--store", str(tmp_path / "s.db")]) == 2
    assert ".sqlite" in capsys.readouterr().err


def test_monte_carlo_draws_survive_a_grown_grid():
    small = Grid("filament-pair", {"Mb": (1.0, 2.0), **TINY}, mc=3, seed=1).points()
    grown = Grid("filament-pair", {"Mb": (1.0, 1.5, 2.0), **TINY}, mc=5, seed=1).points()
    other = Grid("filament-pair", {"Mb": (1.0, 2.0), **TINY}, mc=3, seed=2).points()
    assert len(small) == 2 * (1 + 3) and len(grown) == 3 * (1 + 5)
    assert {p.key for p in small} < {p.key for p in grown}
    assert not {p.key for p in small if p.mc_index is not None} & {p.key for p in other}
    draws = [p.params["dphi0"] for p in grown if p.mc_index is not None]
    assert all(-0.5 <= v < 0.5 for v in draws) and len(set(draws)) == len(draws)


def test_resolved_defaults_share_a_key_and_settings_change_it():
    from stokesfil.integrators.result import default_method

    integrator, rtol = default_method(2)  # the pair default and its tolerance
    plain = Grid("filament-pair", {}).points()[0]
    spelled = Grid("filament-pair", {"rtol": (rtol,), "atol": (rtol,), "eps": (0.05,),
                                     "Tstar": (15.0,), "theta": (0.15 * np.pi,)}).points()[0]
    assert plain.key == spelled.key
    assert plain.params["integrator"] == integrator and plain.params["rtol"] == rtol
    for change in ({"T": (21.0,)}, {"rtol": (rtol / 2,)}, {"N": (21,)},
                   {"integrator": ("rk4",)}):
        assert Grid("filament-pair", change).points()[0].key != plain.key


@pytest.mark.parametrize("method", ["scipy-lsoda", "cvode"])
def test_a_peer_runs_in_a_sweep_and_its_row_says_it_chose_no_first_step(tmp_path, method):
    """A peer (the library's own step control: dt None in its settings) is a grid value as
    a native method is: the run is stored ok with dt = None, and it is the run ``integrate``
    gives with the same method, tolerances and sampling (the same steps)."""
    skip_without_extra(registry.get(method).info.requires)
    grid = Grid("filament", {"integrator": (method,), "rtol": (1e-6,), "T": (1.0,),
                             "Mb": (2.0,)})
    point = grid.points()[0]
    assert point.params["dt"] is None and point.params["integrator"] == method
    path = tmp_path / "peer.sqlite"
    summary = run_sweep(grid, path, workers=0, progress=False, log=None)
    assert (summary.ok, summary.failed) == (1, 0)
    with Store(path) as db:
        row = db.rows()[0]
    assert row["status"] == "ok" and row["params"]["dt"] is None
    direct = integrate(single_scene(base_moment=2.0), method, 1.0, rtol=1e-6, atol=1e-6,
                       sample_dt=SAMPLE_DT)
    assert row["results"]["steps"] == direct.stats["steps"]


# ---------------------------------------------------------------------------- store

def _make_store(path: Path) -> None:
    grid = Grid("filament-pair", {"dphi0": (0.1, 0.2), **TINY})
    run_sweep(grid, path, workers=0, progress=False, log=None)


def _newer(path: Path) -> None:
    _make_store(path)
    with sqlite3.connect(path) as conn:
        conn.execute("UPDATE meta SET value = ? WHERE name = 'schema_version'",
                     (str(SCHEMA_VERSION + 1),))
    conn.close()


def _foreign(path: Path) -> None:
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE things (x INTEGER)")
        conn.execute("INSERT INTO things VALUES (1)")
    conn.close()


def _other_application(path: Path) -> None:
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT)")
        conn.execute("INSERT INTO meta VALUES ('application', 'someone-else')")
    conn.close()


def _truncated(path: Path) -> None:
    _make_store(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _garbled(path: Path) -> None:
    _make_store(path)
    data = bytearray(path.read_bytes())
    data[100:] = bytes((b * 7 + 13) % 256 for b in data[100:])
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("make, words", [
    (lambda p: p.write_text("Q,omega\n1,2\n"), "not an SQLite file"),
    (lambda p: p.write_bytes(b""), "not an SQLite file"),
    (_foreign, "not a sweep store"),
    (_other_application, "another application"),
    (_newer, "newer"),
    (_truncated, "truncated"),
    (_garbled, "corrupt"),
], ids=["text", "empty", "foreign-sqlite", "other-application", "newer-schema", "truncated",
        "garbled"])
def test_unusable_stores_are_refused_untouched(tmp_path, capsys, make, words):
    path = tmp_path / "store.sqlite"
    make(path)
    before = (path.read_bytes(), path.stat().st_mtime_ns)
    with pytest.raises(StoreError, match=words):
        Store(path)
    grid = Grid("filament-pair", {"dphi0": (0.3,), **TINY})
    with pytest.raises(StoreError):
        run_sweep(grid, path, workers=0, progress=False, log=None)
    assert run_cli(["sweep", "show", str(path)]) == 2
    assert run_cli(["sweep", "--dphi0", "0.3", "--N", "10", "--T", "0.6", "--workers", "0",
                    "--quiet", "--store", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(words in line for line in err), err
    assert (path.read_bytes(), path.stat().st_mtime_ns) == before


def test_grown_grid_reruns_nothing_it_has(tmp_path):
    path = tmp_path / "grow.sqlite"
    small = Grid("filament-pair", {"dphi0": (0.1, 0.3), **TINY}, mc=1, seed=3)
    first = run_sweep(small, path, workers=0, progress=False, log=None)
    assert (first.points, first.computed, first.skipped) == (3, 3, 0)
    rows_before = by_key(Store(path, readonly=True).rows())
    grown = Grid("filament-pair", {"Mb": (1.0, 1.5), "dphi0": (0.1, 0.3), **TINY}, mc=2,
                 seed=3)
    second = run_sweep(grown, path, workers=0, progress=False, log=None)
    assert (second.points, second.skipped, second.computed) == (6 + 2, 3, 5)
    rows_after = by_key(Store(path, readonly=True).rows())
    assert len(rows_after) == 8
    for key, row in rows_before.items():
        assert rows_after[key] == row  # reused, not rewritten
    again = run_sweep(grown, path, workers=0, progress=False, log=None)
    assert (again.skipped, again.computed) == (8, 0)


def test_merge_copies_what_a_store_lacks_and_replaces_its_failed_runs(tmp_path, capsys):
    """`sweep merge STORE SOURCE...`: rows STORE lacks are copied field for field, a failed
    row there gives way to an ok row of the same point, rows it has are kept; a second
    merge adds nothing; a store is not merged into itself, and a missing source is refused
    before STORE is touched."""
    first, second = tmp_path / "a.sqlite", tmp_path / "b.sqlite"
    failing = {"dphi0": (0.1,), "integrator": ("euler",), "dt": (0.05,), **TINY}
    run_sweep(Grid("filament-pair", {"dphi0": (0.1, 0.2), **TINY}), first, workers=0,
              progress=False, log=None)
    run_sweep(Grid("filament-pair", failing), first, workers=0, progress=False, log=None)
    run_sweep(Grid("filament-pair", {"dphi0": (0.2, 0.3), **TINY}), second, workers=0,
              progress=False, log=None)
    [point] = Grid("filament-pair", failing).points()
    with Store(second) as db:  # the same point, ok in the second store
        db.record(point, {"status": "ok", "results": {"Q": 0.5}, "model_version": "1",
                          "wall_seconds": 1.0}, "0", None)
    a, b = by_key(Store(first, readonly=True).rows()), by_key(Store(second, readonly=True).rows())
    assert len(a) == 3 and a[point.key]["status"] == "failed" and len(b) == 3
    assert run_cli(["sweep", "merge", str(first), str(second)]) == 0
    assert "1 added, 1 replacing failed runs, 1 already in" in capsys.readouterr().err
    merged = by_key(Store(first, readonly=True).rows())
    assert set(merged) == set(a) | set(b)
    for key, row in merged.items():  # kept where both have it ok, copied otherwise
        assert row == (a[key] if key in a and a[key]["status"] == "ok" else b[key])
    union = tmp_path / "union.sqlite"
    assert run_cli(["sweep", "merge", str(union), str(first), str(second)]) == 0
    assert by_key(Store(union, readonly=True).rows()) == merged  # a new store, same rows
    assert run_cli(["sweep", "merge", str(union), str(first)]) == 0
    assert "0 added, 0 replacing failed runs, 4 already in" in capsys.readouterr().err
    assert run_cli(["sweep", "merge", str(first), str(first)]) == 2
    assert "cannot merge store" in one_error_line(capsys)
    before = first.read_bytes()
    assert run_cli(["sweep", "merge", str(first), str(tmp_path / "missing.sqlite")]) == 2
    assert "does not exist" in one_error_line(capsys) and first.read_bytes() == before


def test_dry_run_counts_what_a_store_lacks(tmp_path, capsys):
    path = tmp_path / "dry.sqlite"
    _make_store(path)  # dphi0 = 0.1, 0.2
    before = path.read_bytes()
    assert run_cli(["sweep", "--dphi0", "0.1,0.2,0.3", "--N", "10", "--T", "0.6", "--Tstar",
                    "0.3", "--mc", "2", "--dry-run", "--store", str(path)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[-1] == f"5 runs in the grid, 2 in {path}, 3 to run"
    assert "dphi0: 0.1, 0.2, 0.3 (3 values)" in out
    assert path.read_bytes() == before


@pytest.mark.parametrize("spelling", [["--dphi0", "-0.5:0.5:0.25"], ["--dphi0=-0.5:0.5:0.25"],
                                      ["--dphi0", "-0.5,-0.25,0,0.25,0.5"]])
def test_a_grid_that_starts_negative_parses_as_typed(spelling, tmp_path, capsys):
    """argparse takes '-0.5:...' for an option; the plain spelling works as the = one."""
    path = tmp_path / "neg.sqlite"
    assert run_cli(["sweep", *spelling, "--N", "10", "--T", "0.6", "--dry-run", "--store",
                    str(path)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert "dphi0: -0.5, -0.25, 0, 0.25, 0.5 (5 values)" in out
    assert out[-1] == f"5 runs in the grid, 0 in {path}, 5 to run"


def test_failed_run_is_recorded_and_retried_on_request(tmp_path):
    path = tmp_path / "fail.sqlite"
    # explicit Euler at dt = 0.05 is far beyond its stability limit: the strain check stops it
    grid = Grid("filament-pair", {"dphi0": (0.1,), "integrator": ("euler", "ros34pw2"),
                                  "dt": (0.05,), **TINY})
    first = run_sweep(grid, path, workers=0, progress=False, log=None)
    assert (first.ok, first.failed) == (1, 1)
    rows = Store(path, readonly=True).rows()
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["params"]["integrator"] == "euler"
    assert "IntegrationError" in failed[0]["error"] and "\n" not in failed[0]["error"]
    kept = run_sweep(grid, path, workers=0, progress=False, log=None)
    assert (kept.computed, kept.kept_failed) == (0, 1)
    retried = run_sweep(grid, path, workers=0, progress=False, log=None, retry_failed=True)
    assert (retried.computed, retried.failed) == (1, 1)
    assert Store(path, readonly=True).count() == 2


def test_show_and_plot_read_a_store(tmp_path, capsys):
    path = tmp_path / "show.sqlite"
    _make_store(path)
    assert run_cli(["sweep", "show", str(path), "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 2 and {r["params"]["dphi0"] for r in rows} == {0.1, 0.2}
    assert run_cli(["sweep", "show", str(path), "--format", "csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 3 and "Q" in lines[0].split(",") and "dphi0" in lines[0].split(",")
    assert run_cli(["sweep", "show", str(path)]) == 0
    table = capsys.readouterr().out
    assert "dphi0" in table and "T=0.6" in table  # varying column, fixed settings line
    out = tmp_path / "figs"
    assert run_cli(["sweep", "plot", str(path), "--out", str(out)]) == 0
    assert any(p.suffix == ".png" and p.stat().st_size > 1000 for p in out.iterdir())


# ---------------------------------------------------------------------------- executors

@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigkill_mid_sweep_then_resume_matches_an_uninterrupted_sweep(tmp_path, capsys):
    grid_args = ["--Mb", "2", "--d", "0.7,0.9", "--dphi0", "0.1,0.2,0.3,0.4", "--T", "2",
                 "--Tstar", "1"]
    integrate(pair_scene(base_moment=2.0), "ros34pw2", 0.01)  # fill the compile cache first
    killed = tmp_path / "killed.sqlite"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "stokesfil", "sweep", *grid_args,
                             "--workers", "2", "--quiet", "--store", str(killed)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 600  # only a guard: a loaded CPU may take minutes
    while row_count(killed) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    workers = descendants(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
    assert workers, "the sweep had started no worker"
    deadline = time.monotonic() + 10
    while any(alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(p) for p in workers), "workers outlived the killed sweep"
    done = row_count(killed)
    assert 2 <= done < 8, f"kill landed after {done} of 8 runs"
    with Store(killed) as store:  # opens: no partial row, no corruption
        assert all(r["status"] == "ok" and "Q" in r["results"] for r in store.rows())
    assert run_cli(["sweep", *grid_args, "--workers", "2", "--quiet",
                    "--store", str(killed)]) == 0
    assert f"{done} already in" in capsys.readouterr().err
    whole = tmp_path / "whole.sqlite"
    assert run_cli(["sweep", *grid_args, "--workers", "0", "--quiet",
                    "--store", str(whole)]) == 0
    assert_same_results(Store(killed, readonly=True).rows(), Store(whole, readonly=True).rows())
    assert len(Store(killed, readonly=True).rows()) == 8


def test_dask_cluster_gives_the_rows_of_the_local_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
    grid = Grid("filament-pair", {"Mb": (1.0, 2.0), "dphi0": (0.2,), **TINY}, mc=1, seed=5)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        on_dask = run_sweep(grid, tmp_path / "dask.sqlite", client, progress=False, log=None)
    on_pool = run_sweep(grid, tmp_path / "pool.sqlite", workers=1, progress=False, log=None)
    assert on_dask.computed == on_pool.computed == 4
    assert (on_dask.executor, on_pool.executor) == ("dask", "process pool")
    assert_same_results(Store(tmp_path / "dask.sqlite", readonly=True).rows(),
                        Store(tmp_path / "pool.sqlite", readonly=True).rows())


# ---------------------------------------------------------------------------- pair physics

def test_mirror_image_pair_stays_mirrored_to_round_off():
    """dphi0 = 0.5: both straight, opposite alpha; filament 2 is filament 1 reflected
    about x = d / 2 at every sample, and Q = +1.

    Round-off breaks the mirror a little (d - x is not exact, and sums run over the nodes in
    one order), and the default bdf's block-Jacobi Newton iteration, which stops at 1 % of
    the error test, lets that grow most: 5.1e-12 by T = 10 when this was written, against
    3.8e-14 for dense Newton and 2.8e-15 for ros34pw2; a broken symmetry would be >= the
    tolerance (1e-5)."""
    d = 0.7
    result = integrate(pair_scene(separation=d, phase_difference=0.5, base_moment=1.0),
                       t_end=10.0)
    y = result.y.reshape(result.t.size, 2, 20, 2)
    assert np.max(np.abs(y[:, 1, :, 0] - (d - y[:, 0, :, 0]))) < 1e-10
    assert np.max(np.abs(y[:, 1, :, 1] - y[:, 0, :, 1])) < 1e-10
    np.testing.assert_array_equal(result.alpha[:, 0], -result.alpha[:, 1])
    assert result.event_t.size >= 16  # several beats, not a trivially short run
    assert obs.sync_order_parameter(result, 7.5) == pytest.approx(1.0, abs=1e-12)


def test_far_apart_pair_keeps_its_phase_difference_and_the_single_omega():
    """d = 20: the phase lag from the switch events drifts by < 1e-3 over T = 20 and both
    omegas are the single filament's to 1e-3. At rtol 1e-5 (measured: drift 2.3e-4); at
    1e-4, the pair default before the validation set chose 3.16e-6, the two omegas differ
    by 5e-4 but the phase lag drifts by 5.3e-3 (docs/methods.md)."""
    pair = integrate(pair_scene(separation=20.0, phase_difference=0.2, base_moment=1.0),
                     t_end=20.0, rtol=1e-5)
    single = integrate(single_scene(base_moment=1.0), t_end=20.0)
    times, lag = obs.event_phase_difference(pair)
    assert times.size >= 10
    assert abs(lag[-1] - lag[0]) < 1e-3
    omega = obs.frequency(single, 0, 15.0)
    for k in (0, 1):
        assert obs.frequency(pair, k, 15.0) == pytest.approx(omega, rel=1e-3)


def test_pair_run_draws_the_pair_figure(tmp_path, capsys):
    code = run_cli(["run", "--filaments", "2", "--Mb", "2", "--T", "1", "--Tstar", "0.5",
                    "--quiet", "--out", str(tmp_path)])
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "pair.png").stat().st_size > 1000
    assert (tmp_path / "beat.png").exists()


def test_snapshots_pick_the_four_phases_of_the_last_beat():
    from stokesfil.plotting.pair import snapshot_indices, wrapped_difference

    t = np.linspace(0.0, 2.0, 2001)
    phi1 = t % 1.0  # one beat per unit time
    idx = snapshot_indices(t, phi1, 1.0, 2.0)
    np.testing.assert_allclose(phi1[idx[1:]], [0.25, 0.5, 0.75], atol=1e-3)
    assert phi1[idx[0]] < 1e-3 or phi1[idx[0]] > 1 - 1e-3
    phi = np.stack([np.zeros(3), np.array([0.1, 0.6, 0.95])], axis=1)
    np.testing.assert_allclose(wrapped_difference(phi), [0.1, 0.4, 0.05])


def test_the_summary_lists_region_changes_between_horizons_and_drifting_q(tmp_path):
    """Synthetic rows of one cell at two horizons: in phase at T = 20 (Monte Carlo Q near
    -1), anti-phase at T = 80: the summary lists the cell as changed, and counts the runs
    whose Q over the window's third and fourth quarters differ by more than 0.1 (rows
    without those quarters are counted apart, not as steady)."""
    from stokesfil.sweep.figures import pair_sweep_figures

    def row(t_end, q, index, quarters):
        params = {"Mb": 1.0, "d": 0.7, "dphi0": 0.1 * index, "T": t_end,
                  "Tstar": 0.75 * t_end, "N": 20, "K": 5000.0, "eps": 0.05,
                  "integrator": "bdf", "rtol": 1e-4}
        results = {"Q": q, "omega_1": 0.5, "omega_2": 0.5}
        if quarters is not None:
            results.update(Q_q3=quarters[0], Q_q4=quarters[1])
        return {"kind": "filament-pair", "status": "ok", "params": params,
                "results": results, "mc_index": index, "wall_seconds": 1.0}

    rows = [row(20.0, -0.95 + 0.01 * i, i, (-0.6, -0.9) if i < 2 else None)
            for i in range(4)]
    rows += [row(80.0, 0.97 - 0.01 * i, i, (0.96, 0.97)) for i in range(4)]
    # a longer horizon still being computed (2 of its 4 draws): left out, and listed
    rows += [row(120.0, -0.9, i, (-0.9, -0.9)) for i in range(2)]
    pair_sweep_figures(rows, tmp_path)
    summary = json.loads((tmp_path / "pair_summary.json").read_text())
    assert summary["incomplete_longer_cells"] == [{"Mb": 1.0, "d": 0.7, "T": 120.0,
                                                   "tried": 2, "of": 4}]
    assert summary["region_changes"] == [{"Mb": 1.0, "d": 0.7, "region_at_T": "in-phase",
                                          "T": 80.0, "region_at_longest_T": "anti-phase"}]
    drift = {d["T"]: d for d in summary["q_drift"]}
    assert drift[20.0] == {"T": 20.0, "runs": 4, "runs_with_quarters": 2, "drifting": 2,
                           "share_drifting": 1.0}
    assert drift[80.0]["drifting"] == 0 and drift[80.0]["runs_with_quarters"] == 4


@pytest.mark.parametrize("model", ["rft", "sbt"])
def test_a_slender_models_setting_has_no_eps_because_its_rhs_never_reads_it(model):
    """The sweep stores eps = 1/N for every row, but a slender-body model regularizes by its
    radius: the RHS is the same bit for bit at another eps, so the figures' setting leaves
    eps out for those models (N = 40 and 60 rows then combine under --per-row N) and keeps
    it for the Stokeslet model, where it matters."""
    from stokesfil.model.system import make_system_work, system_rhs
    from stokesfil.sweep.figures import setting_of

    rhs = []
    for eps in (1 / 20, 1 / 30):
        # (rft has no coupling between filaments: a pair of it must say so)
        scene = pair_scene(0.7, 0.3, 2.0, n_segments=10, hydrodynamics=model, eps=eps,
                           coupled=model != "rft")
        system = scene.system()
        y, alpha = scene.initial_state()
        out = np.empty_like(y)
        system_rhs(system, make_system_work(system), alpha, np.ascontiguousarray(y), out)
        rhs.append(out)
    assert np.array_equal(rhs[0], rhs[1])
    params = {"Mb": 2.0, "d": 0.7, "dphi0": 0.1, "K": 5000.0, "T": 20.0, "rtol": 1e-4}
    assert setting_of({**params, "hydrodynamics": model, "eps": 0.025}) == \
        setting_of({**params, "hydrodynamics": model, "eps": 1 / 60})
    assert setting_of({**params, "hydrodynamics": "stokeslets", "eps": 0.025}) != \
        setting_of({**params, "hydrodynamics": "stokeslets", "eps": 1 / 60})
    # the single-filament rows of such a store match its pairs (figure 7, omega ratios)
    from stokesfil.sweep.cli import per_row
    from stokesfil.sweep.figures import main_setting, single_omegas

    common = {"K": 5000.0, "T": 20.0, "rtol": 1e-4, "hydrodynamics": model}
    rows = [{"kind": kind, "status": "ok", "mc_index": None, "params": {**p, **common},
             "results": results}
            for n, mb in ((40, 2.0), (60, 2.2))
            for kind, p, results in (
                ("filament-pair", {"Mb": mb, "d": 0.7, "dphi0": 0.1, "N": n, "eps": 1 / n,
                                   "coupled": True}, {"Q": 1.0}),
                ("filament", {"Mb": mb, "N": n, "eps": 1 / n}, {"omega": mb + 3.0}))]
    merged = per_row(rows, ["N"])
    assert single_omegas(merged, main_setting(merged)) == {2.0: 5.0, 2.2: 5.2}


def test_plot_per_row_combines_rows_that_differ_only_in_n_and_states_n_per_row(tmp_path):
    """`sweep plot --per-row N`: rows at N = 40 (M_b 2) and N = 60 (M_b 2.2, 2.4) form one
    setting, the summary and the figures' note give N per M_b row; without it the most
    common N alone is drawn."""
    from stokesfil.sweep.cli import per_row
    from stokesfil.sweep.figures import (
        left_out_note,
        pair_sweep_figures,
        per_row_text,
        per_row_values,
    )

    def row(mb, n, index):
        params = {"Mb": mb, "d": 0.7, "dphi0": 0.1 * index, "T": 20.0, "Tstar": 15.0,
                  "N": n, "K": 5000.0, "eps": 0.05, "integrator": "bdf", "rtol": 1e-4}
        return {"kind": "filament-pair", "status": "ok", "params": params,
                "results": {"Q": 1.0, "omega_1": 5.0, "omega_2": 5.0}, "mc_index": index,
                "wall_seconds": 1.0}

    rows = [row(2.0, 40, i) for i in range(3)] + [row(mb, 60, i) for mb in (2.2, 2.4)
                                                  for i in range(3)]
    for sub in ("plain", "merged"):
        (tmp_path / sub).mkdir()
    pair_sweep_figures(rows, tmp_path / "plain")
    plain = json.loads((tmp_path / "plain" / "pair_summary.json").read_text())
    assert plain["setting"]["N"] == 60 and {c["Mb"] for c in plain["cells"]} == {2.2, 2.4}
    merged = per_row(rows, ["N"])
    assert "N" not in merged[0]["params"] and merged[0]["per_row"] == {"N": 40}
    pair_sweep_figures(merged, tmp_path / "merged")
    summary = json.loads((tmp_path / "merged" / "pair_summary.json").read_text())
    assert {c["Mb"] for c in summary["cells"]} == {2.0, 2.2, 2.4}
    assert summary["per_row"] == {"N": {"2": [40], "2.2": [60], "2.4": [60]}}
    assert per_row_text(per_row_values(merged)) == "N = 40 (M_b 2), 60 (M_b 2.2 .. 2.4)"
    # a failed row and one of another integrator setting are left out, and the note that
    # says so states N per row (the merged rows have no N of their own)
    failed = {**row(2.2, 60, 3), "status": "failed", "results": {}}
    other = row(2.4, 60, 4)
    other["params"]["rtol"] = 1e-6
    note = left_out_note(per_row(rows + [failed, other], ["N"]), summary["setting"])
    assert note.startswith("left out 2 of 11 filament-pair rows: 1 failed; 1 of another "
                           "setting (N = 40 (M_b 2), 60 (M_b 2.2 .. 2.4), K = 5000"), note
    assert "rtol 1e-06" in note and note.endswith("bdf, rtol 0.0001")
