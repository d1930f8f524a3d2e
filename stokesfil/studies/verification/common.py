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


def segment_strains(result, filament: int = 0) -> np.ndarray:
    """(|r_n - r_{n-1}| - ds) / ds of one filament's segments at every sample, shape (S, N):
    the lengths in 3D for a 3D run (its x-z projection would shorten a segment that leaves
    the plane), the planar hypot for a planar one."""
    if result.y.shape[1] == 2 * result.scene.n_filaments * result.scene.n_segments:
        nodes = obs.node_positions(result, filament)
        seg = np.hypot(*np.moveaxis(np.diff(nodes, axis=1), -1, 0))
    else:
        seg = np.linalg.norm(np.diff(obs.node_positions_3d(result, filament), axis=1), axis=-1)
    return (seg - result.scene.ds) / result.scene.ds


def event_sample_index(result, t_event: float) -> int:
    """Index of the sample the driver stores at a switch event (the state at the event)."""
    idx = int(np.argmin(np.abs(result.t - t_event)))
    if abs(result.t[idx] - t_event) > 1e-12 * max(1.0, t_event):
        raise ValueError(f"no sample at the event time {t_event}")
    return idx


def shape_at_left_switch(result, filament: int = 0, which: int = -1,
                         dims: int = 2) -> np.ndarray:
    """Nodes (N + 1, dims) of one filament at a left switch (phase 0); ``which`` indexes
    them. dims = 2: x, z (a 3D run projected on the x-z plane); 3: x, y, z."""
    ts = obs.left_switch_times(result, filament)
    nodes = (obs.node_positions_3d if dims == 3 else obs.node_positions)(result, filament)
    return nodes[event_sample_index(result, ts[which])]


def _lengths(vectors: np.ndarray) -> np.ndarray:
    """|v| of rows (M, 2) by hypot (the planar formula) or (M, 3) by the 2-norm."""
    if vectors.shape[1] == 2:
        return np.hypot(*vectors.T)
    return np.linalg.norm(vectors, axis=1)


def resample_by_arclength(nodes: np.ndarray, points: int = 101) -> np.ndarray:
    """Positions (points, D) at ``points`` equally spaced fractions of the arclength of the
    polygon ``nodes`` (N + 1, D), D = 2 (x, z) or 3."""
    s = np.concatenate([[0.0], np.cumsum(_lengths(np.diff(nodes, axis=0)))])
    target = np.linspace(0.0, s[-1], points)
    return np.column_stack([np.interp(target, s, nodes[:, c]) for c in range(nodes.shape[1])])


def shape_distance(nodes_a: np.ndarray, nodes_b: np.ndarray) -> float:
    """Max distance between two filament shapes (N + 1, D) compared at equal arclength
    fraction (l)."""
    a = resample_by_arclength(nodes_a)
    b = resample_by_arclength(nodes_b)
    return float(np.max(_lengths(a - b)))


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
    """The parameters of the scene a check ran on, for its data (``N``, ``dimensions`` (2
    or 3, the problem it ran), ``M_b`` per filament, ``eps`` used, ``K``, ``wall``, the
    one-line label)."""
    from ...model.scene import scene_label

    return {"N": scene.n_segments, "dimensions": scene.dim,
            "M_b": [f.base_moment for f in scene.filaments],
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
