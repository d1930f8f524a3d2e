"""``carpet.png``: a carpet of filaments on the wall. Top, the phase map at four times of the
late window [T*, T] (each filament a tile at its base, coloured by its event phase on a
cyclic map; the arrow is the fitted wave vector k, along which the crests travel); below,
a kymograph along each lattice axis (the phases of the lattice row through the middle of
the carpet against time: a metachronal wave is a set of parallel stripes) and the Kuramoto
order parameter R with the plane-wave fit quality R_fit against time.

Pure function of the switch times and base positions, as :mod:`stokesfil.observables.carpet`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import patheffects  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle, RegularPolygon  # noqa: E402

from .. import observables as obs  # noqa: E402
from ..model.scene import base_positions  # noqa: E402
from ..observables.carpet import (  # noqa: E402
    CarpetGeometry,
    carpet_geometry,
    carpet_observables,
    fit_wave_vector,
)
from ..observables.row import kuramoto, phase_grid  # noqa: E402

#: fractions of the window [T*, T] at which the phase map is drawn
MAP_FRACTIONS = (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)
CMAP = "twilight"
#: mean beats of the window's end shown by the kymographs
KYMOGRAPH_BEATS = 6


def _tiles(geometry: CarpetGeometry) -> list:
    """One patch per base in data units: the Voronoi tile of a square or hexagonal lattice,
    a disc otherwise."""
    d = geometry.spacing
    turn = 0.0 if geometry.axes is None else math.atan2(geometry.axes[0, 1],
                                                        geometry.axes[0, 0])
    out = []
    for x in geometry.bases:
        if geometry.kind == "square lattice":
            out.append(RegularPolygon(x, 4, radius=0.97 * d / math.sqrt(2),
                                      orientation=math.pi / 4 + turn))
        elif geometry.kind == "hexagonal lattice":
            out.append(RegularPolygon(x, 6, radius=0.97 * d / math.sqrt(3), orientation=turn))
        else:
            out.append(Circle(x, 0.45 * d))
    return out


def _axis_rows(geometry: CarpetGeometry) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """For each lattice axis a_c: (label, filaments of the lattice row along a_c through the
    middle of the carpet in order, their positions along a_c in l)."""
    if geometry.index is None:
        return []
    out = []
    dims = geometry.index.shape[1]
    for c in range(dims):
        members = np.arange(geometry.index.shape[0])
        if dims == 2:
            other = geometry.index[:, 1 - c]
            middle = np.sort(other)[other.size // 2]
            members = members[other == middle]
        members = members[np.argsort(geometry.index[members, c])]
        a = geometry.axes[c]
        pos = geometry.index[members, c] * float(np.hypot(*a))
        out.append((f"a{c + 1} = ({a[0]:.3g}, {a[1]:.3g})", members, pos))
    return out


def carpet_figure(switch_times: list[np.ndarray], bases: np.ndarray, path: str | Path,
                  t_from: float, t_end: float, title: str | None = None,
                  summary: dict[str, Any] | None = None) -> Path:
    """Draw the carpet figure (module docstring) of the filaments with left-switch times
    ``switch_times`` (T) and bases (F, 2) in l, window [t_from, t_end]; ``summary`` is
    :func:`carpet_observables` of the same data if already computed. Returns the path."""
    path = Path(path)
    x = np.asarray(bases, dtype=float).reshape(-1, 2)
    if summary is None:
        summary = carpet_observables(switch_times, x, t_from, t_end)
    t, ph, window = phase_grid(list(switch_times), t_from, t_end)
    fig = plt.figure(figsize=(14.0, 8.6))
    outer = fig.add_gridspec(2, 1, height_ratios=[1.0, 1.0], left=0.05, right=0.95,
                             top=0.9, bottom=0.07, hspace=0.3)
    top = outer[0].subgridspec(1, 5, width_ratios=[1, 1, 1, 1, 0.06], wspace=0.12)
    bottom = outer[1].subgridspec(1, 3, wspace=0.28)
    if t.size == 0 or window.sum() < 2 or x.shape[0] < 2:
        fig.text(0.5, 0.5, summary.get("note") or "not measured", ha="center", fontsize=11)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path
    geometry = carpet_geometry(x)
    late = np.flatnonzero(window)
    k = np.asarray(summary["wave_vector"], dtype=float)
    lo, hi = x.min(axis=0) - geometry.spacing, x.max(axis=0) + geometry.spacing
    centre = 0.5 * (x.min(axis=0) + x.max(axis=0))
    k_norm = float(np.hypot(*k))
    image = None
    for j, frac in enumerate(MAP_FRACTIONS):
        ax = fig.add_subplot(top[0, j])
        i = int(late[min(late.size - 1, round(frac * (late.size - 1)))])
        tiles = PatchCollection(_tiles(geometry), cmap=CMAP, edgecolor="none")
        tiles.set_array(np.mod(ph[i], 1.0))
        tiles.set_clim(0.0, 1.0)
        ax.add_collection(tiles)
        image = tiles
        if summary["wave_angle_deg"] is not None and k_norm > 0:
            reach = 0.35 * float(np.max(hi - lo))
            tip = centre + reach * k / k_norm
            arrow = ax.annotate("", xy=tip, xytext=centre,
                                arrowprops={"arrowstyle": "-|>", "lw": 2.0, "color": "k",
                                            "mutation_scale": 16})
            arrow.arrow_patch.set_path_effects([patheffects.Stroke(linewidth=4.5,
                                                                   foreground="w"),
                                                patheffects.Normal()])
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"t = {t[i]:.3f}", fontsize=10)
        ax.set_xlabel("x / l (beat direction)")
        if j == 0:
            ax.set_ylabel("y / l")
        else:
            ax.set_yticklabels([])
    cax = fig.add_subplot(top[0, 4])
    fig.colorbar(image, cax=cax, label="phase phi (cycles)")
    # kymographs along the lattice axes, over the window's last KYMOGRAPH_BEATS mean beats
    rows = _axis_rows(geometry)
    beat = float(np.mean([np.diff(np.asarray(s, dtype=float)).mean() for s in switch_times]))
    span = late[t[late] >= t[late[-1]] - KYMOGRAPH_BEATS * beat]
    for c in range(2):
        ax = fig.add_subplot(bottom[0, c])
        if c >= len(rows):
            ax.text(0.5, 0.5, "no second lattice axis" if rows else
                    "bases not on a lattice: no kymograph", ha="center", va="center",
                    transform=ax.transAxes, fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        label, members, pos = rows[c]
        step = pos[1] - pos[0] if pos.size > 1 else 1.0
        ax.imshow(np.mod(ph[span][:, members], 1.0).T, aspect="auto", origin="lower",
                  cmap=CMAP, vmin=0, vmax=1, interpolation="nearest",
                  extent=(t[span[0]], t[span[-1]], pos[0] - step / 2, pos[-1] + step / 2))
        ax.set_xlabel("t (T)")
        ax.set_ylabel(f"position along a{c + 1} (l)")
        ax.set_title(f"kymograph along {label}:\n{members.size} filaments through the middle, "
                     "last beats of [T*, T]", fontsize=9)
    ax = fig.add_subplot(bottom[0, 2])
    ax.plot(t, kuramoto(ph), color="k", lw=1.0, label="Kuramoto R")
    r_fit = fit_wave_vector(ph[window], geometry)[2]
    ax.plot(t[window], r_fit, color="tab:blue", lw=1.0, label="plane-wave fit R_fit")
    ax.axhline(summary["fit_null_level"], color="tab:blue", ls=":", lw=0.9,
               label="R_fit of random phases (99 %)")
    ax.axvline(t_from, color="0.5", ls="--", lw=0.8, label="T*")
    if summary["locked_from_t"] is not None:
        ax.axvline(summary["locked_from_t"], color="tab:green", ls="-.", lw=0.9,
                   label="locked from")
    ax.set_ylim(0, 1.03)
    ax.set_xlabel("t (T)")
    ax.legend(fontsize=7, loc="center right", framealpha=0.9)
    ax.set_title("order parameter and plane-wave fit quality", fontsize=9)
    if summary["wave_angle_deg"] is not None:
        wave = (f"k = ({k[0]:.3g}, {k[1]:.3g}) cycles/l, wavelength "
                f"{summary['wavelength']:.3g} l, {summary['wave_angle_deg']:.0f} deg from +x")
    else:  # no wave claimed: the best-fitting plane only
        wave = f"best-fitting plane k = ({k[0]:.3g}, {k[1]:.3g}) cycles/l"
    fig.suptitle((title + "\n" if title else "")
                 + f"{x.shape[0]} filaments, {geometry.kind}: {summary['wave_state']}; "
                 + wave + f"; R_fit {summary['fit_resultant']:.2f}, "
                 + f"Kuramoto R {summary['kuramoto_mean']:.2f} over [T*, T]", fontsize=11)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_carpet_figure(result, path: str | Path, t_from: float,
                      summary: dict[str, Any] | None = None) -> Path:
    """``carpet.png`` of a run (``stokesfil run`` of a carpet): :func:`carpet_figure` of its
    left-switch times and bases over [t_from, T]; ``summary`` is summary.json's
    ``carpet`` (:func:`stokesfil.observables.carpet_summary`) if already computed."""
    sc = result.scene
    mbs = "/".join(f"{m:g}" for m in sorted({f.base_moment for f in sc.filaments}))
    title = (f"carpet of {sc.n_filaments} filaments, M_b = {mbs}, N = {sc.n_segments}, "
             f"T = {result.t_end:g}; {result.integrator}")
    return carpet_figure([obs.left_switch_times(result, k) for k in range(sc.n_filaments)],
                         base_positions(sc.filaments), path, t_from, result.t_end,
                         title=title, summary=summary)
