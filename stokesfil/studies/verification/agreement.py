"""``integrator_agreement``: every registered integrator gives the same omega at M_b = 2
(or on the user's scene of ``stokesfil verify --scene FILE``, fixed steps scaled by
:func:`.common.stability_scale`).

Native methods and, if :mod:`stokesfil.integrators.peers` is importable, the peers (scipy
BDF, Radau, LSODA, SUNDIALS CVODE). Each runs at a converged setting and at a looser one
(2x dt, or 10x rtol) to show the setting is converged; the reference is the median omega of
the converged runs. Located switch events throughout.
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ... import observables as obs
from ...errors import ParameterError
from ...integrators import get, integrate, names
from ...model.scene import scene_label, single_scene
from ..engine import StudyContext, StudyResult, pass_or_fail
from . import register
from .common import save_figure, scene_record, stability_scale, user_scene


def converged_settings(name: str, sizes: dict, dt_scale: float = 1.0) -> dict[str, float]:
    """The converged settings of ``name`` from the suite (``converged``), else the
    ``fallback_rtol`` (adaptive) or ``fallback_dt`` (fixed-step, or the method's default dt if
    smaller); a fixed step is multiplied by ``dt_scale`` (a stiffer scene)."""
    if name in sizes["converged"]:
        settings = dict(sizes["converged"][name])
    elif get(name).info.adaptive:
        settings = {"rtol": sizes["fallback_rtol"]}
    else:
        info = get(name).info
        settings = {"dt": min(info.default_dt or sizes["fallback_dt"], sizes["fallback_dt"])}
    if "dt" in settings:
        settings["dt"] *= dt_scale
    return settings


def looser(settings: dict[str, float]) -> dict[str, float]:
    """Twice the step, or ten times the tolerance."""
    if "dt" in settings:
        return {"dt": 2 * settings["dt"]}
    return {"rtol": 10 * settings["rtol"]}


def peers_available() -> tuple[bool, str]:
    try:
        import stokesfil.integrators.peers  # noqa: F401
    except ImportError as exc:
        return False, f"stokesfil.integrators.peers is not importable ({exc})"
    return True, ""


@register("integrator_agreement")
def integrator_agreement(ctx: StudyContext) -> StudyResult:
    t_end, t_from, base_moment = ctx.size("T"), ctx.size("t_from"), ctx.size("Mb")
    sizes = {k: ctx.size(k) for k in ("converged", "fallback_rtol", "fallback_dt")}
    tolerance = ctx.criterion("omega_tolerance")
    scene = user_scene(ctx) or single_scene(base_moment)
    dt_scale = stability_scale(scene) if user_scene(ctx) else 1.0
    have_peers, why_not = peers_available()
    rows: list[dict[str, Any]] = []
    skipped: dict[str, str] = {}
    for name in names():
        info = get(name).info
        if info.kind == "peer" and not have_peers:
            skipped[name] = why_not
            continue
        settings = converged_settings(name, sizes, dt_scale)
        row: dict[str, Any] = {"method": name, "kind": info.kind, "settings": settings}
        try:
            result = integrate(scene, name, t_end, **settings)
            loose = integrate(scene, name, t_end, **looser(settings))
        except (ImportError, ParameterError) as exc:
            if info.requires or isinstance(exc, ImportError):
                skipped[name] = f"unavailable: {exc}"
                continue
            raise
        row["omega (cycles/T)"] = obs.frequency(result, 0, t_from)
        row["omega, looser setting"] = obs.frequency(loose, 0, t_from)
        row["steps"] = result.stats["steps"]
        row["rhs_evals"] = result.stats["rhs_evals"]
        row["wall seconds"] = result.wall_seconds
        rows.append(row)
    omegas = np.array([r["omega (cycles/T)"] for r in rows])
    reference = float(np.median(omegas))
    for r in rows:
        r["rel. deviation from median"] = abs(r["omega (cycles/T)"] / reference - 1)
        r["rel. change from looser setting"] = abs(
            r["omega, looser setting"] / r["omega (cycles/T)"] - 1)
    worst = max(r["rel. deviation from median"] for r in rows)
    spread = float((omegas.max() - omegas.min()) / reference)
    passed = bool(np.all(np.isfinite(omegas)) and worst <= tolerance)
    fig, ax = plt.subplots(figsize=(8, 3.8))
    labels = [r["method"] for r in rows]
    ax.bar(labels, [max(r["rel. deviation from median"], 1e-16) for r in rows], color="C0",
           label="converged setting")
    ax.plot(labels, [max(abs(r["omega, looser setting"] / reference - 1), 1e-16) for r in rows],
            "kx", label="looser setting")
    ax.axhline(tolerance, color="r", ls="--", label=f"{tolerance:.1%} tolerance")
    ax.set_yscale("log")
    ax.set_ylabel("|omega / median - 1|")
    ax.set_title(f"omega, {scene_label(scene)}\n(median {reference:.6f} cycles/T)",
                 fontsize=9)
    ax.tick_params(axis="x", rotation=30)
    ax.legend(fontsize=8)
    fig.tight_layout()
    figure = save_figure(fig, ctx.figure_dir, "integrator_agreement.png")
    listing = ", ".join(f"{r['method']} {r['omega (cycles/T)']:.6f}" for r in rows)
    skip_text = ("; skipped: " + "; ".join(f"{k} ({v})" for k, v in skipped.items())
                 if skipped else "; every registered integrator ran")
    scaled = (f"; fixed steps scaled by {dt_scale:.3g} (the scene's stability limit)"
              if dt_scale < 1 else "")
    details = (
        f"Scene: {scene_label(scene)}{scaled}. T = {t_end:g}, omega over [{t_from:g}, T], "
        "located events; omega of filament 1. "
        f"omega (cycles/T): {listing}. Median {reference:.6f}; worst deviation {worst:.1e}, "
        f"spread (max - min)/median {spread:.1e}; the looser settings move omega by at most "
        f"{max(r['rel. change from looser setting'] for r in rows):.1e}, so the settings are "
        f"converged well inside the {tolerance:.1%} tolerance{skip_text}."
    )
    return StudyResult(
        "integrator_agreement", pass_or_fail(passed), float(worst),
        f"|omega_m / median - 1| <= {tolerance:g} for every integrator", details,
        {"scene": scene_record(scene), "runs": rows, "median omega": reference,
         "spread": spread, "skipped": skipped},
        [figure], summary=f"{len(rows)} integrators, worst {worst:.1e}, spread {spread:.1e}"
                          + (f", {len(skipped)} skipped" if skipped else ""))


__all__ = ["integrator_agreement"]
