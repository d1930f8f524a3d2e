"""``mms_space_rft``, ``mms_space_sbt``: code verification in space by a manufactured solution.

One filament under rft or sbt (docs/model.md §9) is given the steady centreline r*(s) of
:mod:`stokesfil.model.manufactured_space` and the velocity source that makes r* an exact
solution of the *continuum* equations (for sbt the nonlocal integral of the manufactured
force by composite Gauss-Legendre far finer than any N). Each N starts at r*(s_n) and runs
bdf to T; the error is |r_h(s_n, T) - r*(s_n)| over the free nodes, in three norms: max
(graded), RMS over the nodes (graded) and max over s <= ``interior`` (reported). The
observed order on the two finest N must be ``order`` within ``order_tolerance``.

Why a fixed T and not "until steady": the base is a pivot with a prescribed moment, and the
elastic forces do not change under a rigid rotation about it, so the manufactured steady
state is nearly neutral in that rotation (the discrete Jacobian's eigenvalue closest to 0 is
+0.03 / T for rft, between -0.007 and +0.04 for sbt at N = 20..80, against -69 and -40 for
the slowest bending mode): the discrete run drifts along it at the rate of the
discretization error and never settles. r* is the exact solution of the initial-value
problem on [0, T] all the same; T is many bending relaxation times, short against the
rotation's.

Validity, as in convergence_N: the time error (bdf at ``rtol`` against ``control_rtol`` at
the finest N) must be below ``time_error_fraction`` of the finest error, and the sbt source's
quadrature error (the default rule against twice the panels and four more points) below
``quadrature_fraction`` of it; otherwise the check FAILs whatever the orders.
"""

from __future__ import annotations

import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ...integrators import integrate
from ...model.manufactured_space import SpaceManufacturedScene, quadrature_difference
from ...model.scene import scene_label, single_scene
from ..convergence import observed_order
from ..engine import StudyContext, StudyResult, pass_or_fail
from . import register
from .common import loglog_with_slopes, save_figure

NORMS = ("max", "rms", "interior")
#: the key of a run's drift: max |dy/dt| over its last sample interval (l / T)
DRIFT = "drift |dy/dt| at T"


def space_errors(mms: SpaceManufacturedScene, t_end: float, rtol: float,
                 interior: float) -> dict[str, Any]:
    """One run of the manufactured scene to t_end: its errors against r*(s_n) (l) in the
    three norms, the node errors (N,), the drift (max |dy/dt| over the last sample interval,
    l / T) and the
    run's steps and switch events."""
    r = integrate(mms, "bdf", t_end, rtol=rtol, max_strain=1.0)
    nodes = mms.nodes()
    diff = (r.y_end[:-1] - mms.exact_state()).reshape(-1, 2)
    err = np.hypot(diff[:, 0], diff[:, 1])
    rate = np.abs(np.diff(r.y[-2:, :-1], axis=0)).max() / max(np.diff(r.t[-2:])[0], 1e-300)
    return {"N": int(nodes.size), "max": float(err.max()),
            "rms": float(np.sqrt(np.mean(err ** 2))),
            "interior": float(err[nodes <= interior].max()),
            "worst node": int(np.argmax(err)) + 1, "node errors": err.tolist(),
            DRIFT: float(rate), "steps": int(r.stats["steps"]),
            "events": int(r.event_t.size)}


def finest_order(n_values, errors) -> float:
    """Observed order in N on the two finest N (the asymptotic rate), nan if unusable."""
    e = np.asarray(errors[-2:], float)
    if e.size < 2 or not np.all(np.isfinite(e) & (e > 0)):
        return math.nan
    return float(-observed_order(np.asarray(n_values[-2:], float), e)["slope"])


@register("mms_space_sbt")  # decorators apply bottom up: registered in report order
@register("mms_space_rft")
def mms_space(ctx: StudyContext) -> StudyResult:
    """The manufactured steady centreline under the check's hydrodynamics (module
    docstring); PASS when the max and RMS errors converge at the expected order and the
    time and quadrature errors are small against the finest error."""
    check = ctx.name or "mms_space"
    hydrodynamics = ctx.size("hydrodynamics")
    n_values = [int(n) for n in ctx.size("N")]
    t_end, rtol, control_rtol = (float(ctx.size(k)) for k in ("T", "rtol", "control_rtol"))
    base_moment, theta0, bend = (float(ctx.size(k)) for k in ("Mb", "theta0", "bend"))
    interior = float(ctx.size("interior"))
    order, tolerance = float(ctx.criterion("order")), float(ctx.criterion("order_tolerance"))
    time_fraction = float(ctx.criterion("time_error_fraction"))
    quadrature_fraction = float(ctx.criterion("quadrature_fraction"))

    def mms_at(n: int) -> SpaceManufacturedScene:
        return SpaceManufacturedScene(single_scene(base_moment, n_segments=n,
                                                   hydrodynamics=hydrodynamics),
                                      theta0=theta0, bend=bend)

    rows = [space_errors(mms_at(n), t_end, rtol, interior) for n in n_values]
    orders = {norm: finest_order(n_values, [r[norm] for r in rows]) for norm in NORMS}
    local = {norm: ([-p for p in observed_order(n_values, [r[norm] for r in rows])["local"]]
                    if all(r[norm] > 0 for r in rows) else []) for norm in NORMS}
    finest = mms_at(n_values[-1])
    control = space_errors(finest, t_end, control_rtol, interior)
    time_error = float(np.max(np.abs(np.subtract(control["node errors"],
                                                 rows[-1]["node errors"]))))
    quadrature = quadrature_difference(finest.scene, finest.centreline(), finest.nodes())
    smallest = rows[-1]["max"]
    valid = time_error < time_fraction * smallest and quadrature < quadrature_fraction * smallest
    graded = {norm: abs(orders[norm] - order) / tolerance if math.isfinite(orders[norm])
              else math.inf for norm in ("max", "rms")}
    no_switch = all(r["events"] == 0 for r in rows)
    worst = max(graded.values())
    passed = valid and no_switch and worst <= 1.0
    figure = _figure(rows, n_values, order, check, hydrodynamics, ctx.figure_dir)
    drifts = ", ".join(f"{r[DRIFT]:.2e}" for r in rows)
    table = "; ".join(f"N = {r['N']}: {r['max']:.3e} / {r['rms']:.3e} / {r['interior']:.3e}"
                      for r in rows)
    summary = (f"{hydrodynamics}: order {orders['max']:.2f} (max), {orders['rms']:.2f} (rms), "
               f"{orders['interior']:.2f} (s <= {interior:g}); expected {order:g}")
    details = (
        f"Scene: {scene_label(finest.scene)} at N = {n_values}; exact solution the steady "
        f"centreline theta*(s) = {theta0:g} + {bend:g} phi(s) "
        f"{finest.centreline().kappa0:+g} psi(s) (docs/verification.md), its source the "
        f"continuum {hydrodynamics} velocity of the manufactured force density. bdf rtol "
        f"{rtol:g} from r*(s_n) to T = {t_end:g}. Errors |r_h - r*| max / rms / max over "
        f"s <= {interior:g} (l): {table}. Observed order on the two finest N: max "
        f"{orders['max']:.3f}, rms {orders['rms']:.3f}, interior {orders['interior']:.3f} "
        f"(local orders of the max norm: {', '.join(f'{p:.2f}' for p in local['max'])}); "
        f"expected {order:g}, graded |p - {order:g}| <= {tolerance:g} for max and rms. "
        f"Largest error at node {rows[-1]['worst node']} of {n_values[-1]}; the drift "
        f"|dy/dt| at T ({drifts}) is the "
        "near-neutral rotation about the base, falling with the error. Time error at N = "
        f"{n_values[-1]} (rtol {rtol:g} vs {control_rtol:g}): {time_error:.1e}; quadrature "
        f"error of the source: {quadrature:.1e}; both must be below "
        f"{time_fraction:g} and {quadrature_fraction:g} of the finest max error "
        f"{smallest:.1e}: {'met' if valid else 'NOT met'}. "
        + ("" if no_switch else "A SWITCH FIRED: the source assumes alpha = +1 throughout. ")
        + ("The discrete solution converges to the exact one at the expected order."
           if passed else "FAILING."))
    return StudyResult(
        check, pass_or_fail(passed), float(worst),
        f"|p - {order:g}| / {tolerance:g} <= 1 for the max and rms errors (two finest N); "
        f"time error < {time_fraction:g} and quadrature error < {quadrature_fraction:g} x the "
        "finest error; no switch", details,
        {"hydrodynamics": hydrodynamics, "N": n_values, "T": t_end, "rtol": rtol,
         "centreline": {"theta0": theta0, "bend": bend,
                        "kappa0": finest.centreline().kappa0},
         "rows": rows, "orders": orders, "local orders": local, "time_error": time_error,
         "quadrature_error": quadrature, "valid": valid}, [figure], summary=summary)


def _figure(rows, n_values, order: float, check: str, hydrodynamics: str, figure_dir) -> str:
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.3))
    styles = {"max": ("o", "-"), "rms": ("s", "--"), "interior": ("^", ":")}
    for norm, (marker, ls) in styles.items():
        loglog_with_slopes(ax1, n_values, [r[norm] for r in rows], f"{norm} error",
                           slopes=(-order,) if norm == "max" else (), marker=marker, ls=ls)
    ax1.set_xlabel("N (segments)")
    ax1.set_ylabel("|r_h(s_n, T) - r*(s_n)| (l)")
    ax1.set_title(f"{hydrodynamics}: error against the manufactured solution "
                  f"(dashed: slope -{order:g})", fontsize=9)
    ax1.legend(fontsize=7)
    for r in rows:
        n = r["N"]
        ax2.plot(np.arange(1, n + 1) / n, np.asarray(r["node errors"]) * n ** order,
                 label=f"N = {n}")
    ax2.set_xlabel("s")
    ax2.set_ylabel(f"error x N^{order:g}")
    ax2.set_title("node errors scaled by N^p (curves collapse at order p)", fontsize=9)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, figure_dir, f"{check}.png")
