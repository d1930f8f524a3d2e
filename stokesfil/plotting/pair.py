"""The pair figure of ``stokesfil run --filaments 2`` (laid out like the paper's figure 5):
both filaments at phi_1 = 0, 0.25, 0.5, 0.75 over the last beat of filament 1, the base
angles from t = 0, and |dphi| against time."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .. import observables as obs  # noqa: E402
from ..measured import format_measured  # noqa: E402
from .beat import TITLE_Y, last_cycle_window  # noqa: E402

SNAPSHOT_PHASES = (0.0, 0.25, 0.5, 0.75)
#: the paper's base-angle window starts at t = 0 and lasts 0.3 T; a slow beat gets at least
#: two of its periods so the panel shows switches
BASE_ANGLE_WINDOW = 0.3


def wrapped_difference(phi: np.ndarray) -> np.ndarray:
    """|phi_2 - phi_1| wrapped to [0, 0.5], shape (S,), from phases of shape (S, 2)."""
    d = (phi[:, 1] - phi[:, 0] + 0.5) % 1.0 - 0.5
    return np.abs(d)


def snapshot_indices(t: np.ndarray, phi1: np.ndarray, t0: float, t1: float) -> list[int]:
    """Sample indices in [t0, t1] where phi_1 is nearest each of SNAPSHOT_PHASES (the phase
    is circular: 0 and 1 are the same point)."""
    sel = np.flatnonzero((t >= t0) & (t <= t1))
    if sel.size == 0:
        sel = np.arange(t.size)
    out = []
    for target in SNAPSHOT_PHASES:
        gap = np.abs((phi1[sel] - target + 0.5) % 1.0 - 0.5)
        out.append(int(sel[np.argmin(gap)]))
    return out


def pair_figure(result, path: str | Path, t_from: float | None = None) -> Path:
    """Draw the pair figure of a two-filament run to ``path`` (PNG); ``t_from`` is T*, the
    start of the window of Q shown in the title (default 0.75 T)."""
    path = Path(path)
    sc = result.scene
    if sc.n_filaments != 2:
        raise ValueError("pair_figure needs a run of two filaments")
    t = result.t
    phi = obs.phases(result)
    theta = obs.base_angles(result)
    t_star = 0.75 * result.t_end if t_from is None else t_from
    q = obs.measured_q(result, t_star)  # None: not measured (no switch in the window)
    t0, t1 = last_cycle_window(result, 0, 1)
    idx = snapshot_indices(t, phi[:, 0], t0, t1)
    # fixed margins: constrained layout measured every tick label and cost half the time
    # of drawing the figure
    fig = plt.figure(figsize=(12, 7))
    grid = fig.add_gridspec(2, 4, height_ratios=[1.15, 1.0], left=0.06, right=0.985,
                            top=0.9, bottom=0.08, wspace=0.28, hspace=0.28)
    nodes = [obs.node_positions(result, k) for k in range(2)]
    colours = ("tab:blue", "tab:orange")
    lo = min(n[idx][..., 0].min() for n in nodes) - 0.05
    hi = max(n[idx][..., 0].max() for n in nodes) + 0.05
    for j, (i, target) in enumerate(zip(idx, SNAPSHOT_PHASES, strict=True)):
        ax = fig.add_subplot(grid[0, j])
        for k in range(2):
            ax.plot(nodes[k][i, :, 0], nodes[k][i, :, 1], color=colours[k], lw=2,
                    label=f"filament {k + 1}" if j == 0 else None)
        ax.axhline(0.0, color="0.3", lw=2)
        ax.set_xlim(lo, hi)
        ax.set_ylim(-0.05, 1.05)
        ax.set_aspect("equal")
        ax.set_title(f"phi_1 = {target:g} (t = {t[i]:.3f})", fontsize=9, y=TITLE_Y)
        ax.set_xlabel("x / l")
        if j == 0:
            ax.set_ylabel("z / l")
            ax.legend(fontsize=7, loc="upper left")
    periods = obs.periods(result, 0)
    window = max(BASE_ANGLE_WINDOW, 2 * float(periods[0]) if periods.size else 0.0)
    early = t <= window
    ax_th = fig.add_subplot(grid[1, :2])
    for k in range(2):
        ax_th.plot(t[early], theta[early, k], color=colours[k], label=f"filament {k + 1}")
    for target in (sc.filaments[0].theta_left, sc.filaments[0].theta_right):
        ax_th.axhline(target, color="0.6", ls=":", lw=1)
    ax_th.set_xlabel("t / T")
    ax_th.set_ylabel("theta_b (rad)")
    ax_th.set_title(f"base angles, 0 < t < {window:.3g}", fontsize=9, y=TITLE_Y)
    ax_th.legend(fontsize=7, loc="upper right")
    ax_dp = fig.add_subplot(grid[1, 2:])
    ax_dp.plot(t, wrapped_difference(phi), color="0.3", lw=0.8, label="|phi_2 - phi_1|")
    te, lag = obs.event_phase_difference(result)
    if te.size:
        ax_dp.plot(te, np.abs(lag), "o", color="tab:red", ms=3 if te.size < 60 else 1.2,
                   label="|lag| of the left switches / period")
    ax_dp.axvspan(t_star, result.t_end, color="tab:green", alpha=0.08, lw=0,
                  label="[T*, T]: window of Q")
    ax_dp.set_ylim(-0.02, 0.52)
    ax_dp.set_xlabel("t / T")
    ax_dp.set_ylabel("|dphi|")
    ax_dp.set_title("phase difference (0 in phase, 0.5 anti-phase)", fontsize=9, y=TITLE_Y)
    ax_dp.legend(fontsize=7, loc="center right")
    f = sc.filaments
    d = math.hypot(f[1].base_x - f[0].base_x, f[1].base_y - f[0].base_y)
    if f[1].base_y != f[0].base_y:  # a pair at an angle psi to the beat plane
        d_text = (f"d = {d:g} at psi = "
                  f"{math.atan2(f[1].base_y - f[0].base_y, f[1].base_x - f[0].base_x):.3g}")
    else:
        d_text = f"d = {d:g}"
    dphi0 = ((f[1].phase or 0.0) - (f[0].phase or 0.0)) % 1.0
    dphi0 = dphi0 - 1.0 if dphi0 > 0.5 else dphi0
    omegas = ", ".join(format_measured(obs.frequency(result, k, t_star), ".4g")
                       for k in range(2))
    fig.suptitle(f"Pair, M_b = {f[0].base_moment:g}, {d_text}, dphi0 = {dphi0:.3g} "
                 f"(N = {sc.n_segments}, {result.integrator}): Q over [{t_star:g}, "
                 f"{result.t_end:g}] = {format_measured(q, '.3f')}, omega = {omegas} "
                 f"cycles/T", fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
