"""Helpers shared by the verification studies: cached runs, BLAS threads, figures."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ... import observables as obs  # noqa: E402
from ...integrators import integrate  # noqa: E402
from ...model.scene import Scene  # noqa: E402


@functools.lru_cache(maxsize=64)
def cached_run(scene: Scene, method: str, t_end: float, settings: tuple = ()):
    """``integrate(scene, method, t_end, **dict(settings))``, memoised for this process.

    Several checks use the same runs (the M_b sweep feeds the frequency study and the beat
    figures); ``settings`` is a sorted tuple of (key, value) pairs so it can be hashed.
    """
    return integrate(scene, method, t_end, **dict(settings))


def run(scene: Scene, method: str, t_end: float, **settings: Any):
    """:func:`cached_run` with keyword settings."""
    return cached_run(scene, method, float(t_end), tuple(sorted(settings.items())))


def event_sample_index(result, t_event: float) -> int:
    """Index of the sample the driver stores at a switch event (the state at the event)."""
    idx = int(np.argmin(np.abs(result.t - t_event)))
    if abs(result.t[idx] - t_event) > 1e-12 * max(1.0, t_event):
        raise ValueError(f"no sample at the event time {t_event}")
    return idx


def shape_at_left_switch(result, filament: int = 0, which: int = -1) -> np.ndarray:
    """Nodes (N + 1, 2) of one filament at a left switch (phase 0); ``which`` indexes them."""
    ts = obs.left_switch_times(result, filament)
    return obs.node_positions(result, filament)[event_sample_index(result, ts[which])]


def resample_by_arclength(nodes: np.ndarray, points: int = 101) -> np.ndarray:
    """Positions at ``points`` equally spaced fractions of the polygon's arclength."""
    seg = np.hypot(*np.diff(nodes, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    target = np.linspace(0.0, s[-1], points)
    return np.column_stack([np.interp(target, s, nodes[:, 0]),
                            np.interp(target, s, nodes[:, 1])])


def shape_distance(nodes_a: np.ndarray, nodes_b: np.ndarray) -> float:
    """Max distance between two filament shapes compared at equal arclength fraction (l)."""
    a = resample_by_arclength(nodes_a)
    b = resample_by_arclength(nodes_b)
    return float(np.max(np.hypot(*(a - b).T)))


def loglog_with_slopes(ax, x, y, label: str, slopes: Sequence[int] = (), marker: str = "o",
                       **style) -> None:
    """Plot y(x) on log-log axes, with dashed reference lines of the given slopes through
    the last point (labelled ``O(h^p)``)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y) & (y > 0)
    line, = ax.loglog(x[ok], y[ok], marker=marker, label=label, **style)
    if not ok.any():
        return
    x0, y0 = x[ok][-1], y[ok][-1]
    xs = np.array([x[ok].min(), x[ok].max()])
    for p in slopes:
        ax.loglog(xs, y0 * (xs / x0) ** p, ls="--", lw=0.8, color=line.get_color(), alpha=0.6)


def save_figure(fig, figure_dir: Path, name: str) -> str:
    """Save a figure as ``figure_dir/name`` (PNG) and close it; returns the file name."""
    path = Path(figure_dir) / name
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return name


def fmt(value: float, digits: int = 3) -> str:
    """Compact number for tables and details text."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "nan"
    return f"{value:.{digits}g}"


def user_scene(ctx) -> Scene | None:
    """The user's scene of ``stokesfil verify --scene FILE`` (None: the suite's own scenes)."""
    return ctx.options.get("scene")


def scene_record(scene: Scene) -> dict[str, Any]:
    """The parameters of the scene a check ran on, for its data (``N``, ``M_b`` per
    filament, ``eps`` used, ``K``, ``wall``, the one-line label)."""
    from ...model.scene import scene_label

    return {"N": scene.n_segments, "M_b": [f.base_moment for f in scene.filaments],
            "filaments": scene.n_filaments, "eps": scene.regularization,
            "K": scene.stiffness, "wall": scene.wall, "label": scene_label(scene)}


@functools.lru_cache(maxsize=8)
def stability_scale(scene: Scene, shrink_only: bool = True) -> float:
    """Forward Euler's spectral stability limit on ``scene`` / on the suite's own single
    filament at N = 20 (limit 1.54e-5), at most 1 with ``shrink_only``: the factor the
    suite's step sizes, tuned to the latter, are multiplied by on a user's scene (shrink
    only: converged settings stay stable on a stiffer scene; both ways: an order sweep keeps
    its place relative to the stability limit, and its errors above the round-off floor)."""
    from ...integrators.spectral import spectral_dt_limit
    from ...model.scene import single_scene

    def limit(s: Scene) -> float:
        _, alpha = s.initial_state()
        return spectral_dt_limit(s.system(), alpha, method="euler")

    ratio = limit(scene) / limit(single_scene(2.0))
    return min(1.0, ratio) if shrink_only else ratio
