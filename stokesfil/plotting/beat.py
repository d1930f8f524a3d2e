"""Figures: the beat figure of ``stokesfil run`` (drawn like the paper's figure 2)."""

from __future__ import annotations

import io
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from .. import observables as obs  # noqa: E402

#: beats shown in the time panels
TIME_PANEL_BEATS = 3
#: height of every panel title (axes fraction): given, it spares matplotlib measuring each
#: tick label to place the title above them (a sixth of drawing the pair figure), and no
#: panel has tick labels above it
TITLE_Y = 1.0
#: seconds of RHS evaluations allowed for the dtheta_b/dt panel (it thins the samples at
#: large N instead of taking minutes)
RATE_BUDGET_SECONDS = 5.0


def last_cycle_window(result, filament: int = 0, cycles: int = 1) -> tuple[float, float]:
    """[t0, t1] spanning the last ``cycles`` full beats (left switch to left switch), or the
    whole run when it has fewer."""
    ts = obs.left_switch_times(result, filament)
    if ts.size >= cycles + 1:
        return float(ts[-cycles - 1]), float(ts[-1])
    return float(result.t[0]), float(result.t[-1])


def beats_label(result, filament: int, t0: float, t1: float) -> str:
    """Which beats [t0, t1] covers, e.g. 'beats 11-13 of 13' (beat k ends at the k-th
    left-to-left period), or 'no full beat' for a run without one."""
    ts = obs.left_switch_times(result, filament)
    total = max(ts.size - 1, 0)
    if total == 0:
        return "no full beat yet (whole run)"
    first = int(np.searchsorted(ts, t0 - 1e-12)) + 1
    last = int(np.searchsorted(ts, t1 + 1e-12)) - 1
    if last < first:
        return f"whole run (beats 1-{total} of {total})"
    span = f"beat {first}" if first == last else f"beats {first}-{last}"
    return f"{span} of {total}"


def _switch_label(f) -> str:
    if math.isclose(f.theta_left, -f.theta_right, abs_tol=1e-12):
        return f"Theta = {f.theta_right / math.pi:.3g} pi"
    return f"theta_L, theta_R = {f.theta_left / math.pi:.3g} pi, {f.theta_right / math.pi:.3g} pi"


def _rate_samples(result, window: np.ndarray) -> np.ndarray:
    """Indices of the samples in the window where dtheta_b/dt is evaluated: all of them,
    or evenly thinned ones when the RHS is costly (keeping the samples at switch events)."""
    from ..integrators.driver import step_seconds_estimate

    idx = np.flatnonzero(window)
    cap = max(200, int(RATE_BUDGET_SECONDS / step_seconds_estimate(result.y.shape[1], 1,
                                                                     False)))
    if idx.size <= cap:
        return idx
    events = np.flatnonzero(np.isin(result.t, result.event_t) & window)
    thin = idx[np.linspace(0, idx.size - 1, cap).astype(int)]
    return np.union1d(thin, events)


def warm_up() -> None:
    """Draw a tiny figure (a line, a legend, titles) to a buffer and discard it.

    The first figure a process draws also loads the font and fills matplotlib's caches of
    text layout: about 0.1 s of the pair figure's 0.4 s on a Zen 5. ``stokesfil run`` calls
    this while its compiled loop runs (on the other core), so the figure processes it forks
    afterwards start warm."""
    fig = plt.figure(figsize=(2.0, 2.0))
    ax = fig.add_subplot()
    ax.plot([0.0, 1.0], [0.0, 1.0], label="a")
    ax.set_title("t", fontsize=9)
    ax.set_xlabel("x")
    ax.legend(fontsize=7)
    fig.suptitle("s", fontsize=10)
    fig.savefig(io.BytesIO(), format="png", dpi=30)
    plt.close(fig)


def beat_figure(result, path: str | Path, t_from: float | None = None) -> Path:
    """Snapshots over the last beat coloured by phase, then M_b alpha, dtheta_b/dt (from the
    model's velocities at the samples), theta_b and phi against time over the last
    TIME_PANEL_BEATS beats (one line per filament; T* marked when it falls there)."""
    path = Path(path)
    sc = result.scene
    th = obs.base_angles(result)
    ph = obs.phases(result)
    t = result.t
    t0, t1 = last_cycle_window(result, 0, 1)
    w0, w1 = last_cycle_window(result, 0, TIME_PANEL_BEATS)
    w1 = float(t[-1])  # the time panels run to the end
    # fixed margins: constrained layout measured every tick label and cost half the time
    # of drawing the figure
    fig = plt.figure(figsize=(11.5, 6.8))
    grid = fig.add_gridspec(4, 2, width_ratios=[1.0, 1.35], left=0.07, right=0.985,
                            top=0.86, bottom=0.08, wspace=0.22, hspace=0.14)
    ax_shape = fig.add_subplot(grid[:, 0])
    cmap = plt.get_cmap("twilight")
    shapes, colours = [], []
    for k in range(sc.n_filaments):
        nodes = obs.node_positions(result, k)
        sel = np.flatnonzero((t >= t0) & (t <= t1))
        if sel.size > 24:
            sel = sel[np.linspace(0, sel.size - 1, 24).astype(int)]
        shapes.extend(nodes[i] for i in sel)
        colours.extend(cmap(ph[i, k]) for i in sel)
    # one artist for every snapshot, drawn as the lines of ax.plot are (same caps, joins,
    # order): 24 snapshots per filament were as many artists, each drawn on its own
    ax_shape.add_collection(LineCollection(
        shapes, colors=colours, linewidths=1.4, zorder=2,
        capstyle=matplotlib.rcParams["lines.solid_capstyle"],
        joinstyle=matplotlib.rcParams["lines.solid_joinstyle"]))
    ax_shape.autoscale_view()
    ax_shape.axhline(0.0, color="0.3", lw=2)
    # at least +-0.3 l around the bases, so a small-amplitude beat is not squeezed into a
    # sliver with overlapping tick labels
    x_lo, x_hi = ax_shape.get_xlim()
    bases = [f.base_x for f in sc.filaments]
    ax_shape.set_xlim(min(x_lo, min(bases) - 0.3), max(x_hi, max(bases) + 0.3))
    ax_shape.set_aspect("equal")
    ax_shape.set_xlabel("x / l")
    ax_shape.set_ylabel("z / l (wall at z = 0)")
    ax_shape.set_title(f"{beats_label(result, 0, t0, t1)}: t in [{t0:.2f}, {t1:.2f}] T",
                       fontsize=10, y=TITLE_Y)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 1))
    fig.colorbar(sm, ax=ax_shape, label="phase phi (cycles)", shrink=0.6, location="bottom")
    win = t >= w0
    rate_idx = _rate_samples(result, win)
    rates = obs.base_angle_rates(result, rate_idx)
    axes = [fig.add_subplot(grid[i, 1]) for i in range(4)]
    for k, f in enumerate(sc.filaments):
        lab = f"filament {k + 1} (x = {f.base_x:g} l)" if sc.n_filaments > 1 else None
        moment = f.base_moment * result.alpha[:, k]
        axes[0].step(t[win], moment[win], where="post", label=lab)
        axes[1].plot(t[rate_idx], rates[:, k], lw=1.0)
        axes[2].plot(t[win], th[win, k])
        axes[3].plot(t[win], ph[win, k])
        for target in (f.theta_left, f.theta_right):
            axes[2].axhline(target, color="0.6", ls=":", lw=1)
    if t_from is not None and w0 < t_from < w1:
        for ax in axes:
            ax.axvline(t_from, color="0.5", ls="--", lw=0.8)
    axes[0].set_title(f"{beats_label(result, 0, w0, w1)}, t in [{w0:.2f}, {w1:.2f}] T"
                      + (f"; dashed: T* = {t_from:g}" if t_from is not None and w0 < t_from
                         < w1 else ""), fontsize=10, y=TITLE_Y)
    axes[0].set_ylabel("M_b alpha\n(B / l)")
    axes[1].set_ylabel("dtheta_b/dt\n(rad / T)")
    axes[2].set_ylabel("theta_b (rad)")
    axes[3].set_ylabel("phi (cycles)")
    axes[3].set_xlabel("t (T = l^4 mu / B)")
    for ax in axes:
        ax.set_xlim(w0, w1)
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    if 1 < sc.n_filaments <= 4:  # a longer row is told apart in row.png
        # outside the axes, above the top panel: it never covers a trace
        axes[0].legend(loc="lower right", bbox_to_anchor=(1.0, 1.25), ncol=sc.n_filaments,
                       fontsize=8, frameon=False)
    mbs = ", ".join(f"{m:g}" for m in sorted({f.base_moment for f in sc.filaments}))
    switches = sorted({_switch_label(f) for f in sc.filaments})
    fig.suptitle(f"{sc.n_filaments} filament(s), M_b = {mbs} B/l, {'; '.join(switches)}, "
                 f"N = {sc.n_segments}, K = {sc.stiffness:g}, eps = {sc.regularization:g} l, "
                 f"T = {result.t_end:g}; {result.integrator}", fontsize=11)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
