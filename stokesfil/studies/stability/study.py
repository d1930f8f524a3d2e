"""The stability study: which configurations are bisected, to which horizon, and its result.

* Horizons: T_h = 2 at the paper's parameters (N = 20, K = 5000, eps = ds, Theta = 0.15 pi;
  three switches at M_b = 1, about 85 at M_b = 3). In the K and N scans (M_b = 1) the
  explicit methods run T_h = min(1, 40 000 dt_spectral) (an unstable mode 0.1 % past its
  limit grows by e^80 in 40 000 steps; at N = 80 or K = 5e4 this horizon is short and holds
  no switch, so the scan tests the spectrum of the early beat only); the semi-implicit method
  runs T_h = 1 in the scans.
* Bisection (:mod:`.bisection`): factor 1.1 from the spectral estimate for the explicit
  methods, resolved to hi / lo - 1 <= 0.5 %; factor 4 down from the cap dt = 1e-2 for the
  semi-implicit one, to 2 %. The reported limit is the largest stable dt tried (lo), next to
  the first unstable one (hi); the semi-implicit method reports "stable up to the cap" when
  dt = 1e-2 passes.
* Spectral estimates: at the straight initial state (t = 0), and the minimum over 25 states
  along a ros2 reference run to the same horizon.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from ...errors import ParameterError
from ...integrators.registry import METHODS
from ...integrators.spectral import spectral_dt_limit
from ...model.scene import PAPER_THETA, Scene, single_scene
from ..engine import StudyContext, StudyResult, progress_counter
from . import SUITE
from .bisection import (
    REL_WIDTH,
    SAMPLES_PER_TRIAL,
    STRAIN_BOUND,
    Trial,
    bisect_stable_dt,
    run_trial,
    spectral_limits,
)
from .report import stability_body, stability_figure, stability_summary_line

#: the explicit methods are resolved to this width so the ratio to the spectral estimate shows
REL_WIDTH_EXPLICIT = 0.005
#: horizon at the paper's parameters (full mode; quick mode uses QUICK_HORIZON)
PAPER_HORIZON = 2.0
QUICK_HORIZON = 0.5
#: explicit scan horizon: this many steps at the spectral limit, at most SCAN_HORIZON_MAX
SCAN_STEPS = 40_000
SCAN_HORIZON_MAX = 1.0
#: the semi-implicit method is bisected up to this step
IMPLICIT_CAP = 1e-2
#: dt grid of the semi-implicit strain profile at the paper's parameters: cap * 2^(-k/2)
PROFILE_POINTS = 9
FIGURE = "stability.png"


def fixed_step_methods(requested: list[str] | None) -> tuple[list[str], list[str]]:
    """(methods to bisect, requested methods skipped because they adapt their step);
    one-line ParameterError for an unknown name or when none is left to bisect (the command
    calls it before any work, so bad input never becomes a FAIL in the report)."""
    names = requested or [n for n, m in METHODS.items()
                          if m.info.kind == "native" and not m.info.adaptive]
    bad = [n for n in names if n not in METHODS]
    if bad:
        raise ParameterError(f"--methods must be among {', '.join(METHODS)}, got {bad}")
    keep = [n for n in names if METHODS[n].info.kind == "native" and not METHODS[n].info.adaptive]
    if not keep:
        fixed = [n for n, m in METHODS.items() if m.info.kind == "native" and not m.info.adaptive]
        raise ParameterError(f"--methods: no fixed-step method to bisect among {names} "
                             f"(adaptive methods are skipped; fixed-step: {', '.join(fixed)})")
    return keep, [n for n in names if n not in keep]


def _is_explicit(method: str) -> bool:
    return METHODS[method].info.treatment == "explicit"


def study_config(label: str, group: str, scene: Scene, method: str, horizon: float,
                 progress_bar=None, profile: bool = False) -> dict[str, Any]:
    """Bisect one method on one scene and compare with the spectral estimate.

    profile : also run a fixed dt grid (implicit methods) to show the strain against dt
    """
    spec = spectral_limits(scene, method, horizon)
    explicit = _is_explicit(method)
    if explicit:
        start = spec["t0"] if spec["t0"] else 1e-5
        result = bisect_stable_dt(scene, method, horizon, start, factor=1.1,
                                  rel_width=REL_WIDTH_EXPLICIT,
                                  on_trial=_ticker(progress_bar))
    else:
        result = bisect_stable_dt(scene, method, horizon, IMPLICIT_CAP, factor=4.0,
                                  cap=IMPLICIT_CAP, on_trial=_ticker(progress_bar))
    row: dict[str, Any] = {
        "label": label, "group": group, "method": method, "explicit": explicit,
        "horizon": horizon, "N": scene.n_segments, "K": scene.stiffness,
        "Mb": scene.filaments[0].base_moment, "eps": scene.regularization,
        "largest_stable_dt": result.lo,
        "first_unstable_dt": result.hi, "rel_width": result.rel_width,
        "stable_up_to_cap": result.capped, "cap": IMPLICIT_CAP if not explicit else None,
        "spectral_t0": spec["t0"], "spectral_trajectory_min": spec["trajectory_min"],
        "spectral_trajectory_min_t": spec["trajectory_min_t"],
        "ratio_to_spectral_t0": _ratio(result.lo, spec["t0"]),
        "ratio_to_spectral_trajectory_min": _ratio(result.lo, spec["trajectory_min"]),
        "trials": [asdict(t) for t in result.trials],
    }
    stable_strains = [t.max_strain for t in result.trials if t.stable]
    row["max_strain_of_stable_trials"] = max(stable_strains) if stable_strains else None
    reached = [t.dt for t in result.trials if t.reason != "diverged"]
    row["diverged_trials"] = sum(t.reason == "diverged" for t in result.trials)
    row["largest_dt_without_divergence"] = max(reached) if reached else None
    if profile:
        # the bisection assumes one threshold; this grid shows whether the strain verdict
        # of the (L-stable) semi-implicit method is monotone in dt at all
        grid = IMPLICIT_CAP * 2.0 ** (-0.5 * np.arange(PROFILE_POINTS))
        row["strain_profile"] = [asdict(run_trial(scene, method, float(dt), horizon))
                                 for dt in grid]
    return row


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or not b else a / b


def _ticker(bar):
    if bar is None:
        return None

    def tick(trial: Trial) -> None:
        bar.set_postfix_str(f"dt={trial.dt:.3g} {'ok' if trial.stable else trial.reason}")

    return tick


def scan_horizon(scene: Scene, method: str) -> float:
    """Horizon of the K and N scans (module docstring)."""
    if not _is_explicit(method):
        return SCAN_HORIZON_MAX
    system = scene.system()
    y0, alpha0 = scene.initial_state()
    limit = spectral_dt_limit(system, alpha0, y0, method="euler")
    return float(min(SCAN_HORIZON_MAX, SCAN_STEPS * limit))


def stability_configs(methods: list[str], quick: bool) -> list[tuple[str, str, Scene, str, float]]:
    """(label, group, scene, method, horizon) of every bisection of the study."""
    configs = []
    moments = (1.0,) if quick else (1.0, 3.0)
    horizon = QUICK_HORIZON if quick else PAPER_HORIZON
    for mb in moments:
        for m in methods:
            configs.append((f"paper Mb={mb:g}", "paper", single_scene(mb), m, horizon))
    if quick:
        return configs
    for k in (500.0, 5000.0, 5e4):
        for m in methods:
            sc = single_scene(1.0, stiffness=k)
            configs.append((f"K={k:g}", "K", sc, m, scan_horizon(sc, m)))
    for n in (10, 20, 40, 80):
        for m in methods:
            sc = single_scene(1.0, n_segments=n)
            configs.append((f"N={n}", "N", sc, m, scan_horizon(sc, m)))
    return configs


def run_stability_study(methods: list[str], quick: bool = False,
                        progress: bool = True) -> list[dict[str, Any]]:
    configs = stability_configs(methods, quick)
    rows = []
    bar = progress_counter(progress, len(configs), "stability")
    for label, group, scene, method, horizon in configs:
        if bar is not None:
            bar.set_description(f"{label} {method}")
        profile = group == "paper" and not _is_explicit(method) and not quick
        rows.append(study_config(label, group, scene, method, horizon, bar, profile))
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return rows


@SUITE.register("stability")
def stability_study(ctx: StudyContext) -> StudyResult:
    """Bisect every method of ``ctx.options["methods"]`` (default: all fixed-step) on the
    configurations of :func:`stability_configs`; figure ``stability.png``."""
    quick = ctx.mode == "quick"
    methods, skipped = fixed_step_methods(ctx.options.get("methods"))
    rows = run_stability_study(methods, quick, progress=ctx.options.get("progress", True))
    settings = {"strain_bound": STRAIN_BOUND, "rel_width": REL_WIDTH,
                "rel_width_explicit": REL_WIDTH_EXPLICIT,
                "paper_horizon": QUICK_HORIZON if quick else PAPER_HORIZON,
                "scan_steps": SCAN_STEPS, "scan_horizon_max": SCAN_HORIZON_MAX,
                "implicit_cap": IMPLICIT_CAP, "paper_theta": PAPER_THETA,
                "samples_per_trial": SAMPLES_PER_TRIAL, "quick": quick, "methods": methods,
                "skipped": skipped}
    stability_figure(settings, rows, ctx.figure_dir / FIGURE)
    return StudyResult("stability", "INFO", data={"settings": settings, "rows": rows},
                       figures=[FIGURE], summary=stability_summary_line(rows),
                       body=stability_body(settings, rows))
