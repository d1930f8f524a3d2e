"""Presets (stokesfil.model.presets): the registry, ``stokesfil presets``, ``--preset`` and the
scene-file ``preset`` key, what each preset changes, and the midpoint-Stokeslet system."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from clihelpers import run_cli

from stokesfil.kernels.mobility import mobility_matrix
from stokesfil.model import presets
from stokesfil.model.midpoint import (
    MidpointPlanarSystem,
    make_midpoint_work,
    midpoint_rhs,
    midpoint_rhs_and_jacobian,
)
from stokesfil.model.scene import load_scene_file, pair_scene, single_scene
from stokesfil.model.starts import prepare
from stokesfil.model.system import make_system_work, system_forces


def test_every_preset_names_its_source_and_changes():
    assert presets.DEFAULT_PRESET == "literal"
    for name in ("literal", "midpoint-stokeslets", "spheres", "euler-paper-step",
                 "limit-cycle-start"):
        p = presets.get(name)
        assert p.name == name
        assert len(p.description) > 20 and len(p.source) > 20 and p.changes


def test_presets_command_lists_every_preset(capsys):
    assert run_cli(["presets", "--long"]) == 0
    out = capsys.readouterr().out
    for name, p in presets.PRESETS.items():
        assert name in out
        assert p.description.split()[0] in out
    assert "reads:" in out and "changes:" in out


def test_unknown_preset_is_one_line_error(capsys, tmp_path):
    code = run_cli(["run", "--preset", "nope", "--T", "0.1", "--quiet", "--out",
                    str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "preset must be one of literal" in err


def test_spheres_resolves_with_n_and_flags_override():
    p = presets.get("spheres")
    assert p.scene_overrides(40) == {"eps": 0.5 / 40, "base_height": 0.5 / 40,
                                     "preset": "spheres"}
    scene = single_scene(1.0, **p.scene_overrides(20))
    assert scene.regularization == pytest.approx(0.025)
    assert scene.base_height == pytest.approx(0.025)
    y0, _ = scene.initial_state()
    assert y0[1] == pytest.approx(0.025 + 0.05)  # node 1 one segment above the lifted base


def test_scene_file_preset_key_file_keys_and_flag(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[scene]\npreset = "spheres"\nN = 10\n\n[[filament]]\nMb = 2.0\n')
    scene, run = load_scene_file(path)
    assert scene.preset == "spheres" and scene.regularization == pytest.approx(0.05)
    assert scene.base_height == pytest.approx(0.05) and run == {}
    path.write_text('[scene]\npreset = "spheres"\neps = 0.08\n[[filament]]\n')
    scene, _ = load_scene_file(path)
    assert scene.regularization == 0.08 and scene.base_height == pytest.approx(0.025)
    scene, run = load_scene_file(path, "euler-paper-step")  # the --preset flag wins
    assert scene.preset == "euler-paper-step" and scene.stiffness == 3500.0
    assert run == {"integrator": "euler", "dt": 2e-5, "events": "step-end"}
    path.write_text('[scene]\npreset = "bogus"\n[[filament]]\n')
    with pytest.raises(Exception, match="preset must be one of"):
        load_scene_file(path)


# a short scene per preset through `stokesfil run`; limit-cycle-start at M_b = 3 (period
# 0.05 T) so that its single-filament limit-cycle run is short
PRESET_RUNS = {
    "literal": ["--T", "0.3"],
    "midpoint-stokeslets": ["--T", "0.3"],
    "spheres": ["--T", "0.3"],
    "euler-paper-step": ["--T", "0.2"],
    "convergent": ["--T", "0.3"],
    "limit-cycle-start": ["--T", "0.1", "--Mb", "3", "--filaments", "2", "--Tstar", "0.05"],
}


#: the midpoint-Stokeslet system is a kind of problem of its own, so its run compiles a
#: loop that no other default test needs (40 s on a cold cache, 2-core AMD EPYC): it runs
#: with the slow marker; its RHS and Jacobian are checked directly below
_OWN_LOOP = ("midpoint-stokeslets",)


@pytest.mark.parametrize("name", [
    pytest.param(n, marks=pytest.mark.slow) if n in _OWN_LOOP else n for n in PRESET_RUNS])
def test_preset_runs_and_is_recorded_in_summary(name, tmp_path, capsys):
    code = run_cli(["run", "--preset", name, "--quiet", "--out", str(tmp_path),
                    *PRESET_RUNS[name]])
    assert code == 0, capsys.readouterr().err
    summary = json.loads((tmp_path / "summary.json").read_text())
    p = presets.get(name)
    assert summary["status"] == "ok"
    assert summary["scene"]["preset"] == name
    record = summary["scene"]["preset_parameters"]
    assert record["name"] == name and record["changes"] == p.changes
    assert record["run"] == p.run and record["scene"] == p.scene
    if p.eps_per_ds is not None:
        assert summary["scene"]["eps_used"] == pytest.approx(p.eps_per_ds / 20)
    for key, value in p.run.items():
        assert summary[key if key != "integrator" else "integrator"] == value
    if name == "limit-cycle-start":
        second = summary["scene"]["filaments"][1]["segment_angles"]
        assert second is not None and len(second) == 20
        assert summary["scene"]["filaments"][0]["segment_angles"] is None
    assert summary["length_error_max"] < 0.02


def test_explicit_flag_overrides_preset(tmp_path, capsys):
    code = run_cli(["run", "--preset", "euler-paper-step", "--K", "3000", "--dt", "1e-5",
                    "--T", "0.05", "--quiet", "--out", str(tmp_path)])
    assert code == 0, capsys.readouterr().err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["scene"]["stiffness"] == 3000.0 and summary["dt"] == 1e-5
    assert summary["integrator"] == "euler" and summary["events"] == "step-end"


def test_limit_cycle_start_keeps_phase_difference_and_bends_filament_2():
    """Filament 2 starts from a beat shape (curved: its segment angles spread by more than
    0.05 rad at M_b = 3) with the base angle of its phase, so dphi(0) is unchanged."""
    opts = presets.get("limit-cycle-start").scene_overrides(20)
    plain = pair_scene(0.7, 0.3, 3.0, **opts)
    shaped = prepare(plain)
    angles = np.array(shaped.filaments[1].segment_angles)
    tilt, alpha = plain.filaments[1].initial_tilt_alpha()
    assert angles[0] == pytest.approx(tilt, abs=1e-12)
    assert np.ptp(angles) > 0.05
    assert shaped.filaments[0] == plain.filaments[0]
    y0, _ = shaped.initial_state()
    nodes = y0.reshape(2, 20, 2)[1]
    lengths = np.hypot(*np.diff(np.vstack([[0.7, 0.0], nodes]), axis=0).T)
    np.testing.assert_allclose(lengths, 0.05, rtol=1e-12)


def midpoint_state(filaments: int):
    scene = (single_scene(1.5, stokeslets="midpoints") if filaments == 1 else
             pair_scene(0.7, 0.3, 1.5, stokeslets="midpoints"))
    y0, alpha = scene.initial_state()
    rng = np.random.default_rng(3)
    return scene, alpha, y0 + 1e-3 * rng.standard_normal(y0.size)


@pytest.mark.parametrize("filaments", [1, 2])
def test_midpoint_rhs_is_midpoint_mobility_times_node_forces(filaments):
    """dr_n/dt = sum_m S(c_n, c_m) f_m with c_n = (r_{n-1} + r_n)/2 and the literal node
    forces; the Jacobian returned with it is M(c) J_f (FD of the forces, step 1e-6)."""
    scene, alpha, y = midpoint_state(filaments)
    system = scene.system()
    assert isinstance(system, MidpointPlanarSystem)
    n = scene.n_segments
    nodes = y.reshape(filaments, n, 2)
    base = np.array([[f.base_x, 0.0] for f in scene.filaments])[:, None, :]
    full = np.concatenate([base, nodes], axis=1)
    mids = 0.5 * (full[:, :-1] + full[:, 1:])
    mob = mobility_matrix(mids.reshape(-1, 2), system.eps, nodes_per_group=n)

    def forces(v):
        work = make_system_work(system)
        system_forces(system, work, alpha, np.ascontiguousarray(v))
        return work.forces.ravel().copy()

    expected = mob @ forces(y)
    out = np.empty_like(y)
    midpoint_rhs(system, make_midpoint_work(system), alpha, y, out)
    assert np.abs(out - expected).max() <= 1e-12 * np.abs(expected).max()
    f_out, jac = np.empty_like(y), np.empty((y.size, y.size))
    midpoint_rhs_and_jacobian(system, make_midpoint_work(system), alpha, y, f_out, jac)
    assert np.abs(f_out - expected).max() <= 1e-12 * np.abs(expected).max()
    step = 1e-6
    fd = np.empty((y.size, y.size))
    for j in range(y.size):
        p, m = y.copy(), y.copy()
        p[j] += step
        m[j] -= step
        fd[:, j] = (forces(p) - forces(m)) / (2 * step)
    assert np.abs(jac - mob @ fd).max() <= 1e-6 * np.abs(jac).max()


def test_sweep_preset_sets_parameters_left_at_defaults():
    from stokesfil.sweep.kinds import get_kind
    from stokesfil.sweep.pair import _scene, resolve_common

    params = {**get_kind("filament-pair").defaults(), "preset": "euler-paper-step"}
    p = resolve_common(params)
    assert (p["K"], p["integrator"], p["dt"], p["events"]) == (3500.0, "euler", 2e-5,
                                                                "step-end")
    p = resolve_common({**params, "K": 4000.0, "integrator": "rk4"})
    assert p["K"] == 4000.0 and p["integrator"] == "rk4"  # explicit values win
    scene = _scene(resolve_common({**params, "preset": "spheres", "N": 10}))
    assert scene.preset == "spheres" and scene.base_height == pytest.approx(0.05)
    assert scene.regularization == pytest.approx(0.05)


def test_the_literal_preset_keeps_the_run_keys_of_stores_made_before_presets(tmp_path):
    """reports/sweep/fig6a_workers1.sqlite was filled before the preset parameter existed;
    the figure-6a grid must still find every one of its 52 runs there. It was filled when
    the pair default was ros34pw2 at rtol 3e-6 (the default is bdf now, whose runs have
    keys of their own), so the grid names that setting."""
    import shutil
    from pathlib import Path

    from stokesfil.sweep import Grid, Store

    committed = Path(__file__).resolve().parents[1] / "reports/sweep/fig6a_workers1.sqlite"
    store = tmp_path / committed.name  # a copy: opening the committed one leaves -shm/-wal
    shutil.copyfile(committed, store)  # files in reports/ (SQLite's WAL mode)
    grid = Grid.from_strings("filament-pair", {"Mb": "0.6:3.0:0.2", "d": "0.7",
                                               "dphi0": "0,0.01,0.49,0.5", "T": "20",
                                               "Tstar": "15", "integrator": "ros34pw2",
                                               "rtol": "3e-6"})
    with Store(store, readonly=True) as st:
        stored = {row["key"] for row in st.rows("filament-pair")}
    keys = [point.key for point in grid.points()]
    assert len(keys) == 52 and set(keys) <= stored
    literal = Grid.from_strings("filament-pair", {"Mb": "1", "preset": "literal"}).points()
    assert "preset" not in literal[0].params
    other = Grid.from_strings("filament-pair", {"Mb": "1", "preset": "spheres"}).points()
    assert other[0].params["preset"] == "spheres"


def test_chord_switch_at_one_segment_is_the_literal_switch_and_reads_the_chord():
    from stokesfil.model.chord_switch import ChordSwitchSystem, chord_switch_functions
    from stokesfil.model.system import switch_functions

    literal = pair_scene(0.7, 0.3, 1.0, n_segments=20)
    y0, alpha = literal.initial_state()
    y = y0 + 1e-3 * np.random.default_rng(5).standard_normal(y0.size)
    g_lit, g_chord = np.empty(2), np.empty(2)
    switch_functions(literal.system(), alpha, y, g_lit)
    one = pair_scene(0.7, 0.3, 1.0, n_segments=20, switch_arclength=0.05).system()
    assert isinstance(one, ChordSwitchSystem) and one.switch_position == 1.0
    chord_switch_functions(one, alpha, y, g_chord)
    np.testing.assert_allclose(g_chord, g_lit, rtol=0, atol=1e-15)
    four = pair_scene(0.7, 0.3, 1.0, n_segments=20, switch_arclength=0.2).system()
    chord_switch_functions(four, alpha, y, g_chord)
    d = y.reshape(2, 20, 2)[:, 3] - np.array([[0.0, 0.0], [0.7, 0.0]])  # node 4 - base
    expected = alpha * (np.arcsin(d[:, 0] / np.hypot(d[:, 0], d[:, 1]))
                        - np.where(alpha > 0, four.theta_right, four.theta_left))
    np.testing.assert_allclose(g_chord, expected, rtol=0, atol=1e-15)
    # between nodes the point is interpolated: s* = 0.07 = 1.4 ds, 0.4 of the way along
    # segment 1 (node 1 -> node 2)
    between = pair_scene(0.7, 0.3, 1.0, n_segments=20, switch_arclength=0.07).system()
    chord_switch_functions(between, alpha, y, g_chord)
    nodes = y.reshape(2, 20, 2)
    d = 0.6 * nodes[:, 0] + 0.4 * nodes[:, 1] - np.array([[0.0, 0.0], [0.7, 0.0]])
    expected = alpha * (np.arcsin(d[:, 0] / np.hypot(d[:, 0], d[:, 1]))
                        - np.where(alpha > 0, between.theta_right, between.theta_left))
    np.testing.assert_allclose(g_chord, expected, rtol=0, atol=1e-12)
    # below one segment it is the literal switch at any N
    half = pair_scene(0.7, 0.3, 1.0, n_segments=10, switch_arclength=0.05)
    y10 = half.initial_state()[0] + 1e-3 * np.random.default_rng(6).standard_normal(40)
    switch_functions(replace(half, switch_arclength=None).system(), alpha, y10, g_lit)
    chord_switch_functions(half.system(), alpha, y10, g_chord)
    np.testing.assert_allclose(g_chord, g_lit, rtol=0, atol=1e-15)
