"""Asymmetric beats (issue 37): the effective stroke a beat pumps towards, the distinct
locked lags of a map cell, and the lag maps drawn from store rows."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from stokesfil.integrators import integrate
from stokesfil.model.scene import single_scene
from stokesfil.observables import pumping
from stokesfil.observables.row import LAG_CLUSTER_GAP, lag_clusters
from stokesfil.sweep.figures import cells, lag_states, pair_sweep_figures


def beat(theta_left: float, theta_right: float, alpha: int = 1):
    """One filament at M_b = 2, N = 10, T = 6, straight and normal to the wall at t = 0,
    targets in units of pi."""
    scene = single_scene(2.0, n_segments=10, theta_left=theta_left * math.pi,
                         theta_right=theta_right * math.pi, alpha=alpha)
    return integrate(scene, "bdf", 6.0)


def test_a_symmetric_beat_pumps_nowhere_and_mirrored_tilts_pump_opposite_ways():
    """The symmetric switch pumps less than 1 % of its mean |sum f_x z| (no stroke named);
    the paper's tilt (0.1 pi, 0.4 pi) pumps towards +x, and its mirror image (-0.4 pi,
    -0.1 pi, started with alpha = -1) pumps towards -x by the same amount (the model is
    symmetric under x -> -x; to 2e-3 relative: the mirror's left switch is the original's
    right one, so its window of whole beats starts half a beat later, in a beat that is
    still settling; 4.4e-4 here)."""
    symmetric = pumping(beat(-0.15, 0.15), 0, 3.0)
    assert symmetric["stroke"] is None and "symmetric" in symmetric["pumping_note"]
    assert abs(symmetric["pumping"]) < 0.01 * symmetric["pumping_scale"]
    tilted = pumping(beat(0.1, 0.4), 0, 3.0)
    mirrored = pumping(beat(-0.4, -0.1, alpha=-1), 0, 3.0)
    assert tilted["stroke"] == "+x" and mirrored["stroke"] == "-x"
    assert tilted["pumping"] > 0.05 * tilted["pumping_scale"]  # 0.074 at N = 10
    # the mirror image beats half a period apart, so the samples (multiples of sample_dt)
    # meet its beats at other phases: the whole-beat means differ by the sampled
    # quadrature, measured 1.1e-4 of the scale; the test allows 1e-3, 10x below the 1 %
    # resolution the stroke is read at
    assert mirrored["pumping"] == pytest.approx(-tilted["pumping"],
                                                abs=1e-3 * tilted["pumping_scale"])


def test_pumping_is_not_measured_without_two_beats_in_the_window():
    result = beat(0.1, 0.4)
    late = pumping(result, 0, 5.9)
    assert late["pumping"] is None and late["stroke"] is None
    assert late["pumping_note"].startswith("pumping not measured: fewer than two left")


def test_lag_clusters_join_lags_across_the_wrap_and_split_at_gaps():
    """Lags near +-0.5 form one cluster (the circle wraps); gaps wider than
    LAG_CLUSTER_GAP split clusters; the most populated comes first."""
    lags = [0.49, -0.49, 0.48, 0.1, 0.1 + 0.9 * LAG_CLUSTER_GAP, 0.3]
    found = lag_clusters(lags)
    assert [c["count"] for c in found] == [3, 2, 1]
    assert abs(abs(found[0]["lag"]) - 0.4933) < 1e-3
    assert found[1]["lag"] == pytest.approx(0.1 + 0.45 * LAG_CLUSTER_GAP)
    assert lag_clusters([]) == []
    assert len(lag_clusters([0.0, 1.1 * LAG_CLUSTER_GAP])) == 2


def pair_row(mb: float, d: float, dphi0: float | None, mc: int | None, lag: float | None,
             locked: bool, q: float = 0.4) -> dict:
    params = {"Mb": mb, "d": d, "dphi0": dphi0 if dphi0 is not None else 0.1 * (mc or 0),
              "N": 20, "K": 5000.0, "eps": 0.05, "T": 20.0, "Tstar": 15.0,
              "integrator": "bdf", "rtol": 3.16e-6, "atol": 3.16e-6}
    return {"kind": "filament-pair", "status": "ok", "params": params, "mc_index": mc,
            "wall_seconds": 1.0,
            "results": {"Q": q, "omega_1": 1.0, "omega_2": 1.0, "lag_mean": lag,
                        "lag_locked": locked}}


def test_a_cell_with_two_populated_lags_is_multistable_and_unlocked_runs_do_not_count():
    rows = [pair_row(2.0, 0.7, 0.01, None, 0.31, True),
            pair_row(2.0, 0.7, 0.49, None, -0.30, False)]
    rows += [pair_row(2.0, 0.7, None, k, lag, True)
             for k, lag in enumerate([0.30, 0.31, 0.32, -0.35, -0.36])]
    rows += [pair_row(2.0, 0.7, None, 5, 0.0, False), pair_row(2.0, 0.7, None, 6, None, False)]
    setting = {k: v for k, v in rows[0]["params"].items() if k not in ("Mb", "d", "dphi0")}
    cell = cells(rows, setting)[(2.0, 0.7)]
    assert cell["lag"][0.01] == pytest.approx(0.31) and np.isnan(cell["lag"][0.49])
    assert cell["mc_locked"] == 5
    states = lag_states(cell)
    assert [s["count"] for s in states] == [3, 2]
    assert states[0]["lag"] == pytest.approx(0.31, abs=1e-9)
    assert states[1]["lag"] == pytest.approx(-0.355, abs=1e-9)


def test_the_lag_maps_are_drawn_from_rows_that_carry_lags(tmp_path):
    rows = []
    for mb in (1.0, 2.0):
        for d in (0.6, 0.8):
            rows += [pair_row(mb, d, start, None, -0.3 * mb * d, True) for start in (0.01, 0.49)]
            rows += [pair_row(mb, d, None, k, -0.3 * mb * d + 0.001 * k, True) for k in range(3)]
    written = {p.name for p in pair_sweep_figures(rows, tmp_path)}
    assert "fig8_lag_maps.png" in written
    summary = json.loads((tmp_path / "pair_summary.json").read_text())
    cell = next(c for c in summary["cells"] if c["Mb"] == 2.0 and c["d"] == 0.8)
    assert cell["lag_states"] == 1 and cell["mc_locked"] == 3
    assert cell["lag_by_dphi0"]["0.01"] == pytest.approx(-0.48)
