"""``stokesfil study defaults``: the validation set of the default settings, the choice rule
and the report."""

from __future__ import annotations

import json

import pytest

from stokesfil.cli import main as cli_main
from stokesfil.errors import ParameterError
from stokesfil.studies.defaults import (
    evaluate,
    load_validation_set,
    points_of,
    reference_rtol,
)

TINY_SET = """
[criteria]
omega_tolerance = 1e-3
q_tolerance = 0.01
reference_factor = 10
[[horizon]]
Mb = "2.0"
T = 1.0
Tstar = 0.4
[single]
kind = "filament"
integrator = "bdf"
candidates = [1e-3, 1e-4]
[pair]
kind = "filament-pair"
integrator = "bdf"
candidates = [1e-4]
d = "0.7"
dphi0 = "0.49"
[quick]
Mb = "2.0"
"""


def test_the_shipped_set_spans_the_swept_range():
    vset = load_validation_set()
    single, pair = vset.sizes
    assert (vset.omega_tolerance, vset.q_tolerance, vset.reference_factor) == (1e-3, 0.01, 100)
    for size_set, per_horizon in ((single, 1), (pair, 4)):
        points = points_of(size_set, size_set.candidates[0])
        # M_b 0.6 .. 3.0 at T = 20, and M_b 0.6 .. 1.4 at >= 50 beats
        assert len(points) == (13 + 5) * per_horizon
        mbs = sorted({p.params["Mb"] for p in points})
        assert mbs[0] == pytest.approx(0.6) and mbs[-1] == pytest.approx(3.0)
        assert max(p.params["T"] for p in points) == 180.0
    assert {p.params["d"] for p in points_of(pair, 1e-4)} == {0.5, 1.1}
    assert {p.params["dphi0"] for p in points_of(pair, 1e-4)} == {0.01, 0.49}
    assert reference_rtol(3.16e-5, 100) == 3.16e-7


def test_a_malformed_set_is_refused_in_one_line(tmp_path):
    bad = tmp_path / "set.toml"
    bad.write_text(TINY_SET.replace("candidates = [1e-3, 1e-4]", "candidates = [1e-4, 1e-3]"))
    with pytest.raises(ParameterError, match="candidates must be given loosest first"):
        load_validation_set(bad)
    bad.write_text(TINY_SET.replace("[criteria]", "[criterion]"))
    with pytest.raises(ParameterError, match="missing entry 'criteria'"):
        load_validation_set(bad)


def _by_key(rows):
    return {r["key"]: r for r in rows}


def _row(point, omega):
    return {"key": point.key, "kind": point.kind, "status": "ok", "wall_seconds": 1.0,
            "error": None,
            "results": {"omega": omega}}


def test_the_choice_is_the_loosest_candidate_with_every_tighter_one_passing(tmp_path):
    """Candidates 1e-3 (passes), 1e-4 (fails), 1e-5 (passes): 1e-3 passes only between
    failing settings, so 1e-5 is chosen, not 1e-3."""
    path = tmp_path / "set.toml"
    path.write_text(TINY_SET.replace("candidates = [1e-3, 1e-4]",
                                     "candidates = [1e-3, 1e-4, 1e-5]"))
    vset = load_validation_set(path, sizes=("single",))
    (single,) = vset.sizes
    omega = {1e-3: 1.0 + 2.1e-3, 1e-4: 1.0 + 2e-3, 1e-5: 1.0 + 1e-4, 1e-6: 1.0}
    rows = [_row(p, omega[r]) for r in omega for p in points_of(single, r)]
    result = evaluate(single, vset, _by_key(rows))
    assert [c["meeting"] for c in result["candidates"]] == [1, 0, 1]
    assert result["chosen_rtol"] == 1e-5
    # reference of 1e-4 is the 1e-5 run: omega error |1.002 / 1.0001 - 1|
    assert result["candidates"][1]["worst_omega_error"] == pytest.approx(1.002 / 1.0001 - 1)
    # a run that did not measure omega does not meet the criteria
    rows = [_row(p, None if r == 1e-5 else omega[r]) for r in omega for p in points_of(single, r)]
    result = evaluate(single, vset, _by_key(rows))
    assert result["candidates"][2]["misses"][0]["why"] == "omega not measured"
    assert result["chosen_rtol"] is None


def test_the_study_runs_a_set_and_writes_its_report(tmp_path, capsys):
    path = tmp_path / "set.toml"
    path.write_text(TINY_SET)
    out = tmp_path / "out"
    assert cli_main(["study", "defaults", "--set", str(path), "--workers", "0", "--quiet",
                     "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "single: " in printed and "pair: " in printed
    report = json.loads((out / "defaults.json").read_text())
    # single: 1e-3, 1e-4 and the references 1e-4 (shared), 1e-5; pair: 1e-4 and 1e-5
    assert report["runs"] == 3 + 2
    for entry in report["sizes"]:
        for cand in entry["candidates"]:
            assert cand["points"] == 1
            assert cand["worst_omega_error"] is not None and cand["worst_omega_error"] < 0.1
    pair = report["sizes"][1]
    assert pair["candidates"][0]["worst_dq"] is not None
    assert (out / "defaults.png").stat().st_size > 0
    assert "Validation of the default integrator settings" in (out / "defaults.md").read_text()
    # a rerun computes nothing
    assert cli_main(["study", "defaults", "--set", str(path), "--workers", "0", "--quiet",
                     "--out", str(out)]) == 0
    assert "0 to compute" in capsys.readouterr().err


def test_a_point_whose_reference_fails_is_not_counted(tmp_path):
    """The close pair whose tips touch at every tolerance says nothing about rtol: it is
    listed as excluded; a candidate run that fails where its reference does not is a miss."""
    path = tmp_path / "set.toml"
    path.write_text(TINY_SET)
    vset = load_validation_set(path, sizes=("single",))
    (single,) = vset.sizes
    rows = [_row(p, 1.0) for r in (1e-3, 1e-4, 1e-5) for p in points_of(single, r)]
    for row in rows:
        if row["key"] == points_of(single, 1e-5)[0].key:  # the reference of 1e-4
            row.update(status="failed", error="IntegrationError: filaments 1 and 2 touch")
    result = evaluate(single, vset, _by_key(rows))
    first, second = result["candidates"]
    assert (first["points"], first["meeting"]) == (1, 1)
    assert (second["points"], second["meeting"]) == (0, 0)
    assert "excluded: the reference failed (IntegrationError: filaments 1 and 2 touch)" \
        == second["excluded"][0]["why"]
    for row in rows:
        if row["key"] == points_of(single, 1e-3)[0].key:  # fails, its reference does not
            row.update(status="failed", error="IntegrationError: diverged")
    result = evaluate(single, vset, _by_key(rows))
    assert result["candidates"][0]["misses"][0]["why"] == "run failed (IntegrationError: diverged)"
