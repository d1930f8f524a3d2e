"""Run kind ``filament-row``: a row of n filaments along x (docs/model.md §6, rows), from
phases k dphi0 ahead of each other or random ones (``start_seed``), with the metachronal
wave each run settles into: wave number and its spread over the neighbours, Kuramoto R,
the lock time, each filament's omega, the work.

``stokesfil sweep --kind filament-row --filaments 8 --Mb 1,2,3 --d 0.6,0.8 --start-seed 0:3:1``
maps how the wave depends on M_b, d and the start.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.parameters import (
    MAX_FILAMENTS,
    MIN_SEPARATION,
    PHASE_DIFFERENCE,
    ROW_AXES,
    SEPARATION,
)
from .kinds import Column, Param, RunKind, register_kind
from .pair import (
    MODEL_VERSION,
    RUN_PARAMS,
    SCENE_PARAMS,
    WORK_COLUMNS,
    _integrate,
    _work,
    model_version_of,
    resolve_common,
    warm,
)

ROW_PARAMS = (
    (Param("filaments", int, 8, f"filaments in the row (3 .. {MAX_FILAMENTS})", low=3,
           high=MAX_FILAMENTS, low_open=False, high_open=False),)
    + SCENE_PARAMS[:1]
    + (Param("d", float, 0.7, f"spacing of the bases (l), > {MIN_SEPARATION:g}",
             **SEPARATION.kwargs()),
       Param("dphi0", float, 0.0, "start: each filament this many cycles ahead of the one "
             "before (unless start_seed is given)", **PHASE_DIFFERENCE.kwargs()),
       Param("start_seed", int, None, "start: phases of filaments 2..n ~ U(-0.5, 0.5) from "
             "this seed (default: the dphi0 ladder)", low=0, low_open=False),
       Param("row_axis", str, "x", "the axis the row stands along (y: across the beat "
             "plane, a 3D run)", choices=ROW_AXES, sweepable=False))
    + SCENE_PARAMS[1:]
    + (Param("no_coupling", bool, False, "no hydrodynamic coupling between the filaments",
             sweepable=False),)
    + RUN_PARAMS
)


def resolve_row(params: dict[str, Any]) -> dict[str, Any]:
    p = resolve_common(params)
    if p.get("start_seed") is not None:
        p["dphi0"] = 0.0  # not read: one key per computation
    return p


def run_row(p: dict[str, Any]) -> dict[str, Any]:
    """One row run: its wave over [T*, T] (observables.row), every omega, the work."""
    from .. import observables as obs

    result = _integrate(p, p["T"])
    summary = obs.summarize(result, p["Tstar"])
    row = summary["row"]
    omegas = summary["omega"]
    return {"wave_number": row.get("wave_number"),
            "wave_number_spread": row.get("wave_number_spread"),
            "kuramoto": row.get("kuramoto_mean"),
            "locked_from_t": row.get("locked_from_t"),
            "max_lag_drift": (float(np.max(row["neighbour_lag_drift"]))
                              if "neighbour_lag_drift" in row else None),
            "neighbour_lags": row.get("neighbour_lags"),
            "omega_mean": (float(np.mean(omegas)) if all(w == w for w in omegas) else None),
            "omega_spread": (float(np.ptp(omegas)) if all(w == w for w in omegas) else None),
            "length_error_max": obs.length_error_max(result), **_work(result)}


def row_sweep_figure(rows: list[dict[str, Any]], out_dir) -> list[Any]:
    """``rows_wave.png``: wave number (bars: its spread over the neighbours) and Kuramoto R
    of every ok row run against M_b, one colour per d, a filled marker where the row locked;
    failed runs are counted in the title."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in rows if r["kind"] == "filament-row"]
    ok = [r for r in runs if r["status"] == "ok"]
    if not ok:
        return []
    ds = sorted({r["params"]["d"] for r in ok})
    fig, (ax_k, ax_r) = plt.subplots(1, 2, figsize=(11, 4.3))
    for j, d in enumerate(ds):
        color = f"C{j}"
        for i, r in enumerate(x for x in ok if x["params"]["d"] == d):
            res, mb = r["results"], r["params"]["Mb"]
            offset = 0.03 * (j - (len(ds) - 1) / 2)
            locked = res["locked_from_t"] is not None
            ax_k.errorbar(mb + offset, res["wave_number"], yerr=res["wave_number_spread"],
                          fmt="o" if locked else "o", mfc=color if locked else "white",
                          color=color, capsize=2, label=f"d = {d:g}" if i == 0 else None)
            ax_r.plot(mb + offset, res["kuramoto"], "o", mfc=color if locked else "white",
                      color=color, label=f"d = {d:g}" if i == 0 else None)
    n_f = sorted({r["params"]["filaments"] for r in ok})
    ax_k.axhline(0.0, color="0.6", lw=0.8)
    ax_k.set_xlabel("M_b")
    ax_k.set_ylabel("wave number kappa (cycles / l); bar: spread")
    ax_k.set_title("metachronal wave (> 0 towards +x); filled: locked", fontsize=9)
    ax_r.set_xlabel("M_b")
    ax_r.set_ylabel("Kuramoto R over [T*, T]")
    ax_r.set_ylim(0, 1)
    ax_r.set_title("order parameter (1: one phase, 0: spread evenly)", fontsize=9)
    for ax in (ax_k, ax_r):
        ax.legend(fontsize=8)
    failed = len(runs) - len(ok)
    fig.suptitle(f"rows of {'/'.join(map(str, n_f))} filaments: {len(ok)} runs"
                 + (f" ({failed} refused or failed)" if failed else ""), fontsize=10)
    fig.tight_layout()
    path = Path(out_dir) / "rows_wave.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return [path]


ROW_KIND = register_kind(RunKind(
    name="filament-row",
    summary="a row of n filaments along x: the metachronal wave it settles into",
    params=ROW_PARAMS,
    run=run_row,
    columns=(Column("wave_number", "mean wave number kappa = -lag / d (cycles / l)", ".4f"),
             Column("wave_number_spread", "its standard deviation over the neighbours",
                    ".3f"),
             Column("kuramoto", "mean Kuramoto order parameter R over [T*, T]", ".3f"),
             Column("locked_from_t", "time after which every lag stays within 0.02", ".3g"),
             Column("omega_mean", "mean omega of the filaments (cycles / T)", ".5g"))
    + WORK_COLUMNS,
    model_version=MODEL_VERSION,
    model_version_of=model_version_of,
    resolve=resolve_row,
    warm=warm,
    figures=row_sweep_figure,
))
