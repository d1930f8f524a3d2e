"""The work-precision benchmark machinery (stokesfil.bench) on a tiny study.

One filament at M_b = 2 integrated to T = 0.5 (omega over [0.1, 0.5], about three beats),
a couple of settings, each run once (no repeats). No timing is asserted; work counts are.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import pytest

from stokesfil.cli import main as cli_main
from stokesfil.integrators.spectral import spectral_dt_limit
from stokesfil.model.scene import single_scene
from stokesfil.studies.bench import analysis, plan, report, timing, workprecision
from stokesfil.studies.bench.plan import BenchCase, Plan, References, Setting

T_END = 0.5  # a multiple of every dt below, so fixed-step runs end on their grid
REQUIRED_KEYS = {"integrator", "setting", "error_omega", "error_state", "wall_seconds", "steps",
                 "rhs_evals", "status"}
UNSTABLE_EULER = Setting("euler", dt=2.0**-14)  # 6.1e-5, four times the stability limit
STABLE_EULER = Setting("euler", dt=2.0**-16)  # 1.53e-5, just below the limit 1.54e-5
ROS2 = Setting("ros2", rtol=1e-4)
LOG: list[str] = []  # the study's log lines (the records fixture fills it)


@pytest.fixture(scope="module")
def records():
    case = BenchCase("single", single_scene(base_moment=2.0), T_END, 0.1)
    plan = Plan(
        cases=[case],
        settings={"single": [UNSTABLE_EULER, STABLE_EULER, ROS2]},
        references={"single": References(
            # ros2 is tested, so its alternate (rk4) runs too: the two cross-check
            omega=(Setting("ros2", rtol=1e-6), Setting("rk4", dt=2.0**-16)),
            state=(Setting("rk4", dt=2.0**-18), Setting("ros2", rtol=1e-8)),
        )},
        repeats=1,
    )
    return workprecision.run_work_precision(plan, log=LOG.append)


def _record(records, setting: Setting) -> dict:
    found = [r for r in records if r["integrator"] == setting.method
             and r["setting"] == setting.label]
    assert len(found) == 1, f"expected one record of {setting}, got {len(found)}"
    return found[0]


def test_every_setting_and_reference_gives_one_record_with_all_keys(records):
    # 3 sweep settings + 2 omega references + 2 state references, none dropped
    assert len(records) == 7
    for r in records:
        assert REQUIRED_KEYS <= set(r), f"missing {REQUIRED_KEYS - set(r)}"
        assert isinstance(r["status"], str) and r["status"]
        for key in ("error_omega", "error_state"):
            assert r[key] is None or (math.isfinite(r[key]) and r[key] >= 0.0)
        if r["status"] == "ok":
            assert r["wall_seconds"] > 0 and r["steps"] > 0 and r["rhs_evals"] >= r["steps"]
            assert r["error_omega"] is not None


def test_unstable_euler_is_recorded_with_its_error_message(records):
    r = _record(records, UNSTABLE_EULER)
    assert r["status"] != "ok" and "diverged" in r["status"]
    assert r["status_state"] != "ok"
    assert r["error_omega"] is None and r["error_state"] is None and r["steps"] is None


def test_sweep_straddles_the_explicit_stability_limits():
    scene = single_scene(base_moment=2.0)
    system = scene.system()
    _, alpha = scene.initial_state()
    for method in ("euler", "rk4"):
        limit = spectral_dt_limit(system, alpha, method=method)
        dts = [s.dt for s in plan.sweep_for(method, "single", quick=False)]
        assert min(dts) < limit < max(dts), (method, limit, dts)
        assert max(dts) > 2 * limit  # clearly unstable settings are part of the sweep


def test_euler_work_counts_are_exact(records):
    r = _record(records, STABLE_EULER)
    assert r["status"] == "ok"
    grid_steps = round(T_END / STABLE_EULER.dt)
    assert grid_steps * STABLE_EULER.dt == T_END
    # each located switch splits a step: the crossing step (discarded), the partial step to
    # the event and the rest of the grid step are each counted once
    assert r["steps"] == grid_steps + 2 * r["n_events"]
    # one RHS per step, per trial step of the event location (which includes the final
    # partial step, counted in both), nothing else
    stats = r["stats"]
    assert stats["rhs_evals"] == r["steps"] - r["n_events"] + stats["event_location_steps"]
    assert 4 <= r["n_events"] <= 10  # about 3.5 beats of 2 switches in T = 0.5
    # t_state is on the 2^-10 grid and before the first switch: exactly t_state / dt steps
    assert r["steps_state"] == round(r["t_state"] / STABLE_EULER.dt)


def test_ros2_work_counts_are_bounded(records):
    r = _record(records, ROS2)
    assert r["status"] == "ok"
    # ~450 accepted steps measured (ros2, rtol 1e-4, T = 0.5); 3x headroom
    assert r["steps"] < 1500
    assert r["stats"]["rejected_steps"] < r["steps"]


def test_errors_are_taken_against_a_different_method(records):
    for r in records:
        ref_method = r["reference_omega"].split()[0]
        assert ref_method != r["integrator"]
        assert r["reference_state"].split()[0] != r["integrator"]
    euler = _record(records, STABLE_EULER)
    ros2 = _record(records, ROS2)
    # first-order Euler at dt 1.5e-5 is far more accurate in omega than ros2 at rtol 1e-4
    # (measured 1.7e-4 and 4.4e-3); both must be clearly non-zero and below 5 %
    assert 1e-6 < euler["error_omega"] < ros2["error_omega"] < 0.05
    assert 0 < euler["error_state"] < 1e-3


def test_reference_cross_check_is_small(records):
    rk4 = _record(records, Setting("rk4", dt=2.0**-16))
    ros2 = _record(records, Setting("ros2", rtol=1e-6))
    # each reference's error is its difference from the other one (relative omega)
    assert rk4["error_omega"] == pytest.approx(ros2["error_omega"], rel=1e-2)
    assert rk4["error_omega"] < 1e-4
    state_only = _record(records, Setting("rk4", dt=2.0**-18))
    assert state_only["status"] == plan.STATE_ONLY and state_only["error_state"] < 1e-6


def test_reports_are_written(records, tmp_path):
    from stokesfil.studies.engine import Provenance

    prov = Provenance.start("test").finish()
    paths = report.write_work_precision(records, tmp_path, prov, quick=True)
    data = json.loads(paths[0].read_text())
    assert len(data["records"]) == len(records) and data["provenance"]["command"] == "test"
    assert [c["name"] for c in data["cases"]] == ["single"]
    assert data["cases"][0]["status"] in ("PASS", "FINDING")
    assert paths[1].stat().st_size > 10_000
    md = paths[2].read_text()
    assert "Cheapest setting of each method at omega error <= 0.001" in md
    assert "Forward Euler per-step cost" in md and "diverged" in md


def _rec(method, setting, err, wall, dt=None, rtol=1.0):
    return {"case": "c", "integrator": method, "setting": setting, "error_omega": err,
            "wall_seconds": wall, "status": "ok", "dt": dt, "rtol": None if dt else rtol}


def test_speedups_compare_the_cheapest_settings_meeting_the_target():
    records = [
        _rec("euler", "a", 1e-4, 8.0, dt=1e-5), _rec("euler", "b", 1e-5, 16.0, dt=5e-6),
        _rec("ros2", "x", 2e-3, 0.1, rtol=1e-3), _rec("ros2", "y", 5e-4, 0.5, rtol=1e-4),
        _rec("ros2", "z", 1e-5, 2.0, rtol=1e-6),
        _rec("scipy-bdf", "p", 8e-4, 4.0), _rec("cvode", "q", 1e-3, 1.0),
    ]
    sp = analysis.speedups(records, "c")
    assert sp["best"]["setting"] == "y"  # cheapest ros2 run with error <= 1e-3
    assert sp["vs_euler"] == pytest.approx(16.0)  # Euler at its largest stable dt
    assert sp["vs_scipy"] == pytest.approx(8.0)
    assert sp["vs_cvode"] == pytest.approx(2.0)


def test_a_loose_setting_that_meets_the_target_by_luck_is_not_the_cheapest():
    """bdf's pattern on one filament: the loosest rtol meets the target, the next two miss
    it, every tighter one meets it: the cheapest trusted setting is the loosest of those."""
    records = [
        _rec("bdf", "1e-3", 4e-4, 0.4, rtol=1e-3), _rec("bdf", "1e-4", 3e-3, 0.6, rtol=1e-4),
        _rec("bdf", "1e-5", 1.5e-3, 0.9, rtol=1e-5), _rec("bdf", "1e-6", 6e-4, 1.5, rtol=1e-6),
        _rec("bdf", "1e-7", 5e-5, 2.5, rtol=1e-7),
        {**_rec("bdf", "1e-8", None, 9.0, rtol=1e-8), "status": "failed"},  # not evidence
    ]
    best = analysis.cheapest_meeting(records, "c", 1e-3)
    assert best["bdf"]["setting"] == "1e-6"
    assert analysis.cheapest_meeting(records, "c", 1e-5) == {}  # even the tightest misses


def test_setting_labels():
    assert Setting("euler", dt=2.0**-15.5).label == "dt=2^-15.5"
    assert Setting("ros2", rtol=10**-2.5).label == "rtol=0.00316"
    assert Setting("semi-implicit", dt=3e-4).label == "dt=0.0003"


def test_unknown_method_is_a_one_line_error(capsys, tmp_path):
    out = tmp_path / "unused"
    assert cli_main(["bench", "work-precision", "--methods", "nope", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "integrator must be one of" in err and err.count("\n") == 1
    assert not out.exists()


def test_unknown_case_is_a_one_line_error(capsys, tmp_path):
    assert cli_main(["bench", "work-precision", "--cases", "triple", "--out",
                     str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "cases must be among single, pair-Mb2, pair-Mb3" in err and err.count("\n") == 1


@pytest.mark.parametrize("command", ["work-precision", "scaling"])
def test_unwritable_out_is_refused_before_the_study_runs(capsys, tmp_path, command):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    args = ["bench", command, "--quick", "--out", str(blocker / "reports")]
    assert cli_main(args) == 2
    captured = capsys.readouterr()
    assert "--out" in captured.err and "not a writable directory" in captured.err
    assert captured.err.count("\n") == 1
    assert "work-precision:" not in captured.out and "RHS scaling" not in captured.out


def test_bench_out_defaults_outside_the_repository_reports():
    from stokesfil.cli import make_parser

    for command in ("work-precision", "scaling"):
        args = make_parser().parse_args(["bench", command])
        assert args.out == "stokesfil-reports"


def test_failed_setting_is_logged_with_its_reason(records):
    line = next(x for x in LOG if "euler" in x and UNSTABLE_EULER.label in x)
    assert "FAILED" in line and "diverged" in line and "segment strain" in line


def test_time_split_adds_up_to_the_wall_time():
    record = {"wall_seconds": 1.0, "stats": {"jacobian_evals": 100, "lu_decompositions": 50,
                                             "rhs_evals": 1000}}
    costs = {"rhs": 1e-4, "jacobian": 2e-3, "lu_factor": 4e-3, "lu_solve": 1e-5}
    t = timing.time_split(record, costs)
    assert (t["jacobian"], t["lu"], t["rhs"]) == pytest.approx((0.2, 0.2, 0.1))
    assert t["jacobian"] + t["lu"] + t["rhs"] + t["rest"] == pytest.approx(1.0)


def test_speedups_per_repeat_and_targets():
    fast = {"wall_seconds_repeats": [1.0, 2.0, 1.5]}
    slow = {"wall_seconds_repeats": [4.0, 5.0]}
    assert analysis.ratio_per_repeat(slow, fast) == pytest.approx([4.0, 2.5])
    assert analysis.targets_for("pair-Mb3")["vs_scipy"] == 3.0
    assert analysis.targets_for("single")["vs_euler"] == 20.0


def test_map_sample_is_stratified_over_the_figure8_grid():
    from stokesfil.studies.bench import maptime

    assert maptime.GRID_RUNS == 2288
    params = maptime.sample_parameters(per_mb=5, seed=1)
    assert len(params) == 65
    mbs = [p["Mb"] for p in params]
    assert sorted(set(mbs)) == pytest.approx(list(maptime.GRID_MB))
    assert all(mbs.count(mb) == 5 for mb in set(mbs))  # every M_b equally often
    ds = [p["d"] for p in params]
    assert set(ds) == set(maptime.GRID_D) and max(ds.count(d) for d in set(ds)) <= 9
    assert all(-0.5 <= p["dphi0"] < 0.5 for p in params)
    assert params == maptime.sample_parameters(per_mb=5, seed=1)  # seeded


def test_map_estimates_scale_the_sample_to_the_grid():
    from stokesfil.studies.bench import maptime

    runs = [{"Mb": mb, "integrate_seconds": 2.0} for mb in maptime.GRID_MB for _ in range(2)]
    est = maptime.estimates(runs, wall=26.0, cpu=52.0, workers=2, n_boot=50)
    # 26 runs took 26 s of wall: 2288 runs take 2288 s; CPU 52 s / 2 cores likewise
    assert est["estimate_minutes_wall"] == pytest.approx(2288 / 60)
    assert est["estimate_minutes_cpu"] == pytest.approx(2288 / 60)
    # equal run times: the bootstrap interval collapses onto the estimate
    assert est["estimate_minutes_wall_p5"] == pytest.approx(2288 / 60)
    assert est["estimate_minutes_wall_p95"] == pytest.approx(2288 / 60)


def test_time_split_costs_bdf_at_its_block_costs():
    """bdf factors its Newton matrix by filament blocks on every scene of several filaments,
    the Rosenbrock-W methods their W from rows of three: their Jacobians and LUs are costed
    at the block costs (when measured) there, at the dense ones otherwise (a record's
    filaments are its omega entries)."""
    costs = {"rhs": 1e-4, "jacobian": 2e-3, "lu_factor": 4e-3, "lu_solve": 1e-5,
             "block_jacobian": 1e-3, "block_lu_factor": 1e-3}
    stats = {"jacobian_evals": 100, "lu_decompositions": 50, "rhs_evals": 1000}

    def split(method, filaments):
        return timing.time_split({"integrator": method, "wall_seconds": 1.0, "stats": stats,
                                  "omega": [1.0] * filaments}, costs)

    assert (split("bdf", 2)["jacobian"], split("bdf", 2)["lu"]) == pytest.approx((0.1, 0.05))
    assert (split("ros34pw2", 2)["jacobian"], split("ros34pw2", 2)["lu"]) == pytest.approx(
        (0.2, 0.2))
    assert (split("ros34pw2", 3)["jacobian"], split("ros34pw2", 3)["lu"]) == pytest.approx(
        (0.1, 0.05))


#: component_costs of a pair, printed as JSON (the timing kernels are small loops over the
#: problem's functions: compiled for the pair's types they cost about 10 s of compile)
BLOCK_COSTS = """
import json
from stokesfil.model.scene import pair_scene
from stokesfil.studies.bench import timing
print(json.dumps(timing.component_costs(pair_scene(separation=0.7, base_moment=2.0),
                                        target_seconds=0.002, repeats=1)))
"""

COST_KEYS = {"block_jacobian", "block_lu_factor", "rhs", "jacobian", "lu_factor", "lu_solve"}


def test_block_costs_are_measured_for_a_pair():
    """Every piece is timed, the blocks of bdf's Newton matrix among them. The default run
    times the code uncompiled (NUMBA_DISABLE_JIT, about a second); the compiled timing
    kernels run in the slow test below."""
    proc = subprocess.run([sys.executable, "-c", BLOCK_COSTS], capture_output=True,
                          text=True, timeout=300,
                          env=dict(os.environ, NUMBA_DISABLE_JIT="1"))
    assert proc.returncode == 0, proc.stderr
    costs = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(costs) == COST_KEYS
    assert all(v > 0 and math.isfinite(v) for v in costs.values())


@pytest.mark.slow
def test_block_costs_are_measured_for_a_pair_by_the_compiled_kernels():
    from stokesfil.model.scene import pair_scene

    c = timing.component_costs(pair_scene(separation=0.7, base_moment=2.0),
                               target_seconds=0.002, repeats=1)
    assert set(c) == COST_KEYS
    assert all(v > 0 and math.isfinite(v) for v in c.values())
