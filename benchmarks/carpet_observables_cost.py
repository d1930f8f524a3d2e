"""What the carpet observables and figure cost (stokesfil/observables/carpet.py), so that a
carpet run's summary stays cheap next to its integration.

Synthetic plane waves on square lattices of 4 x 4, 8 x 8 and 16 x 16 filaments, T = 50 beats,
window [25, 50] (1000 samples of the event-phase grid: the wave vector is fitted at each),
in one process: the median and spread (min, max) of 3 calls of ``carpet_observables`` and
one ``carpet_figure``, and the share of the first spent in the random-phase null level.

    OPENBLAS_NUM_THREADS=1 python benchmarks/carpet_observables_cost.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from stokesfil.observables.carpet import carpet_geometry, carpet_observables, null_fit_level
from stokesfil.plotting.carpet import carpet_figure

T_FROM, T_END = 25.0, 50.0


def plane_wave(bases: np.ndarray, k: np.ndarray) -> list[np.ndarray]:
    """Left-switch times of phi_f(t) = t - k . x_f (period 1)."""
    out = []
    for x in bases:
        p0 = -(k @ x)
        out.append(np.arange(np.ceil(p0), p0 + T_END + 1.0) - p0)
    return out


def timed(call, rounds: int) -> list[float]:
    out = []
    for _ in range(rounds):
        start = time.perf_counter()
        call()
        out.append(time.perf_counter() - start)
    return out


def measure(n: int, d: float = 0.7) -> tuple[list[float], float, float]:
    """Seconds of 3 ``carpet_observables``, one null level and one figure, n x n carpet."""
    bases = d * np.array([(i, j) for j in range(n) for i in range(n)], dtype=float)
    switch = plane_wave(bases, np.array([0.2, 0.1]) / d)
    obs = timed(lambda: carpet_observables(switch, bases, T_FROM, T_END), 3)
    null = timed(lambda: null_fit_level(carpet_geometry(bases)), 1)[0]
    with tempfile.TemporaryDirectory() as tmp:
        fig = timed(lambda: carpet_figure(switch, bases, Path(tmp) / "c.png", T_FROM, T_END),
                    1)[0]
    return obs, null, fig


def main() -> None:
    print("carpet      observables s (median [min, max] of 3)   null level s   figure s")
    for n in (4, 8, 16):
        obs, null, fig = measure(n)
        print(f"{n:2d} x {n:<2d}     {np.median(obs):8.3f} [{min(obs):.3f}, {max(obs):.3f}]"
              f"{'':18s}{null:8.3f}   {fig:8.3f}")


if __name__ == "__main__":
    main()
