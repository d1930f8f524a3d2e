"""Bases anywhere on the wall (issue 36): base_y, the 2D start-touch check, the pair at an
angle psi to the beat plane, rows along x or y, square and hexagonal carpets (flags, scene
files, API, one limit for all three), contact during a 3D run, and the carpet observables
and figure of a run."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from stokesfil.errors import ParameterError
from stokesfil.model import filament3d as f3
from stokesfil.model.scene import (
    Filament,
    Scene,
    load_scene_file,
    pair_scene,
    scene_from_json,
    scene_to_json,
)
from stokesfil.model.system import PlanarSystem

# --- 1. base_y ----------------------------------------------------------------------------


def test_a_base_off_the_x_axis_makes_the_scene_3d_with_its_base_at_x_y_h():
    scene = Scene(filaments=(Filament(base_x=0.1), Filament(base_x=0.3, base_y=0.6)),
                  n_segments=6, base_height=0.05)
    assert scene.needs_3d and scene.dim == 3
    system = scene.system()
    assert isinstance(system, f3.Filament3DSystem)
    np.testing.assert_array_equal(system.base, [[0.1, 0.0, 0.05], [0.3, 0.6, 0.05]])
    y, _ = scene.initial_state()
    nodes = y.reshape(2, 6, 3)
    # straight up from each base: x, y at the base's, z = h + j ds
    np.testing.assert_allclose(nodes[1, :, :2], [[0.3, 0.6]] * 6, atol=1e-15)
    np.testing.assert_allclose(nodes[1, :, 2], 0.05 + np.arange(1, 7) / 6, atol=1e-15)
    # the same scene with base_y = 0 stays planar, and its key is the one it had before
    planar = Scene(filaments=(Filament(base_x=0.1), Filament(base_x=0.7)), n_segments=6)
    assert planar.dim == 2 and isinstance(planar.system(), PlanarSystem)
    assert "base_y" not in scene_to_json(planar)
    again = scene_from_json(scene_to_json(scene))
    assert again.filaments[1].base_y == 0.6 and scene_to_json(again) == scene_to_json(scene)


def test_dimensions_2_is_refused_for_a_base_off_the_axis():
    scene = Scene(filaments=(Filament(base_y=0.5),), dimensions=2)
    with pytest.raises(ParameterError, match="base stands off the x axis") as info:
        scene.validate()
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("second, ok, distance", [
    ((0.3, 0.3), True, None),  # dx, dy each below 0.4, the distance 0.424 above it
    ((0.2, 0.3), False, math.hypot(0.2, 0.3)),
    ((0.0, 0.4), False, 0.4),
])
def test_the_start_touch_check_is_the_distance_on_the_wall(second, ok, distance):
    scene = Scene(filaments=(Filament(base_x=2.0), Filament(base_x=0.0),
                             Filament(base_x=second[0], base_y=second[1])))
    if ok:
        scene.validate()
        return
    with pytest.raises(ParameterError) as info:
        scene.validate()
    msg = str(info.value)
    assert "\n" not in msg
    match = re.fullmatch(r"d \(base separation\) must be > 0\.4 so filaments cannot touch "
                         r"\(docs/model\.md §1\), got ([0-9.]+) between filaments 2 and 3",
                         msg)
    assert match, msg
    assert float(match.group(1)) == pytest.approx(distance, rel=1e-5)


def test_scene_file_key_y_and_the_api_type_check(tmp_path):
    path = tmp_path / "y.toml"
    path.write_text("[scene]\nN = 6\n\n[[filament]]\n\n[[filament]]\nx = 0.35\ny = 0.35\n")
    scene, _ = load_scene_file(path)
    assert [f.base_y for f in scene.filaments] == [0.0, 0.35] and scene.dim == 3
    path.write_text("[[filament]]\ny = \"0.5\"\n")
    with pytest.raises(ParameterError, match=r"\[\[filament\]\] 1 y must be a number"):
        load_scene_file(path)
    with pytest.raises(ParameterError, match="filament base y must be a number"):
        Filament(base_y="0.5")
    with pytest.raises(ParameterError, match="base y"):
        Scene(filaments=(Filament(base_y=math.inf),)).validate()
    assert pair_scene(0.7, 0.2).dim == 2  # today's pair is planar


# --- 2. geometry by flag ------------------------------------------------------------------


def _bases(scene) -> np.ndarray:
    return np.array([[f.base_x, f.base_y] for f in scene.filaments])


def _flags(argv):
    from stokesfil.cli import build_scene, make_parser

    return build_scene(make_parser(["run"]).parse_args(["run", *argv]))


@pytest.mark.parametrize("psi, second", [
    (0.0, (0.7, 0.0)), (math.pi / 2, (0.0, 0.7)), (math.pi / 6, (0.7 * math.sqrt(3) / 2, 0.35)),
    (-math.pi, (-0.7, 0.0)),
])
def test_psi_places_the_second_filament_at_d_cos_psi_d_sin_psi(psi, second):
    scene = _flags(["--filaments", "2", "--d", "0.7", "--psi", repr(psi)])
    np.testing.assert_allclose(_bases(scene), [[0.0, 0.0], second], atol=1e-15)
    assert scene.dim == (2 if second[1] == 0.0 else 3)
    assert [f.phase for f in scene.filaments] == pytest.approx([0.25, 0.74])
    if psi == 0.0:  # today's pair, field for field
        assert scene == _flags(["--filaments", "2", "--d", "0.7"]) == pair_scene(0.7, 0.49)


def test_rows_along_x_or_y_and_carpets_square_and_hex():
    along_y = _flags(["--filaments", "4", "--d", "0.8", "--row-axis", "y"])
    np.testing.assert_allclose(_bases(along_y), [[0, 0], [0, 0.8], [0, 1.6], [0, 2.4]],
                               atol=1e-15)
    assert along_y.dim == 3
    along_x = _flags(["--filaments", "4", "--d", "0.8", "--row-axis", "x"])
    assert along_x == _flags(["--filaments", "4", "--d", "0.8"]) and along_x.dim == 2
    square = _flags(["--carpet", "3x2", "--d", "0.6", "--dphi0", "0.1"])
    np.testing.assert_allclose(_bases(square), [[0, 0], [0.6, 0], [1.2, 0], [0, 0.6],
                                                [0.6, 0.6], [1.2, 0.6]], atol=1e-15)
    assert [f.phase for f in square.filaments] == pytest.approx([0.25, 0.35, 0.45] * 2)
    hexagonal = _flags(["--carpet", "3x3", "--lattice", "hex"])
    xy = _bases(hexagonal)
    gaps = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))[np.triu_indices(9, 1)]
    # every nearest neighbour d away, six of them around the centre filament
    assert gaps.min() == pytest.approx(0.7, rel=1e-12)
    centre = np.hypot(*(xy - xy[4]).T)
    assert np.sum(np.isclose(centre, 0.7, rtol=1e-12)) == 6
    from stokesfil.observables.carpet import carpet_geometry

    assert carpet_geometry(xy).kind == "hexagonal lattice"
    assert carpet_geometry(_bases(square)).kind == "square lattice"


@pytest.mark.parametrize("size, n", [("4x4", 16), ("8x8", 64)])
def test_the_example_carpet_files_are_the_flag_carpets(size, n):
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "examples" / f"carpet_{size}.toml"
    scene, run = load_scene_file(path)
    flags = _flags(["--carpet", size, "--d", "0.7", "--dphi0", "0.25", "--Mb", "2", "--N",
                    "10"])
    np.testing.assert_allclose(_bases(scene), _bases(flags), atol=1e-14)
    for field in ("phase", "base_moment"):
        assert [getattr(f, field) for f in scene.filaments] == pytest.approx(
            [getattr(f, field) for f in flags.filaments], abs=1e-14)
    assert scene.n_filaments == n and scene.dim == 3 and run["T"] > run["Tstar"]


@pytest.mark.parametrize("argv, message", [
    (["--psi", "3.5", "--filaments", "2"], r"psi must be in \[-3\.14159, 3\.14159\], got 3\.5"),
    (["--psi", "0.5"], r"--psi needs --filaments 2"),
    (["--psi", "0.5", "--filaments", "3"], r"--psi needs --filaments 2"),
    (["--row-axis", "z", "--filaments", "3"], r"row axis must be one of x, y, got 'z'"),
    (["--row-axis", "y"], r"--row-axis needs --filaments 2 or more"),
    (["--row-axis", "y", "--psi", "1", "--filaments", "2"], r"give one"),
    (["--carpet", "4by4"], r"carpet must be NXxNY with integers NX, NY >= 2"),
    (["--carpet", "1x5"], r"carpet must be NXxNY with NX, NY >= 2"),
    (["--carpet", "9x8"], r"filaments must be an integer in \[1, 64\], got 72"),
    (["--carpet", "2x2", "--filaments", "4"], r"--filaments contradicts it"),
    (["--carpet", "2x2", "--lattice", "tri"], r"lattice must be one of square, hex"),
    (["--lattice", "hex"], r"--lattice needs --carpet"),
    (["--carpet", "2x2", "--d", "0.4"], r"d must be in \(0\.4, inf\), got 0\.4"),
])
def test_geometry_flags_are_checked_in_one_line(argv, message):
    with pytest.raises(ParameterError, match=message) as info:
        _flags(argv)
    assert "\n" not in str(info.value)


def test_geometry_flags_with_a_scene_file_are_refused(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[[filament]]\n\n[[filament]]\nx = 0.7\n")
    with pytest.raises(ParameterError, match="--psi places the bases"):
        _flags(["--scene", str(path), "--psi", "1"])
    # --d and --dphi0 were once ignored beside a scene file, without a word
    for flag in ("--d", "--dphi0"):
        with pytest.raises(ParameterError, match=f"{flag} sets the bases or starts"):
            _flags(["--scene", str(path), flag, "0.3"])


def test_the_filament_limit_is_one_by_flag_scene_file_and_api(tmp_path):
    from stokesfil.model.scene import carpet_scene

    message = r"filaments must be an integer in \[1, 64\], got 72"
    with pytest.raises(ParameterError, match=message):
        _flags(["--carpet", "8x9"])
    with pytest.raises(ParameterError, match=message):
        carpet_scene(9, 8)
    path = tmp_path / "many.toml"
    path.write_text("[scene]\ncoupled = false\n" + "".join(
        f"[[filament]]\nx = {0.5 * i:g}\ny = {0.5 * j:g}\n" for i in range(9) for j in range(8)))
    with pytest.raises(ParameterError, match=message):
        load_scene_file(path)
    assert carpet_scene(8, 8).n_filaments == 64  # the limit itself is allowed


def test_sweep_pairs_take_psi_and_rows_row_axis_keeping_the_default_keys():
    from stokesfil.sweep.grid import Grid
    from stokesfil.sweep.pair import _scene

    plain = Grid("filament-pair", {}).points()[0]
    assert "psi" not in plain.params
    assert Grid("filament-pair", {"psi": (0.0,)}).points()[0].key == plain.key
    side = Grid("filament-pair", {"psi": (math.pi / 2,)}).points()[0]
    assert side.key != plain.key
    # psi is keyed at 12 significant digits: cos(psi) d is then 3e-12, not 0
    np.testing.assert_allclose(_bases(_scene(side.params, start=False))[1], [0.0, 0.7],
                               atol=1e-11)
    row = Grid("filament-row", {"filaments": (3,)}).points()[0]
    assert "row_axis" not in row.params
    across = Grid("filament-row", {"filaments": (3,), "row_axis": ("y",)}).points()[0]
    assert across.key != row.key
    np.testing.assert_allclose(_bases(_scene(across.params))[:, 1], [0.0, 0.7, 1.4])
    with pytest.raises(ParameterError, match="psi"):
        Grid("filament-pair", {"psi": (4.0,)}).points()


# --- 3. contact during a run ----------------------------------------------------------------

#: two filaments at M_b = 3 with targets +-1.5 beating towards each other, 0.45 apart: they
#: meet before their first switch (tests/test_hardening.py's colliding pair, at N = 10)
_TOWARDS = dict(base_moment=3.0, theta_left=-1.5, theta_right=1.5)


def _contact(scene, rtol):
    from stokesfil.errors import IntegrationError
    from stokesfil.integrators import integrate

    with pytest.raises(IntegrationError) as info:
        integrate(scene, "bdf", 2.0, rtol=rtol, atol=rtol)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def test_filaments_side_by_side_that_meet_stop_saying_which_where_and_when():
    """The colliding pair turned by 90 degrees about z (bases (0, 0) and (0, 0.45), drive
    axes -e1, so both beat along y): a 3D run that stops at the planar pair's contact time,
    naming the filaments, the nodes of the touching segments (at x = 0) and t."""
    from stokesfil.model.system import CONTACT_GAP_EPS

    axis = (-1.0, 0.0, 0.0)
    turned = Scene(filaments=(Filament(tilt=0.1, alpha=1, drive_axis=axis, **_TOWARDS),
                              Filament(base_y=0.45, tilt=-0.1, alpha=-1, drive_axis=axis,
                                       **_TOWARDS)), n_segments=10)
    planar = Scene(filaments=(Filament(tilt=0.1, alpha=1, **_TOWARDS),
                              Filament(base_x=0.45, tilt=-0.1, alpha=-1, **_TOWARDS)),
                   n_segments=10)
    assert turned.dim == 3 and planar.dim == 2
    msg = _contact(turned, 1e-6 * math.sqrt(2.0 / 3.0))
    number = r"(-?[0-9.]+(?:e-?\d+)?)"
    point = rf"\({number}, {number}, {number}\)"
    match = re.search(rf"bdf stopped at t={number} \(step \d+\): filaments 1 and 2 touch or "
                      rf"cross: segment (\d+) of filament 1 and segment (\d+) of filament 2 "
                      rf"are {number} apart .*; nodes \(x, y, z\) of the segments: filament 1 "
                      rf"nodes (\d+)-(\d+) at {point}-{point}; filament 2 nodes (\d+)-(\d+) at "
                      rf"{point}-{point}", msg)
    assert match, msg
    g = match.groups()
    t_contact, gap = float(g[0]), float(g[3])
    assert gap <= CONTACT_GAP_EPS * turned.regularization * 1.0001
    assert int(g[4]) == int(g[1]) - 1 and int(g[12]) == int(g[2]) - 1  # the segments' nodes
    nodes = np.array([float(v) for v in g[6:12] + g[14:20]]).reshape(4, 3)
    np.testing.assert_allclose(nodes[:, 0], 0.0, atol=1e-12)  # in the plane x = 0
    assert np.all((nodes[:, 1] > 0.0) & (nodes[:, 1] < 0.45))  # between the bases
    # filament 1's segment and filament 2's are the closest pair: within 0.05 in y
    assert abs(nodes[:2, 1].mean() - nodes[2:, 1].mean()) < 0.05
    planar_t = float(re.search(rf"t={number}", _contact(planar, 1e-6)).group(1))
    assert 0.5 < t_contact < 2.0
    assert t_contact == pytest.approx(planar_t, rel=1e-4)  # the same collision, turned


# --- 4. carpet outputs ------------------------------------------------------------------------

#: a 2 x 2 carpet small enough for the default run (N = 6, M_b = 2: a beat takes about
#: 0.95 T; the 3D bdf problem is the one tests/test_filament3d.py compiles)
TINY_CARPET = ["--carpet", "2x2", "--N", "6", "--Mb", "2", "--d", "0.7", "--T", "6",
               "--Tstar", "2", "--integrator", "bdf", "--quiet"]


def test_a_carpet_run_reports_its_wave_vector_and_order_and_draws_carpet_png(tmp_path,
                                                                            capsys):
    import json

    from clihelpers import run_cli

    out = tmp_path / "run"
    assert run_cli(["run", *TINY_CARPET, "--out", str(out)]) == 0
    line = capsys.readouterr().out
    assert "carpet: " in line and "Kuramoto R = " in line, line
    summary = json.loads((out / "summary.json").read_text())
    assert "row" not in summary and (out / "carpet.png").stat().st_size > 10_000
    assert not (out / "row.png").exists()
    carpet = summary["carpet"]
    assert carpet["lattice"] == "square lattice" and carpet["beat_direction"] == [1.0, 0.0]
    kx, ky = carpet["wave_vector"]
    # the mirror y -> 0.7 - y maps the carpet's two rows onto each other: they beat alike,
    # so there is no wave across the beat plane (ky = 0, lag 0 along a2 = (0, 0.7))
    assert ky == pytest.approx(0.0, abs=1e-12) and carpet["axis_lags"][1] == pytest.approx(
        0.0, abs=1e-12)
    # along a1 = (0.7, 0) the wave vector is minus the lag per spacing (k . a1 = -lag)
    assert kx * 0.7 == pytest.approx(-carpet["axis_lags"][0], abs=0.01)
    assert 0.0 <= carpet["kuramoto_mean"] <= 1.0
    assert carpet["wave_state"].startswith("not tested: 4 filaments leave 1 degrees")
    assert carpet["wave_angle_deg"] is None  # no wave claimed on 4 filaments
    lo, hi = carpet["window"]
    assert 2.0 <= lo < hi <= 6.0


def test_carpet_not_measured_says_why_and_a_row_along_y_is_a_row():
    from stokesfil import observables as obs
    from stokesfil.integrators import integrate
    from stokesfil.model.scene import carpet_scene, row_scene

    result = integrate(carpet_scene(2, 2, 0.7, n_segments=6, base_moment=2.0), "bdf", 3.0)
    late = obs.summarize(result, 2.9)["carpet"]
    assert late["wave_vector"] is None and late["kuramoto_mean"] is None
    assert late["note"].startswith("not measured: every filament must switch at least twice")
    row = integrate(row_scene(4, 0.7, 0.1, base_moment=2.0, axis="y", n_segments=6), "bdf",
                    4.0)
    summary = obs.summarize(row, 1.0)
    assert "carpet" not in summary
    wave = summary["row"]
    assert wave["filament_order"] == [0, 1, 2, 3]
    # positions along y (0.7 apart), not the bases' x (all 0)
    assert wave["wave_number"] == pytest.approx(-np.mean(wave["neighbour_lags"]) / 0.7,
                                                rel=1e-12)
    assert wave["wave_direction"] == ("+y" if wave["wave_number"] > 0 else "-y")


def test_a_run_on_the_3d_problem_has_a_model_version_of_its_own():
    """The base-motor fix changed the 3D runs only: a pair off the beat plane or a row along
    y gets MODEL_VERSION_3D in its key (its rows from before the fix are recomputed), a
    planar pair keeps MODEL_VERSION and its key."""
    from stokesfil.sweep import Grid
    from stokesfil.sweep.grid import key_of
    from stokesfil.sweep.pair import MODEL_VERSION, MODEL_VERSION_3D

    assert MODEL_VERSION_3D != MODEL_VERSION
    for kind, values, version in (
            ("filament-pair", {"Mb": "2", "psi": "0.785"}, MODEL_VERSION_3D),
            ("filament-row", {"Mb": "2", "filaments": "3", "row_axis": "y"}, MODEL_VERSION_3D),
            ("filament-pair", {"Mb": "2"}, MODEL_VERSION),
            ("filament-row", {"Mb": "2", "filaments": "3"}, MODEL_VERSION)):
        (point,) = Grid.from_strings(kind, values).points()
        assert point.key == key_of(kind, version, point.params), (kind, values)
        assert point.key != key_of(kind, ({MODEL_VERSION, MODEL_VERSION_3D} - {version}).pop(),
                                   point.params)
