"""Observables of docs/model.md §6, computed from a :class:`RunResult`.

Times are in T = l^4 mu / B. Frequencies are computed from the exact switch-event times the
driver records, not from samples: omega is the number of left-side switches (alpha -> +1)
per unit time over the late window [t_from, T], measured as (n - 1) / (t_n - t_1) over the n
left switches in the window (a whole number of periods, so no partial-period bias); a beat
slower than the window uses its last full period instead (``frequency_window``), and
:func:`omega_note` says so (and, when no full period was run at all, which T would do).
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from .. import problem
from ..errors import ParameterError, check_int, check_range, is_number
from ..model.forces import planar_forces
from ..model.scene import base_positions, phase_of
from .carpet import carpet_observables
from .row import phase_lag, row_observables

_F = TypeVar("_F", bound=Callable[..., Any])
#: the arguments of an observable that name a filament (0-based)
_FILAMENT_ARGUMENTS = ("filament", "first", "second")
#: the arguments that are times (T)
_TIME_ARGUMENTS = ("t_from", "t_to")
#: what every run's result has (a RunResult, or an object with the same event log)
_RESULT_FIELDS = ("t_end", "alpha", "event_t", "event_filament", "event_alpha")


def takes_result(fn: _F) -> _F:
    """Check the arguments of an observable of a run (one-line ParameterError): ``result``
    a RunResult (what :func:`stokesfil.integrate` returns; any object with its event log
    :data:`_RESULT_FIELDS` will do), a filament index an
    integer in [0, F), a time a finite number; the API's checks of what the CLI's do."""
    signature = inspect.signature(fn)

    @functools.wraps(fn)
    def checked(*args: Any, **kwargs: Any) -> Any:
        given = signature.bind(*args, **kwargs).arguments
        result = given.get("result")
        if not all(hasattr(result, name) for name in _RESULT_FIELDS):
            raise ParameterError(f"{fn.__name__}: result must be a RunResult (what "
                                 f"stokesfil.integrate returns), got {result!r:.60}")
        count = int(np.shape(result.alpha)[-1])
        for name in _FILAMENT_ARGUMENTS:
            if name in given:
                check_int(f"{fn.__name__}: {name}", given[name], 0, count - 1)
        for name in _TIME_ARGUMENTS:
            if given.get(name) is not None:
                check_range(f"{fn.__name__}: {name}", given[name])
        return fn(*args, **kwargs)

    return checked  # type: ignore[return-value]


@takes_result
def node_positions_3d(result, filament: int) -> np.ndarray:
    """Sampled nodes r_0..r_N of one filament, shape (S, N + 1, 3): x, y, z, base included
    (y = 0 for a planar run)."""
    sc = result.scene
    n = sc.n_segments
    dim = result.y.shape[1] // (sc.n_filaments * n)
    y = result.y.reshape(result.y.shape[0], sc.n_filaments, n, dim)[:, filament]
    if dim == 2:
        y = np.stack([y[..., 0], np.zeros_like(y[..., 0]), y[..., 1]], axis=-1)
    base = np.array([sc.filaments[filament].base_x, sc.filaments[filament].base_y,
                     sc.base_height])
    return np.concatenate([np.broadcast_to(base, (y.shape[0], 1, 3)), y], axis=1)


@takes_result
def node_positions(result, filament: int) -> np.ndarray:
    """Sampled nodes r_0..r_N of one filament, shape (S, N + 1, 2): x, z, base included (a
    3D run's nodes projected on the x-z plane; :func:`node_positions_3d` has all three)."""
    return node_positions_3d(result, filament)[..., [0, 2]]


def segment_angles(nodes: np.ndarray) -> np.ndarray:
    """theta_n = atan2(dx_n, dz_n) of each segment, shape (..., N)."""
    d = np.diff(nodes, axis=-2)
    return np.arctan2(d[..., 0], d[..., 1])


def beat_direction(filament) -> np.ndarray:
    """The unit beat direction b = a x e3 (3,) of a filament with drive axis a (e1 for the
    planar a = e2; docs/model.md §10)."""
    a = np.asarray(filament.drive_axis, dtype=float)
    b = np.cross(a / np.linalg.norm(a), [0.0, 0.0, 1.0])
    return b / np.linalg.norm(b)


@takes_result
def base_angles(result) -> np.ndarray:
    """theta_b(t) = arcsin(t_0 . b), shape (S, F) (b = e1 in the plane: arcsin(t_0 . e1))."""
    out = []
    for k, f in enumerate(result.scene.filaments):
        nodes = node_positions_3d(result, k)
        d = nodes[:, 1] - nodes[:, 0]
        if result.scene.dim == 2:  # the planar formula, to the last bit
            out.append(np.arcsin(d[:, 0] / np.hypot(d[:, 0], d[:, 2])))
        else:
            out.append(np.arcsin(d @ beat_direction(f) / np.linalg.norm(d, axis=1)))
    return np.stack(out, axis=1)


def load_rate_kernel(scene) -> None:
    """Call the compiled RHS once, at the scene's initial state, as :func:`base_angle_rates`
    calls it (the same argument types): its first call in a process loads it from the
    compile cache, tens of milliseconds that ``stokesfil run`` spends while its loop runs
    instead of in the figure's process."""
    system = scene.system()
    y, alpha = scene.initial_state()
    y = np.ascontiguousarray(y, dtype=float)
    problem.functions_of(system).rhs(system, problem.make_work(system),
                                     np.ascontiguousarray(alpha, dtype=float), y,
                                     np.empty(y.shape[0]))


@takes_result
def base_angle_rates(result, samples: np.ndarray | None = None) -> np.ndarray:
    """dtheta_b/dt (rad per T) at the given sample indices (default all), shape (S', F),
    from the model's own node velocities: the right-hand side evaluated at each sampled
    state and mode, not a finite difference of the samples (which misses the fast motion
    right after a switch). With d = r_1 - r_0 (r_0 fixed), t_0 = d / |d| and v the velocity
    of node 1, dtheta_b/dt = (b . v - (t_0 . b)(t_0 . v)) / (|d| cos theta_b); in the plane
    (d_z v_x - d_x v_z) / |d|^2."""
    sc = result.scene
    system = sc.system()
    rhs = problem.functions_of(system).rhs
    work = problem.make_work(system)
    idx = np.arange(result.t.size) if samples is None else np.asarray(samples, dtype=int)
    n = sc.n_segments
    dim = result.y.shape[1] // (sc.n_filaments * n)
    out = np.empty((idx.size, sc.n_filaments))
    vel = np.empty(result.y.shape[1])
    for row, i in enumerate(idx):
        y = np.ascontiguousarray(result.y[i])
        rhs(system, work, np.ascontiguousarray(result.alpha[i], dtype=float), y, vel)
        for k, f in enumerate(sc.filaments):
            j = dim * k * n  # node 1 of filament k
            if dim == 2:
                dx, dz = y[j] - f.base_x, y[j + 1] - sc.base_height
                out[row, k] = (dz * vel[j] - dx * vel[j + 1]) / (dx * dx + dz * dz)
                continue
            d = y[j:j + 3] - np.array([f.base_x, f.base_y, sc.base_height])
            v = vel[j:j + 3]
            length = np.linalg.norm(d)
            t0 = d / length
            b = beat_direction(f)
            sin_b = t0 @ b
            out[row, k] = (b @ v - sin_b * (t0 @ v)) / (length * math.sqrt(1.0 - sin_b ** 2))
    return out


@takes_result
def phases(result) -> np.ndarray:
    """phi(t) in [0, 1], shape (S, F) (docs/model.md §6, with the tilted-switch shift)."""
    th = base_angles(result)
    cols = []
    for k, f in enumerate(result.scene.filaments):
        cols.append(phase_of(th[:, k], result.alpha[:, k], f.theta_left, f.theta_right))
    return np.clip(np.stack(cols, axis=1), 0.0, 1.0)


@takes_result
def left_switch_times(result, filament: int) -> np.ndarray:
    """Times of the switches alpha -> +1 (at theta_L) of one filament."""
    sel = (result.event_filament == filament) & (result.event_alpha > 0)
    return result.event_t[sel]


@takes_result
def event_phase_difference(result, first: int = 0, second: int = 1
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Phase difference from the exact switch events: for each left switch of ``first`` at
    t_k (but the last), (t' - t_k) / (t_{k+1} - t_k) of the next left switch t' of ``second``,
    wrapped to [-0.5, 0.5). Unlike phi_2 - phi_1 of the sampled phases it does not oscillate
    within a beat (the phase is not uniform in time). Returns (t_k, dphi_k) arrays."""
    t1 = left_switch_times(result, first)
    t2 = left_switch_times(result, second)
    times, lags = [], []
    for k in range(t1.size - 1):
        j = np.searchsorted(t2, t1[k])
        if j < t2.size:
            times.append(t1[k])
            lags.append((t2[j] - t1[k]) / (t1[k + 1] - t1[k]))
    lags_arr = np.asarray(lags)
    return np.asarray(times), (lags_arr + 0.5) % 1.0 - 0.5


@takes_result
def periods(result, filament: int, t_from: float = 0.0) -> np.ndarray:
    """Successive beat periods (differences of left-switch times after t_from)."""
    ts = left_switch_times(result, filament)
    return np.diff(ts[ts >= t_from])


@takes_result
def frequency_window(result, filament: int = 0, t_from: float | None = None):
    """The left-switch times used for omega: those in [t_from, T], or, when the beat is so
    slow that fewer than two fall there, the last two of the run (one full late period).

    t_from defaults to 3/4 of the run (the paper's T* / T = 15 / 20).
    """
    if t_from is None:
        t_from = 0.75 * result.t_end
    ts = left_switch_times(result, filament)
    late = ts[ts >= t_from]
    return late if late.size >= 2 else ts[-2:]


@takes_result
def frequency(result, filament: int = 0, t_from: float | None = None) -> float:
    """omega in cycles per unit time from :func:`frequency_window` (NaN with < 2 switches)."""
    ts = frequency_window(result, filament, t_from)
    if ts.size < 2:
        return math.nan
    return (ts.size - 1) / (ts[-1] - ts[0])


#: a suggested T leaves this many beat periods in the late window [T*, T]
SUGGESTED_WINDOW_PERIODS = 3.0


@takes_result
def beat_period_estimate(result, filament: int = 0) -> float | None:
    """A rough beat period (T) from the switch events of a run too short to measure omega:
    the last left-to-left period if there is one, else twice the last interval between two
    switches, else four times the time to the first switch (a start at the mean angle is a
    quarter beat from its first target); None without any switch."""
    ts = left_switch_times(result, filament)
    if ts.size >= 2:
        return float(ts[-1] - ts[-2])
    ev = result.event_t[result.event_filament == filament]
    if ev.size >= 2:
        return 2.0 * float(ev[-1] - ev[-2])
    if ev.size == 1:
        return 4.0 * float(ev[0])
    return None


def _unit_name(result, k: int) -> str:
    """"filament k" (1-based), or "oscillator k" for a run of the oscillator model."""
    return (f"filament {k + 1}" if hasattr(getattr(result, "scene", None), "filaments")
            else f"oscillator {k + 1}")


def _drive(result, k: int) -> str:
    """What drives unit k, as a note writes it: "M_b = 1" of a filament, "F = 0.5" of the
    oscillators ("" when the result carries no scene)."""
    scene = getattr(result, "scene", None)
    if hasattr(scene, "filaments"):
        return f"M_b = {float(scene.filaments[k].base_moment):g}"
    return f"F = {float(scene.F):g}" if hasattr(scene, "F") else ""


@takes_result
def omega_note(result, filament: int, t_from: float) -> str | None:
    """None when omega is measured over left switches in [t_from, T]; otherwise what was
    done instead: a window that starts before T* (named), or no omega at all because T is
    too short for this beat, with a T that would leave a few periods after T*."""
    ts = left_switch_times(result, filament)
    late = ts[ts >= t_from]
    if late.size >= 2:
        return None
    name = _unit_name(result, filament)
    t_end = result.t_end
    if ts.size >= 2:
        return (f"{name}: omega is measured over [{ts[-2]:.4g}, {ts[-1]:.4g}], which starts "
                f"before T* = {t_from:.4g}: only {late.size} left switch(es) fall in "
                f"[T*, T] = [{t_from:.4g}, {t_end:.4g}] (2 needed)")
    period = beat_period_estimate(result, filament)
    drive = _drive(result, filament)
    if drive.endswith(" = 0"):
        return (f"{name}: omega not measured: {drive}: an undriven {name.split()[0]} never "
                f"switches")
    if period is None:
        return (f"{name}: omega not measured: no switch happened by T = {t_end:.4g}, too short "
                f"for {drive}; try --T {max(20.0, 10.0 * t_end):.3g}")
    # keep the ratio T* / T when T* was the default 3/4 of T; keep T* otherwise
    ratio = t_from / t_end if t_end > 0 else 0.75
    need = SUGGESTED_WINDOW_PERIODS * period
    suggest = need / (1.0 - ratio) if ratio < 0.99 else t_from + need
    count = "no left switch" if ts.size == 0 else "1 left switch"
    return (f"{name}: omega not measured: {count} in the whole run, 2 needed in [T*, T] = "
            f"[{t_from:.4g}, {t_end:.4g}]; T = {t_end:.4g} is too short for {drive} "
            f"(beat period about {period:.3g} T): try --T {suggest:.3g}")


def perpendicular_drag(a: float) -> float:
    """xi_perp = 4 pi mu / ln(2 l / a) (docs/model.md §6), with l = mu = 1: the rft drag
    law's (docs/model.md §9.1)."""
    from ..model.rft import drag_coefficients

    return drag_coefficients(check_range("a (filament radius)", a, 0.0, 2.0))[0]


def sperm_number(omega_cycles: float, a: float) -> dict[str, float]:
    """Sp = (l^4 xi_perp omega / B)^(1/4) under both readings of omega.

    Returns {"cycles": Sp with omega in cycles per T, "radians": Sp with 2 pi omega}.
    """
    xi = perpendicular_drag(a)
    if not is_number(omega_cycles):  # NaN is allowed: an omega not measured
        raise ParameterError(f"sperm_number: omega must be a number, got {omega_cycles!r}")
    if not np.isfinite(omega_cycles) or omega_cycles <= 0:
        return {"cycles": math.nan, "radians": math.nan}
    return {"cycles": (xi * omega_cycles) ** 0.25,
            "radians": (xi * 2.0 * math.pi * omega_cycles) ** 0.25}


def curvature_sign_changes(nodes: np.ndarray, threshold: float = 1e-6) -> np.ndarray:
    """Number of sign changes of the discrete curvature theta_n - theta_{n-1} along 0 < s < l.

    nodes : (..., N + 1, 2). Joints with |curvature| * ds below ``threshold`` (rad) are
    skipped, so a straight stretch does not count as a sign change. Returns shape (...).
    """
    kappa = np.diff(segment_angles(nodes), axis=-1)
    flat = kappa.reshape(-1, kappa.shape[-1])
    counts = np.empty(flat.shape[0], dtype=int)
    for i, row in enumerate(flat):
        s = np.sign(row[np.abs(row) > threshold])
        counts[i] = int(np.count_nonzero(s[1:] != s[:-1]))
    return counts.reshape(kappa.shape[:-1])


@takes_result
def waviness(result, filament: int = 0, t_from: float | None = None) -> dict[str, float]:
    """Curvature sign changes over the late window: mean and max over samples."""
    if t_from is None:
        t_from = 0.75 * result.t_end
    sel = result.t >= t_from
    counts = curvature_sign_changes(node_positions(result, filament)[sel])
    if counts.size == 0:
        return {"mean": math.nan, "max": math.nan}
    return {"mean": float(counts.mean()), "max": float(counts.max())}


@takes_result
def length_error_max(result) -> float:
    """max over samples, filaments and segments of | |dr_n| - ds | / ds (3D lengths for a 3D
    run)."""
    ds = result.scene.ds
    worst = 0.0
    for k in range(result.scene.n_filaments):
        if result.scene.dim == 2:
            d = np.diff(node_positions(result, k), axis=1)
            length = np.hypot(d[..., 0], d[..., 1])
        else:
            length = np.linalg.norm(np.diff(node_positions_3d(result, k), axis=1), axis=-1)
        worst = max(worst, float(np.max(np.abs(length - ds)) / ds))
    return worst


@takes_result
def alpha_history(result, filament: int) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-constant alpha(t) of one filament: (switch times incl. 0, alpha after each)."""
    sel = result.event_filament == filament
    alpha0 = result.alpha[0, filament]
    return (np.concatenate([[0.0], result.event_t[sel]]),
            np.concatenate([[alpha0], result.event_alpha[sel]]))


@takes_result
def sync_order_parameter(result, t_from: float, first: int = 0, second: int = 1,
                         t_to: float | None = None) -> float:
    """Q = -(1/(T - T*)) int_{T*}^{T} alpha_1 alpha_2 dt, exact from the switch events
    (over [t_from, t_to] when t_to is given, T the run's end otherwise).

    Q = -1 exactly in phase, +1 exactly anti-phase (docs/model.md §6).
    """
    t_end = result.t_end if t_to is None else min(float(t_to), result.t_end)
    if not t_from < t_end:
        return math.nan
    t1, a1 = alpha_history(result, first)
    t2, a2 = alpha_history(result, second)
    cuts = np.unique(np.concatenate([t1, t2, [t_from, t_end]]))
    cuts = cuts[(cuts >= t_from) & (cuts <= t_end)]
    mids = 0.5 * (cuts[:-1] + cuts[1:])
    v1 = a1[np.searchsorted(t1, mids, side="right") - 1]
    v2 = a2[np.searchsorted(t2, mids, side="right") - 1]
    return float(-np.sum(v1 * v2 * np.diff(cuts)) / (t_end - t_from))


@takes_result
def q_note(result, t_from: float, first: int = 0, second: int = 1,
           t_to: float | None = None) -> str | None:
    """None when Q over [t_from, T] (T = t_to when given, else the run's end) measures a
    phase relation: both filaments switch in the window. Otherwise why Q is not measured: a
    filament whose alpha stays constant over the window makes Q = +-1 say only which way
    each is pushed, which reads like a result."""
    t_end = result.t_end if t_to is None else min(float(t_to), result.t_end)
    for k in (first, second):
        times = result.event_t[result.event_filament == k]
        if not np.any((times >= t_from) & (times <= t_end)):
            return (f"Q not measured: {_unit_name(result, k)} does not switch in [T*, T] = "
                    f"[{t_from:.4g}, {t_end:.4g}], so its alpha is constant there")
    return None


@takes_result
def measured_q(result, t_from: float, first: int = 0, second: int = 1,
               t_to: float | None = None) -> float | None:
    """:func:`sync_order_parameter`, or None when :func:`q_note` says it is not measured."""
    if q_note(result, t_from, first, second, t_to) is not None:
        return None
    return sync_order_parameter(result, t_from, first, second, t_to)


#: below this share of the mean |sum_n f_x,n z_n| a beat is said to pump in no direction
PUMPING_RESOLUTION = 0.01


@takes_result
def pumping(result, filament: int = 0, t_from: float | None = None) -> dict[str, Any]:
    """The direction a filament's beat pumps fluid along the wall, which names its effective
    stroke: P = < sum_n f_x,n z_n >, the force each node exerts on the fluid along x times
    its height, averaged over the whole beats between the first and last left switches in
    [t_from, T] (trapezoid rule on the samples; t_from defaults to 3/4 of the run). Above a
    no-slip wall a force f_x at height z carries a far-field volume flux along x in
    proportion to f_x z, so P > 0 pumps towards +x: the effective stroke points to +x.

    Keys: ``pumping`` (P, in units of B / l), ``pumping_scale`` (the mean of |sum f_x z|),
    ``stroke`` ("+x", "-x", or None when |P| is below PUMPING_RESOLUTION of the scale),
    ``pumping_window`` [t_a, t_b], ``pumping_note``; the values are None
    with a note when not measured (fewer than two left switches in the window, fewer than
    10 samples a beat, or the constraint tension model, whose tensions are not the penalty
    forces)."""
    sc = result.scene
    if t_from is None:
        t_from = 0.75 * result.t_end
    empty = {"pumping": None, "pumping_scale": None, "stroke": None, "pumping_window": None}
    if sc.tension != "penalty":
        return {**empty, "pumping_note": "pumping not measured: the constraint tension model"}
    if getattr(sc, "dim", 2) != 2:
        return {**empty, "pumping_note": "pumping not measured: a 3D run (the planar forces)"}
    ts = left_switch_times(result, filament)
    ts = ts[ts >= t_from]
    if ts.size < 2:
        return {**empty, "pumping_note": "pumping not measured: fewer than two left switches "
                f"in [{t_from:.4g}, {result.t_end:.4g}]"}
    inside = (result.t >= ts[0]) & (result.t <= ts[-1])
    if inside.sum() < 10 * (ts.size - 1):
        return {**empty, "pumping_note": "pumping not measured: fewer than 10 samples a beat "
                "(a smaller sample_dt)"}
    nodes = node_positions(result, filament)[inside]
    alpha = result.alpha[inside, filament]
    fil = sc.filaments[filament]
    forces = np.empty((sc.n_segments, 2))
    moment = np.empty(nodes.shape[0])
    for i in range(nodes.shape[0]):
        planar_forces(np.ascontiguousarray(nodes[i]), float(alpha[i]), fil.base_moment,
                      sc.stiffness, sc.ds, forces)
        moment[i] = float(np.dot(forces[:, 0], nodes[i, 1:, 1]))
    t = result.t[inside]
    value = float(np.trapezoid(moment, t) / (t[-1] - t[0]))
    scale = float(np.trapezoid(np.abs(moment), t) / (t[-1] - t[0]))
    # a symmetric beat pumps nothing: below 1 % of the mean |f_x z| no direction is named
    stroke = None if abs(value) < PUMPING_RESOLUTION * scale else ("+x" if value > 0 else "-x")
    return {"pumping": value, "pumping_scale": scale, "stroke": stroke,
            "pumping_window": [float(t[0]), float(t[-1])],
            "pumping_note": None if stroke else "no effective stroke: |P| below 1 % of the "
                                                "mean |sum f_x z| (a symmetric beat)"}


def line_positions(scene) -> np.ndarray | None:
    """Positions (F,) in l of the bases along the line they stand on: base_x when every
    base is on the x axis (the planar rows), else the distance along the line from the
    first base in the direction of the last (a row along y: base_y); None when the bases
    are not on one line (a carpet) or there is one filament."""
    if all(f.base_y == 0.0 for f in scene.filaments):
        return np.array([f.base_x for f in scene.filaments], dtype=float)
    xy = base_positions(scene.filaments)
    rel = xy - xy[0]
    far = rel[int(np.argmax(np.hypot(rel[:, 0], rel[:, 1])))]
    length = float(np.hypot(*far))
    if length == 0.0:
        return None
    e = far / length
    off_line = np.abs(rel[:, 0] * e[1] - rel[:, 1] * e[0])
    if off_line.max() > 1e-9 * length:
        return None
    return rel @ e


def _line_direction(scene, sign: str) -> str:
    """"+y" / "-y" for a row along y, else "+(ex, ey)": the direction (sign "+" or "-") of
    increasing :func:`line_positions` on the wall."""
    xy = base_positions(scene.filaments)
    rel = xy - xy[0]
    far = rel[int(np.argmax(np.hypot(rel[:, 0], rel[:, 1])))]
    e = far / np.hypot(*far)
    if abs(e[0]) < 1e-12:
        return ("+y" if (sign == "+") == (e[1] > 0) else "-y")
    return f"{sign}({e[0]:.3g}, {e[1]:.3g})"


#: the fewest filaments whose bases off one line make a carpet in summary.json
CARPET_MIN_FILAMENTS = 4


def is_carpet(scene) -> bool:
    """Four or more filaments whose bases are not on one line (summary.json's ``carpet``)."""
    return scene.n_filaments >= CARPET_MIN_FILAMENTS and line_positions(scene) is None


@takes_result
def carpet_summary(result, t_from: float) -> dict[str, Any]:
    """:func:`.carpet.carpet_observables` of a run over [t_from, T] (its keys; the values
    not measured are None with the ``note`` saying why), with the beat direction the wave's
    angle is measured from (``beat_direction``, (x, y) of b = a x e3: +x unless a filament
    has another drive axis, then a ``note`` says the angle is from +x all the same)."""
    sc = result.scene
    out = carpet_observables([left_switch_times(result, k) for k in range(sc.n_filaments)],
                             base_positions(sc.filaments), t_from, result.t_end)
    beats = {tuple(np.round(beat_direction(f)[:2], 12)) for f in sc.filaments}
    out["beat_direction"] = [float(v) for v in next(iter(beats))] if len(beats) == 1 else None
    if beats != {(1.0, 0.0)}:
        other = "filaments beat along other directions than +x; the wave angle is from +x"
        out["note"] = "; ".join(n for n in (out.get("note"), other) if n)
    return out


@takes_result
def summarize(result, t_from: float) -> dict[str, Any]:
    """The numbers ``stokesfil run`` writes to summary.json."""
    sc = result.scene
    omegas = [frequency(result, k, t_from) for k in range(sc.n_filaments)]
    sps = [sperm_number(w, sc.drag_radius) for w in omegas]
    per = [periods(result, k, t_from) for k in range(sc.n_filaments)]
    out = {
        "omega": omegas,
        "omega_units": "left-side switches (cycles) per unit time T = l^4 mu / B",
        "omega_window": [
            [float(w[0]), float(w[-1])] if w.size >= 2 else None
            for w in (frequency_window(result, k, t_from) for k in range(sc.n_filaments))
        ],
        "omega_radians": [2 * math.pi * w for w in omegas],
        "sperm_number": [s["radians"] for s in sps],
        "sperm_number_cycles": [s["cycles"] for s in sps],
        "sperm_number_note": "sperm_number uses omega in radians per T (2 pi x cycles); "
                             "sperm_number_cycles uses cycles per T",
        "omega_notes": [omega_note(result, k, t_from) for k in range(sc.n_filaments)],
        "period_spread": [float(np.ptp(p)) if p.size else math.nan for p in per],
        "waviness": [waviness(result, k, t_from) for k in range(sc.n_filaments)],
        "Q": measured_q(result, t_from) if sc.n_filaments >= 2 else None,
        "Q_note": q_note(result, t_from) if sc.n_filaments >= 2 else None,
        "length_error_max": length_error_max(result),
        "n_switches": int(result.event_t.size),
    }
    if sc.n_filaments == 1:  # which way the beat pumps: its effective stroke
        out["pumping"] = pumping(result, 0, t_from)
    if sc.n_filaments == 2:  # a pair: its locked phase lag, beside Q
        out["lag"] = phase_lag(left_switch_times(result, 0), left_switch_times(result, 1),
                               t_from, result.t_end)
    line = line_positions(sc)
    if sc.n_filaments >= 3 and line is not None:  # a row: its wave
        out["row"] = row_observables(
            [left_switch_times(result, k) for k in range(sc.n_filaments)], line, t_from,
            result.t_end)
        if out["row"].get("wave_direction") in ("+x", "-x") and not all(
                f.base_y == 0.0 for f in sc.filaments):  # positions are along the line
            out["row"]["wave_direction"] = _line_direction(
                sc, out["row"]["wave_direction"][0])
    if is_carpet(sc):  # bases on the wall plane: the carpet's wave vector and order
        out["carpet"] = carpet_summary(result, t_from)
    return out
