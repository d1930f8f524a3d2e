"""The hard cases: every registered method at its default settings on scenes that stress it.

omega is compared with a tight reference (CVODE BDF, rtol = atol = 1e-10, cross-checked with
scipy Radau at rtol = atol = 1e-9; without scikit-sundae: Radau at 1e-10 checked by ros2 at
1e-8); each row records steps, RHS evaluations, wall time, or the error the run stopped with.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ... import observables as obs
from ...errors import IntegrationError, ParameterError
from ...integrators import integrate
from ...integrators.registry import METHODS
from ...model.scene import Scene, pair_scene, single_scene
from ..engine import StudyContext, StudyResult, progress_counter
from . import SUITE
from .bisection import STRAIN_BOUND
from .report import hard_cases_body


@dataclass(frozen=True)
class HardCase:
    """A scene that stresses the integrators, run to T; omega over [t_from, T]."""

    name: str
    description: str
    scene: Scene
    t_end: float
    t_from: float


def hard_cases(quick: bool = False) -> list[HardCase]:
    """The hard-case list (module docstring); quick: two shorter cases for CI."""
    theta_wide = 0.45 * math.pi
    cases = [
        HardCase("baseline", "paper parameters (control): M_b=1, N=20, K=5000, eps=ds, "
                 "Theta=0.15pi", single_scene(1.0), 5.0, 1.0),
        HardCase("Mb5", "M_b = 5 (fast beat, ~100 cycles per T)", single_scene(5.0), 1.0, 0.25),
        HardCase("K5e4", "K = 5e4 (10x stiffer tension)", single_scene(1.0, stiffness=5e4),
                 5.0, 1.0),
        HardCase("N80", "N = 80, eps = ds = 0.0125", single_scene(1.0, n_segments=80), 5.0,
                 1.0),
        HardCase("Theta045", "Theta = 0.45 pi (nodes come within ~0.01 l of the wall)",
                 single_scene(1.0, theta_left=-theta_wide, theta_right=theta_wide), 20.0, 1.0),
        HardCase("pair041", "pair at d = 0.41, dphi(0) = 0.49 (near-simultaneous switches)",
                 pair_scene(0.41, 0.49, 1.0), 10.0, 1.0),
        HardCase("tilted", "tilted switch theta_L = 0.1 pi, theta_R = 0.4 pi",
                 single_scene(1.0, theta_left=0.1 * math.pi, theta_right=0.4 * math.pi),
                 8.0, 1.0),
    ]
    if quick:
        short = {"K5e4": 3.0, "tilted": 5.0}
        cases = [HardCase(c.name, c.description, c.scene, short[c.name], c.t_from)
                 for c in cases if c.name in short]
    return cases


def _run_summary(case: HardCase, method: str, **settings: Any) -> dict[str, Any]:
    """Run one method on one case; never raises for a failed run (the error is recorded)."""
    wall0 = time.perf_counter()
    row: dict[str, Any] = {"case": case.name, "method": method, "T": case.t_end,
                           "t_from": case.t_from, **{k: v for k, v in settings.items()}}
    try:
        result = integrate(case.scene, method, case.t_end, **settings)
    except IntegrationError as exc:
        row.update(status="error", stable=False, message=str(exc),
                   wall_seconds=time.perf_counter() - wall0)
        return row
    except ParameterError as exc:  # e.g. an optional peer that is not installed
        row.update(status="unavailable", stable=None, message=str(exc),
                   wall_seconds=time.perf_counter() - wall0)
        return row
    strain = obs.length_error_max(result)
    omegas = [obs.frequency(result, k, case.t_from) for k in range(case.scene.n_filaments)]
    stable = bool(strain < STRAIN_BOUND)
    row.update(
        status="ok" if stable else "strain", stable=stable,
        message="" if stable else f"max strain {strain:.3g} >= bound {STRAIN_BOUND:g}",
        omega=omegas, max_strain=strain, events=int(result.event_t.size),
        **_lowest_nodes(result),
        stats=result.stats, steps=result.stats.get("steps"),
        rhs_evals=result.stats.get("rhs_evals"), wall_seconds=time.perf_counter() - wall0,
        dt=result.settings.get("dt"), rtol=result.settings.get("rtol"),
    )
    return row


def _lowest_nodes(result) -> dict[str, float]:
    """Lowest z over the samples: of the first free node (a segment from the base) and of
    every node beyond it (state layout of :mod:`stokesfil.model.system`)."""
    n = result.scene.n_segments
    z = result.y[:, 1::2].reshape(result.y.shape[0], result.scene.n_filaments, n)
    return {"min_height_first_node": float(z[:, :, 0].min()),
            "min_height_other_nodes": float(z[:, :, 1:].min())}


def reference_methods() -> tuple[tuple[str, float], tuple[str, float]]:
    """(reference, cross-check) as (method, rtol = atol)."""
    try:
        import sksundae  # noqa: F401

        return ("cvode", 1e-10), ("scipy-radau", 1e-9)
    except ImportError:
        return ("scipy-radau", 1e-10), ("ros2", 1e-8)


def _omega_error(omega, ref) -> float | None:
    if omega is None or ref is None:
        return None
    errs = [abs(a - b) / abs(b) for a, b in zip(omega, ref, strict=True)
            if np.isfinite(a) and np.isfinite(b) and b != 0]
    if len(errs) != len(ref):
        return None
    return float(max(errs))


def hard_case_methods(requested: list[str] | None) -> list[str]:
    """The methods of the table (default all registered); one-line ParameterError for an
    unknown name (the command calls it before any work)."""
    names = requested or list(METHODS)
    bad = [n for n in names if n not in METHODS]
    if bad:
        raise ParameterError(f"--methods must be among {', '.join(METHODS)}, got {bad}")
    return names


def run_hard_cases(methods: list[str] | None = None, quick: bool = False,
                   progress: bool = True) -> dict[str, Any]:
    names = hard_case_methods(methods)
    (ref_m, ref_tol), (chk_m, chk_tol) = reference_methods()
    cases = hard_cases(quick)
    per_case = len(names) + (1 if quick else 2)
    bar = progress_counter(progress, len(cases) * per_case, "hard cases")
    out_cases = []
    for case in cases:
        def step(label: str, bar=bar, case=case) -> None:
            if bar is not None:
                bar.set_description(f"{case.name} {label}")

        step(f"reference {ref_m}")
        ref = _run_summary(case, ref_m, rtol=ref_tol, atol=ref_tol)
        if bar is not None:
            bar.update(1)
        check = None
        if not quick:
            step(f"cross-check {chk_m}")
            check = _run_summary(case, chk_m, rtol=chk_tol, atol=chk_tol)
            if bar is not None:
                bar.update(1)
        ref_omega = ref.get("omega") if ref["status"] == "ok" else None
        rows = []
        for m in names:
            step(m)
            row = _run_summary(case, m)
            row["omega_rel_error"] = _omega_error(row.get("omega"), ref_omega)
            rows.append(row)
            if bar is not None:
                bar.update(1)
        out_cases.append({
            "name": case.name, "description": case.description, "T": case.t_end,
            "eps": case.scene.regularization,
            "t_from": case.t_from, "reference": ref, "cross_check": check,
            "reference_uncertainty": _omega_error(check.get("omega"), ref_omega)
            if check else None,
            "rows": rows,
        })
    if bar is not None:
        bar.close()
    return {"reference": {"method": ref_m, "rtol": ref_tol, "atol": ref_tol},
            "cross_check": None if quick else {"method": chk_m, "rtol": chk_tol,
                                               "atol": chk_tol},
            "strain_bound": STRAIN_BOUND, "quick": quick, "cases": out_cases}


@SUITE.register("hard_cases")
def hard_cases_study(ctx: StudyContext) -> StudyResult:
    """Every method of ``ctx.options["methods"]`` (default: all registered) on the cases of
    :func:`hard_cases`."""
    data = run_hard_cases(ctx.options.get("methods"), ctx.mode == "quick",
                          progress=ctx.options.get("progress", True))
    failing = sorted({r["method"] for c in data["cases"] for r in c["rows"]
                      if r["status"] != "ok"})
    summary = f"{len(data['cases'])} cases" + (
        f"; stopped or over the strain bound somewhere: {', '.join(failing)}" if failing else "")
    return StudyResult("hard_cases", "INFO", data=data, summary=summary,
                       body=hard_cases_body(data))
