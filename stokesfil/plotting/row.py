"""``row.png``: a row of filaments. Left, the kymograph of the phases (filament against time,
coloured by phi on a cyclic map: a metachronal wave is a set of parallel stripes, their
slope the wave's speed and direction); right, the row at four phases of filament 1 in its
last beat; below, the neighbour lags and the Kuramoto order parameter R against time."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .. import observables as obs  # noqa: E402
from ..observables.row import kuramoto, neighbour_lags, phase_grid  # noqa: E402

#: phases of filament 1 at which the row is drawn
SNAPSHOT_PHASES = (0.0, 0.25, 0.5, 0.75)


def _snapshot_samples(t: np.ndarray, phase_1: np.ndarray, t_from: float) -> list[int]:
    """Samples of the last beat of filament 1 nearest to SNAPSHOT_PHASES (its last full
    cycle: between its last two returns to phase 0), or of the window if it has none."""
    late = np.flatnonzero(t >= t_from)
    if late.size == 0:
        late = np.arange(t.size)
    wraps = late[1:][np.diff(phase_1[late]) < -0.5]
    if wraps.size >= 2:
        late = np.arange(wraps[-2], wraps[-1])
    picks = []
    for target in SNAPSHOT_PHASES:
        dist = np.abs(((phase_1[late] - target) + 0.5) % 1.0 - 0.5)
        picks.append(int(late[np.argmin(dist)]))
    return picks


def row_figure(result, path: str | Path, t_from: float) -> Path:
    """Draw the row figure of a run of two or more filaments; returns the path."""
    path = Path(path)
    sc = result.scene
    t = result.t
    ph = obs.phases(result)
    line = obs.line_positions(sc)
    along_x = all(f.base_y == 0.0 for f in sc.filaments)
    order = np.argsort(line)
    ph = ph[:, order]
    n = ph.shape[1]
    fig = plt.figure(figsize=(12.5, 7.2))
    grid = fig.add_gridspec(2, 2, height_ratios=[1.6, 1.0], width_ratios=[1.0, 1.25],
                            left=0.07, right=0.93, top=0.9, bottom=0.08, hspace=0.32,
                            wspace=0.22)
    ax_k = fig.add_subplot(grid[0, 0])
    image = ax_k.imshow(ph.T, aspect="auto", origin="lower", cmap="twilight", vmin=0, vmax=1,
                        extent=(t[0], t[-1], 0.5, n + 0.5), interpolation="nearest")
    ax_k.set_xlabel("t (T)")
    ax_k.set_ylabel("filament (by x)")
    ax_k.set_title("phase phi (cycles): kymograph", fontsize=10)
    fig.colorbar(image, ax=ax_k, fraction=0.05, pad=0.02)
    ax_s = fig.add_subplot(grid[0, 1])
    picks = _snapshot_samples(t, ph[:, 0], t_from)
    x_left = float(line.min()) - 0.5
    for j, i in enumerate(picks):
        lift = 1.15 * j  # the four rows one above the other
        for col, k in enumerate(order):
            nodes = obs.node_positions(result, int(k))[i]
            # a row off the x axis: each beat (its x) drawn at its base's place on the row
            shift = 0.0 if along_x else line[k] - sc.filaments[k].base_x
            ax_s.plot(nodes[:, 0] + shift, nodes[:, 1] + lift, color=plt.cm.twilight(ph[i, col]),
                      lw=1.3)
        ax_s.axhline(lift, color="0.6", lw=1)
        ax_s.text(x_left, lift + 1.0, f"phi_1 = {SNAPSHOT_PHASES[j]:g}, t = {t[i]:.3f}",
                  fontsize=8)
    ax_s.set_aspect("equal")
    ax_s.set_xlabel("x / l" if along_x else "position along the row + x displacement / l")
    ax_s.set_yticks([])
    ax_s.set_title("the row at four phases of filament 1 (wall: grey lines)", fontsize=10)
    ax_l = fig.add_subplot(grid[1, 0])
    # lags and R of the event phases (linear between left switches: no within-beat ripple)
    t_ev, ph_ev, _ = phase_grid([obs.left_switch_times(result, int(k)) for k in order],
                                t_from, result.t_end)
    lags = neighbour_lags(ph_ev) if t_ev.size else np.zeros((0, n - 1))
    jumps = np.zeros_like(lags, dtype=bool)
    jumps[1:] = np.abs(np.diff(lags, axis=0)) > 0.5  # a lag wrapping at +-0.5: no line
    lags = np.where(jumps, np.nan, lags)
    for k in range(lags.shape[1]):
        ax_l.plot(t_ev, lags[:, k], lw=0.9, label=f"{k + 1}-{k + 2}" if n <= 8 else None)
    if 0 < n <= 8:
        ax_l.legend(fontsize=7, ncol=4)
    ax_l.axvline(t_from, color="0.5", ls="--", lw=0.8)
    ax_l.set_ylim(-0.5, 0.5)
    ax_l.set_xlabel("t (T)")
    ax_l.set_ylabel("lag phi_k+1 - phi_k")
    ax_l.set_title("neighbour lags of the event phase (dashed: T*)", fontsize=10)
    ax_r = fig.add_subplot(grid[1, 1])
    if t_ev.size:
        ax_r.plot(t_ev, kuramoto(ph_ev), lw=1.0, color="k")
    ax_r.axvline(t_from, color="0.5", ls="--", lw=0.8)
    ax_r.set_ylim(0, 1.02)
    ax_r.set_xlabel("t (T)")
    ax_r.set_ylabel("Kuramoto R")
    summary = obs.summarize(result, t_from).get("row", {})
    kappa = summary.get("wave_number")
    ax_r.set_title("order parameter R = |mean exp(2 pi i phi_k)|"
                   + (f"; wave number {kappa:.3g} cycles/l ({summary['wave_direction']})"
                      if kappa is not None else ""), fontsize=10)
    mbs = "/".join(f"{m:g}" for m in sorted({f.base_moment for f in sc.filaments}))
    spacing = np.diff(np.sort(line))
    fig.suptitle(f"row of {n} filaments, d = {spacing.mean():.3g} l, M_b = {mbs}, "
                 f"N = {sc.n_segments}, T = {result.t_end:g}; {result.integrator}",
                 fontsize=11)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
