"""Run bookkeeping shared by the native driver and the peer libraries.

One set of run defaults (:data:`DEFAULTS`), the settings check, the start-state check, the
sample recorder, the switch-event log and the :class:`RunResult` every method returns. The
native driver (:mod:`.driver`) and the peers (:mod:`.peers`) both build on this module and
on nothing of each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import problem
from ..errors import ParameterError, check_range

EVENT_POLICIES = ("located", "step-end")
#: default bound on segment strain: an explicit method just past its stability limit does
#: not blow up, its unstable mode saturates with 3-35 % strain (reports/stability.md), while
#: stable runs at the paper's parameters stay below 1 %
MAX_STRAIN = 0.05

#: the defaults of a run, used by :func:`stokesfil.integrate` and by the CLI alike.
#: "scene_defaults": (integrator, rtol = atol) by scene size, chosen on the validation set
#: of ``verification/defaults.toml`` (``stokesfil study defaults``; reports/defaults/): the
#: loosest rtol whose runs meet omega error <= 1e-3 (and |dQ| <= 0.01 for pairs) against
#: rtol / 100 on every point of the set (M_b 0.6 .. 3 at T = 20 and at >= 50 beats; pairs at
#: d = 0.5, 1.1 from dphi0 = 0.01, 0.49), every tighter candidate passing too. One filament:
#: 3.16e-6 (18 of 18 points; 1e-5 misses M_b = 2 with 1.16e-3, 1e-4 misses 7 points).
#: Pairs: 3.16e-6 (70 of 70; 1e-5 misses the slow transient M_b = 1, d = 0.5, dphi0 = 0.01
#: at T = 20 with omega error 1.1e-2, 1e-4 misses 13 points). The pair default was 1e-4,
#: chosen on three benchmark scenes (reports/work_precision.md): 3.16e-6 costs 1.32x its
#: run time on this set (191 s against 145 s, summed over the runs), but 1e-4 is not accurate
#: off those scenes. Rows of three or more filaments use the pair default; the set does not
#: cover them.
#: "integrator" is the one-filament default, for callers that take a single name.
DEFAULTS: dict[str, Any] = {
    "integrator": "bdf",
    "scene_defaults": {"single": ("bdf", 3.16e-6), "pair": ("bdf", 3.16e-6)},
    "T": 20.0,
    "events": "located",
    "sample_dt": 1e-3,
    "max_strain": MAX_STRAIN,
    "max_steps": 50_000_000,
}
#: longest run accepted (units of T; the paper runs to 20)
MAX_T = 1e6
#: most samples a run may store (T / sample_dt); each holds the n unknowns
MAX_SAMPLES = 10_000_000
#: tightest tolerance and smallest step accepted (below them round-off dominates)
MIN_TOLERANCE = 1e-14
MIN_DT = 1e-12


SCENE_SIZES = ("single", "pair")
#: what ``stokesfil integrators`` says the defaults were chosen on
DEFAULTS_VALIDATION = ("the loosest rtol meeting omega error <= 1e-3, and |dQ| <= 0.01 for "
                       "pairs, against rtol / 100 on every point of the validation set "
                       "verification/defaults.toml: M_b 0.6 .. 3 at T = 20 and at >= 50 "
                       "beats, pairs at d = 0.5 and 1.1 from dphi0 = 0.01 and 0.49 (18 and "
                       "70 points; rerun: stokesfil study defaults)")


def scene_size(n_filaments: int) -> str:
    """'single' for one filament, 'pair' for two or more (the defaults' key)."""
    return "single" if int(n_filaments) <= 1 else "pair"


def default_method(n_filaments: int) -> tuple[str, float | None]:
    """(integrator, rtol) that :func:`stokesfil.integrate` uses when no method is given."""
    return DEFAULTS["scene_defaults"][scene_size(n_filaments)]


@dataclass
class RunResult:
    """A finished run: samples, exact switch events, work counts and timing.

    t : (S,) sample times; y : (S, n) states; alpha : (S, F) switch states
    event_t, event_filament, event_alpha : (E,) time, switch index (the filament) and the
    new alpha of every switch (alpha -> +1 is a left-side switch, at theta_L)
    The samples are the state at t = 0, at every multiple k sample_dt <= t_end (inside a
    step from the method's continuous extension or a cubic Hermite interpolant; the peers
    from their library's dense output), at every switch event (the state there with the
    new alpha; a multiple equal to an event time also appears with the old alpha), and at
    t_end.
    stats : work counts (stokesfil.integrators.base.STAT_NAMES; None where a peer library
    does not report one); wall_seconds : time in the integration loop, without
    compile_seconds : time to compile, or load from the disk cache, the run's compiled
    code (native methods: the time loop; peers: their callbacks)
    """

    scene: Any
    integrator: str
    settings: dict[str, Any]
    t: np.ndarray
    y: np.ndarray
    alpha: np.ndarray
    event_t: np.ndarray
    event_filament: np.ndarray
    event_alpha: np.ndarray
    stats: dict[str, int | None]
    wall_seconds: float
    t_end: float
    y_end: np.ndarray
    alpha_end: np.ndarray
    compile_seconds: float = 0.0


def resolve_settings(info, t_end, dt, rtol, atol, events, sample_dt,
                     adaptive: bool | None = None) -> dict[str, Any]:
    """Validate and fill in the run settings (one-line ParameterError on bad input).

    adaptive : False for an adaptive method run at a constant step (None: the method's own).
    Tolerances given to a run without step-size control are refused: they would do nothing.
    """
    t_end = check_range("T", t_end, 0.0, MAX_T, high_open=False)
    if events not in EVENT_POLICIES:
        raise ParameterError(f"events must be one of {EVENT_POLICIES}, got {events!r}")
    dt = info.default_dt if dt is None else check_range("dt", dt, MIN_DT, 1.0,
                                                           low_open=False)
    sample_dt = check_range("sample_dt", sample_dt, 0.0)
    if t_end / sample_dt > MAX_SAMPLES:
        raise ParameterError(
            f"sample_dt must be >= T / {MAX_SAMPLES:.0e} = {t_end / MAX_SAMPLES:.3g} (at most "
            f"{MAX_SAMPLES:.0e} samples are stored), got {sample_dt!r}"
        )
    settings: dict[str, Any] = {"T": t_end, "dt": dt, "events": events,
                                "sample_dt": sample_dt}
    controlled = info.adaptive if adaptive is None else bool(adaptive) and info.adaptive
    if not controlled:
        given = [name for name, v in (("rtol", rtol), ("atol", atol)) if v is not None]
        if given:
            how = ("has no error estimate" if not info.adaptive
                   else "runs at a constant step here (adaptive=False)")
            verb = "does" if len(given) == 1 else "do"
            raise ParameterError(
                f"{' and '.join(given)} {verb} nothing for {info.name}: it {how} and takes "
                f"the fixed step dt (default {info.default_dt:g})"
            )
    if info.adaptive:
        rtol = info.default_rtol if rtol is None else check_range(
            "rtol", rtol, MIN_TOLERANCE, 1.0, low_open=False)
        atol = rtol if atol is None else check_range("atol", atol, MIN_TOLERANCE, 1.0,
                                                     low_open=False)
        settings.update(rtol=rtol, atol=atol)
    return settings


def check_scene(scene: Any) -> None:
    """One-line ParameterError unless ``scene`` is a scene: an object with ``system()`` and
    ``initial_state()`` (a Scene, or an oscillator scene)."""
    if not (callable(getattr(scene, "system", None))
            and callable(getattr(scene, "initial_state", None))):
        raise ParameterError(f"scene must be a Scene (stokesfil.Scene, single_scene, "
                             f"pair_scene, row_scene) or an oscillator scene, got {scene!r}")


def start_state(scene, y0, alpha0, strain_bound: float = MAX_STRAIN
                ) -> tuple[Any, np.ndarray, np.ndarray]:
    """(system, y, alpha) at t = 0: the scene's own start unless y0 / alpha0 are given.

    Refuses a start with the wrong shapes, one the problem finds inadmissible (for filaments:
    crossing filaments, nodes below the wall) or one already beyond a switch target.
    """
    check_scene(scene)
    check_range("strain_bound", strain_bound, 0.0)
    system = scene.system()
    y_start, a_start = scene.initial_state()
    try:
        y = np.array(y_start if y0 is None else y0, dtype=float)
        alpha = np.array(a_start if alpha0 is None else alpha0, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"y0 and alpha0 must be arrays of numbers, got y0={y0!r}, "
                             f"alpha0={alpha0!r}") from None
    if y.shape != np.shape(y_start) or alpha.shape != np.shape(a_start):
        raise ParameterError(
            f"y0 must have shape {np.shape(y_start)} and alpha0 {np.shape(a_start)}, got "
            f"{y.shape} and {alpha.shape}"
        )
    if not np.all(np.abs(alpha) == 1.0):
        raise ParameterError(f"alpha0 entries must be +1 or -1, got {alpha.tolist()}")
    fns = problem.functions_of(system)
    if not fns.admissible(system, y, strain_bound):
        raise ParameterError(f"impossible start: {fns.failure_reason(system, y, strain_bound)}")
    g = np.empty(alpha.size)
    fns.switch_functions(system, alpha, y, g)
    if np.any(g >= 0):
        k = int(np.argmax(g))
        describe = getattr(scene, "describe_start_beyond_target", None)
        raise ParameterError(describe(k, alpha[k]) if describe else
                             f"switch {k + 1} starts beyond its target")
    return system, y, alpha


class Recorder:
    """Growable sample buffers, shared with the compiled loop (which fills them in place)."""

    def __init__(self, n_dof: int, n_switches: int, t_end: float, sample_dt: float):
        cap = min(int(math.ceil(t_end / sample_dt)) + 64, 1 << 16)  # grows on demand
        self.t = np.empty(cap)
        self.y = np.empty((cap, n_dof))
        self.alpha = np.empty((cap, n_switches))
        self.count = np.zeros(2, dtype=np.int64)  # [samples written, next sample index]
        self.sample_dt = sample_dt

    def add(self, t: float, y: np.ndarray, alpha: np.ndarray) -> None:
        if self.count[0] >= self.t.size:
            self.grow()
        i = self.count[0]
        self.t[i], self.y[i], self.alpha[i] = t, y, alpha
        self.count[0] += 1

    def extend(self, ts: np.ndarray, ys: np.ndarray, alpha: np.ndarray) -> None:
        """Add S samples at once: times ts (S,), states ys (S, n), all in the mode alpha."""
        s = int(ts.size)
        while self.count[0] + s > self.t.size:
            self.grow()
        i = self.count[0]
        self.t[i:i + s], self.y[i:i + s], self.alpha[i:i + s] = ts, ys, alpha
        self.count[0] += s

    def add_end(self, t_end: float, y: np.ndarray, alpha: np.ndarray) -> None:
        """Record the state at t_end unless the last sample is at t_end already (to
        round-off: then its time is set to t_end exactly)."""
        i = self.count[0] - 1
        if i >= 0 and abs(self.t[i] - t_end) <= 1e-12 * max(1.0, abs(t_end)):
            self.t[i] = t_end
        else:
            self.add(t_end, y, alpha)

    def grow(self) -> None:
        extra = max(1024, self.t.size // 2)
        self.t = np.concatenate([self.t, np.empty(extra)])
        self.y = np.concatenate([self.y, np.empty((extra, self.y.shape[1]))])
        self.alpha = np.concatenate([self.alpha, np.empty((extra, self.alpha.shape[1]))])

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, y, alpha) of the samples written: views of the buffers when they are at
        least 3/4 full (a run that sampled as planned; a copy of 20,000 samples of a pair
        costs as much as writing them did), else copies (a run that stopped early)."""
        n = self.count[0]
        if 4 * n >= 3 * self.t.size:
            return self.t[:n], self.y[:n], self.alpha[:n]
        return self.t[:n].copy(), self.y[:n].copy(), self.alpha[:n].copy()


class EventLog:
    """The switch events of a run: time, switch index, new alpha. Growable buffers, shared
    with the compiled loop (which appends to them in place at located events)."""

    def __init__(self, capacity: int = 256) -> None:
        self.t_buf = np.empty(capacity)
        self.switch_buf = np.empty(capacity, dtype=np.int64)
        self.alpha_buf = np.empty(capacity)
        self.count = np.zeros(1, dtype=np.int64)

    def flip(self, alpha: np.ndarray, switches, t: float) -> None:
        """Flip alpha[k] in place for every k in switches and record each at time t."""
        for k in switches:
            if self.count[0] >= self.t_buf.size:
                self.grow()
            alpha[k] = -alpha[k]
            i = self.count[0]
            self.t_buf[i], self.switch_buf[i], self.alpha_buf[i] = t, k, alpha[k]
            self.count[0] += 1

    def grow(self) -> None:
        extra = max(256, self.t_buf.size)
        self.t_buf = np.concatenate([self.t_buf, np.empty(extra)])
        self.switch_buf = np.concatenate([self.switch_buf, np.empty(extra, dtype=np.int64)])
        self.alpha_buf = np.concatenate([self.alpha_buf, np.empty(extra)])

    @property
    def t(self) -> np.ndarray:
        return self.t_buf[:self.count[0]].copy()

    @property
    def switch(self) -> np.ndarray:
        return self.switch_buf[:self.count[0]].copy()

    @property
    def alpha(self) -> np.ndarray:
        return self.alpha_buf[:self.count[0]].copy()

    def __len__(self) -> int:
        return int(self.count[0])


def finish(scene, integrator: str, settings: dict[str, Any], rec: Recorder, events: EventLog,
           stats: dict[str, Any], wall: float, t: float, y: np.ndarray,
           alpha: np.ndarray, compile_seconds: float = 0.0) -> RunResult:
    """The RunResult of a finished run."""
    ts, ys, als = rec.arrays()
    return RunResult(
        scene=scene, integrator=integrator, settings=settings, t=ts, y=ys, alpha=als,
        event_t=events.t, event_filament=events.switch.astype(int),
        event_alpha=events.alpha, stats=stats, wall_seconds=wall, t_end=t,
        y_end=y.copy(), alpha_end=alpha.copy(), compile_seconds=compile_seconds,
    )


def progress_bar(enabled: bool, total: float, name: str):
    """A tqdm bar over simulated time (None when disabled)."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=f"{name}", unit="T", bar_format="{l_bar}{bar}| t={n:.2f}/"
                "{total:.2f} [{elapsed}<{remaining}]")
