"""Manufactured solutions in time: a problem whose exact solution is chosen (code verification).

A manufactured problem wraps a registered system (the *inner* one, :mod:`stokesfil.problem`)
and a smooth y*(t) chosen in advance:

    dy/dt = F(y; alpha) + S(t; alpha),    S(t; alpha) = dy*/dt - F(y*(t); alpha),

so y*(t) is its exact solution whatever the mode alpha does, and the run's own switches are
events of the inner switch functions g_k(y, alpha) as always. Along y* they happen at times
t_k known to round-off (root search on the smooth t -> g_k(y*(t)) with the mode flipped at
each root, :meth:`ManufacturedScene.exact_events`). The check compares the end state with
y*(T) (the step error of the method) and the located event times with the t_k (the event
handling: an event found late by delta is an error delta there, whatever the state).

S takes the run's alpha, not the mode alpha*(t) of y*: with alpha*(t), S jumps at t_k, and
every step ending at or after t_k evaluates its last stage across that jump, an O(h) local
error that capped RK4 at order 1.3 in the first trial of this check. With the run's alpha
the right-hand side near y* is smooth between the run's own events.

F itself is not verified here: S is computed from the same F, so a wrong F would still have
y* as its exact solution. What is verified is everything that turns F into a trajectory:
the integrators, step-size control, the located (or step-end) events and the restarts.

Time enters as one extra state variable, because the contract's right-hand side is
autonomous: y_ext = (y, t) of shape (n + 1,), dt/dt = 1 (integrated exactly by every
method). The Jacobian handed to the methods is the inner one with a zero row and column for
t (dS/dt is left out: the contract asks for an approximation A good enough for a W-method,
and the one BDF's Newton iteration uses converges with it).

Solutions are chosen by the type of ``system.solution``, in two kinds:

- *state solutions* (:data:`SOLUTIONS`): a compiled y*(t), dy*/dt, and the source above
  from the same discrete F. :class:`AngleWave` for filaments whose state is node positions
  (the planar systems, with any hydrodynamics), :class:`AngleWave3D` for the 3D problem
  (docs/model.md §10: the same angles leaning out of the beat plane, any hydrodynamics).
  Another problem adds its own marker type and function there.
- *given sources* (:class:`FixedSource`): S is an array computed beforehand, S(t; alpha) =
  S for every t and alpha. The space verification (:mod:`.manufactured_space`) puts there
  the velocity that makes a chosen centreline a steady solution of the *continuum*
  equations, so that, unlike the state solutions, the run's error against it measures
  the discretization in space (F is then verified too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from ..errors import ParameterError
from .filament3d import drive_axis_unit


class AngleWave(NamedTuple):
    """y*(t) of F filaments with N segments each: inextensible shapes whose segment angles
    (from the z axis, as the base angle) are

        theta_kj(t) = a_k sin(w_k t + p_k) + b_k ((j + 1/2) / N) cos(w_k t + p_k),

    j = 0 .. N-1 from the base, so the base angle a_k sin(.) + b_k cos(.) / (2N) swings
    through both switch targets when a_k exceeds them. Nodes: x = base_x + ds sum sin theta,
    z = base_z + ds sum cos theta (every segment exactly ds long).

    base : (F, 2); amplitude a, frequency w (rad/T), phase p, bend b : (F,)
    """

    base: np.ndarray
    ds: float
    n_segments: int
    amplitude: np.ndarray
    frequency: np.ndarray
    phase: np.ndarray
    bend: np.ndarray


@njit(cache=True)
def angle_wave_state(solution, t, y, dy):
    """y = y*(t) and dy = dy*/dt, shape (F * N * 2,) in the planar state layout."""
    n = solution.n_segments
    ds = solution.ds
    for k in range(solution.base.shape[0]):
        arg = solution.frequency[k] * t + solution.phase[k]
        s, c = math.sin(arg), math.cos(arg)
        w = solution.frequency[k]
        a = solution.amplitude[k]
        b = solution.bend[k]
        x = solution.base[k, 0]
        z = solution.base[k, 1]
        vx = 0.0
        vz = 0.0
        for j in range(n):
            frac = (j + 0.5) / n
            theta = a * s + b * frac * c
            rate = w * (a * c - b * frac * s)
            x += ds * math.sin(theta)
            z += ds * math.cos(theta)
            vx += ds * math.cos(theta) * rate
            vz -= ds * math.sin(theta) * rate
            i = 2 * (k * n + j)
            y[i] = x
            y[i + 1] = z
            dy[i] = vx
            dy[i + 1] = vz


class AngleWave3D(NamedTuple):
    """y*(t) of F filaments of the 3D problem (docs/model.md §10): the segments of
    :class:`AngleWave` turned out of the beat plane towards the drive axis a_k by

        lean_kj(t) = l_k + c_k ((j + 1/2) / N) sin(w_k t + p_k),

    t_kj = cos(lean_kj) (sin theta_kj b_k + cos theta_kj e3) + sin(lean_kj) a_k (the start
    formula of :func:`.filament3d.start_nodes`, with b_k = a_k x e3), every segment exactly
    ds long; the switch reads arcsin(t_k0 . b_k) = arcsin(cos(lean) sin(theta)).

    base, drive_axis, beat_direction : (F, 3); amplitude, frequency (rad/T), phase, bend,
    lean (rad), lean_swing (rad at the tip) : (F,)
    """

    base: np.ndarray
    ds: float
    n_segments: int
    amplitude: np.ndarray
    frequency: np.ndarray
    phase: np.ndarray
    bend: np.ndarray
    lean: np.ndarray
    lean_swing: np.ndarray
    drive_axis: np.ndarray
    beat_direction: np.ndarray


@njit(cache=True)
def angle_wave_3d_state(solution, t, y, dy):
    """y = y*(t) and dy = dy*/dt, shape (F * N * 3,) in the 3D state layout (node-major
    x, y, z of the free nodes)."""
    n = solution.n_segments
    ds = solution.ds
    for k in range(solution.base.shape[0]):
        arg = solution.frequency[k] * t + solution.phase[k]
        s, c = math.sin(arg), math.cos(arg)
        w = solution.frequency[k]
        a = solution.amplitude[k]
        b = solution.bend[k]
        r = np.empty(3)
        v = np.zeros(3)
        for m in range(3):
            r[m] = solution.base[k, m]
        for j in range(n):
            frac = (j + 0.5) / n
            theta = a * s + b * frac * c
            theta_rate = w * (a * c - b * frac * s)
            lean = solution.lean[k] + solution.lean_swing[k] * frac * s
            lean_rate = w * solution.lean_swing[k] * frac * c
            st, ct = math.sin(theta), math.cos(theta)
            sl, cl = math.sin(lean), math.cos(lean)
            i = 3 * (k * n + j)
            for m in range(3):
                e3 = 1.0 if m == 2 else 0.0
                bm = solution.beat_direction[k, m]
                am = solution.drive_axis[k, m]
                tm = cl * (st * bm + ct * e3) + sl * am
                rate = (lean_rate * (-sl * (st * bm + ct * e3) + cl * am)
                        + cl * theta_rate * (ct * bm - st * e3))
                r[m] += ds * tm
                v[m] += ds * rate
                y[i + m] = r[m]
                dy[i + m] = v[m]


#: solution class -> its compiled (solution, t, y, dy) function
SOLUTIONS: dict[type, Any] = {AngleWave: angle_wave_state, AngleWave3D: angle_wave_3d_state}


def manufactured_state(solution, t, y, dy):
    """y = y*(t), dy = dy*/dt for the solution's type (:data:`SOLUTIONS`); compiled
    callers get the overload below, which picks the function at compile time."""
    SOLUTIONS[type(solution)](solution, t, y, dy)


@overload(manufactured_state, inline="always")
def _manufactured_state(solution, t, y, dy):
    fn = SOLUTIONS.get(getattr(solution, "instance_class", None))
    if fn is not None:
        return lambda solution, t, y, dy: fn(solution, t, y, dy)


class FixedSource(NamedTuple):
    """A given source: S(t; alpha) = ``source`` (n,) for every t and alpha, with ``state``
    (n,) the exact solution it was made for (steady: y*(t) = state), both in the inner
    system's state layout (module docstring)."""

    state: np.ndarray
    source: np.ndarray


@njit(cache=True)
def _state_solution_source(system, work, alpha, t):
    """work.source = S(t; alpha) = dy*/dt - F(y*(t); alpha) of a state solution."""
    manufactured_state(system.solution, t, work.y_star, work.source)
    problem.rhs(system.inner, work.inner, alpha, work.y_star, work.f_star)
    for i in range(work.source.shape[0]):
        work.source[i] -= work.f_star[i]


@njit(cache=True)
def _given_source(system, work, alpha, t):
    """work.source = the FixedSource's array."""
    src = system.solution.source
    for i in range(src.shape[0]):
        work.source[i] = src[i]


def manufactured_source(solution, system, work, alpha, t):
    """work.source = S(t; alpha) for the solution's kind (module docstring); compiled
    callers get the overload below, which picks the function at compile time."""
    if isinstance(solution, FixedSource):
        _given_source(system, work, alpha, t)
    else:
        _state_solution_source(system, work, alpha, t)


@overload(manufactured_source, inline="always")
def _manufactured_source(solution, system, work, alpha, t):
    cls = getattr(solution, "instance_class", None)
    if cls is FixedSource:
        return lambda solution, system, work, alpha, t: _given_source(system, work, alpha, t)
    if cls in SOLUTIONS:
        return lambda solution, system, work, alpha, t: _state_solution_source(
            system, work, alpha, t)


class ManufacturedSystem(NamedTuple):
    """inner: the wrapped registered system; solution: its y*(t) (:data:`SOLUTIONS`) or a
    :class:`FixedSource`."""

    inner: Any
    solution: Any


class ManufacturedWork(NamedTuple):
    """Scratch: the inner system's work, y*, dy*/dt (then the source), F(y*) and the inner
    Jacobian (n, n)."""

    inner: Any
    y_star: np.ndarray
    source: np.ndarray
    f_star: np.ndarray
    jac_inner: np.ndarray


@njit(cache=True)
def _fill_source(system, work, alpha, t):
    """work.source = S(t; alpha) (module docstring)."""
    manufactured_source(system.solution, system, work, alpha, t)


@njit(cache=True)
def manufactured_rhs(system, work, alpha, y, out):
    """out = (F(y; alpha) + S(t), 1) for y = (state, t), shape (n + 1,)."""
    n = y.shape[0] - 1
    problem.rhs(system.inner, work.inner, alpha, y[:n], out[:n])
    _fill_source(system, work, alpha, y[n])
    for i in range(n):
        out[i] += work.source[i]
    out[n] = 1.0


@njit(cache=True)
def manufactured_rhs_and_jacobian(system, work, alpha, y, f_out, jac_out):
    """f_out = the RHS and jac_out (n + 1, n + 1) = the inner A with a zero t row and
    column (module docstring)."""
    n = y.shape[0] - 1
    problem.rhs_and_jacobian(system.inner, work.inner, alpha, y[:n], f_out[:n],
                             work.jac_inner)
    _fill_source(system, work, alpha, y[n])
    for i in range(n):
        f_out[i] += work.source[i]
        row = jac_out[i]
        src = work.jac_inner[i]
        for j in range(n):
            row[j] = src[j]
        row[n] = 0.0
    f_out[n] = 1.0
    for j in range(n + 1):
        jac_out[n, j] = 0.0


@njit(cache=True)
def manufactured_switch_functions(system, alpha, y, g):
    problem.switch_functions(system.inner, alpha, y[:y.shape[0] - 1], g)


@njit(cache=True)
def manufactured_admissible(system, y, strain_bound):
    return problem.admissible(system.inner, y[:y.shape[0] - 1], strain_bound)


def make_manufactured_work(system: ManufacturedSystem) -> ManufacturedWork:
    size = _state_size(system.solution)
    return ManufacturedWork(
        inner=problem.make_work(system.inner), y_star=np.zeros(size), source=np.zeros(size),
        f_star=np.zeros(size), jac_inner=np.zeros((size, size)))


def _state_size(solution: Any) -> int:
    if isinstance(solution, AngleWave):
        return 2 * solution.base.shape[0] * solution.n_segments
    if isinstance(solution, AngleWave3D):
        return 3 * solution.base.shape[0] * solution.n_segments
    if isinstance(solution, FixedSource):
        return int(solution.state.shape[0])
    raise TypeError(f"no state size for {type(solution).__name__}")


def _failure_reason(system: ManufacturedSystem, y: np.ndarray, strain_bound: float) -> str:
    return problem.failure_reason(system.inner, y[:-1], strain_bound)


problem.register(ManufacturedSystem, problem.ProblemFunctions(
    rhs=manufactured_rhs, rhs_and_jacobian=manufactured_rhs_and_jacobian,
    switch_functions=manufactured_switch_functions, admissible=manufactured_admissible,
    make_work=make_manufactured_work, failure_reason=_failure_reason,
))


#: the base-angle swing of the default wave, in units of the larger switch target: it
#: passes both targets with margin (the crossings are transversal, so their times are
#: well conditioned)
AMPLITUDE_OVER_TARGET = 1.5
#: default beat period of the wave (T) and the bend of its shapes (rad at the tip)
WAVE_PERIOD = 0.25
WAVE_BEND = 0.3
#: the 3D wave's swing of the lean out of the beat plane (rad at the tip), about the
#: filament's own lean: a 3D scene's wave leaves the x-z plane even when it starts in it
WAVE_LEAN_SWING = 0.3


@dataclass(frozen=True)
class ManufacturedScene:
    """A filament scene with an :class:`AngleWave` as its exact solution (integrate() runs
    it like any scene). ``scene`` is the inner scene (its filaments, N, model options);
    the wave of filament k has the default amplitude, period and bend unless given, and
    phase ``k * phase_step`` (rad). A scene of the 3D problem (``scene.dim == 3``) gets the
    :class:`AngleWave3D` of the same angles, leaning about the filament's ``lean`` by
    ``lean_swing`` (rad at the tip)."""

    scene: Any
    period: float = WAVE_PERIOD
    bend: float = WAVE_BEND
    phase_step: float = 0.0
    horizon: float = 10.0  # exact events are listed up to this time (T)
    lean_swing: float = WAVE_LEAN_SWING

    @property
    def n_filaments(self) -> int:
        return self.scene.n_filaments

    def solution(self) -> AngleWave | AngleWave3D:
        s = self.scene
        fs = s.filaments
        target = max(max(abs(f.theta_left), abs(f.theta_right)) for f in fs)
        amplitude = AMPLITUDE_OVER_TARGET * target
        if amplitude + abs(self.bend) >= 0.5 * math.pi:
            raise ParameterError(f"the manufactured wave would reach the wall: switch "
                                 f"targets up to {target:.3g} rad need amplitude "
                                 f"{amplitude:.3g}; amplitude + bend must stay below pi/2")
        n_f = len(fs)
        angles = dict(
            ds=float(s.ds), n_segments=int(s.n_segments),
            amplitude=np.full(n_f, amplitude), frequency=np.full(n_f, 2 * math.pi / self.period),
            phase=self.phase_step * np.arange(n_f, dtype=float), bend=np.full(n_f, self.bend))
        if s.dim == 2:
            return AngleWave(base=np.array([[f.base_x, s.base_height] for f in fs],
                                           dtype=float), **angles)
        lean = np.array([f.lean for f in fs], dtype=float)
        if np.any(np.abs(lean) + abs(self.lean_swing) >= 0.5 * math.pi):
            raise ParameterError(f"the manufactured 3D wave would lie on the wall: lean + lean "
                                 f"swing must stay below pi/2, got leans up to "
                                 f"{np.abs(lean).max():.3g} and swing {self.lean_swing:.3g}")
        axes = np.array([drive_axis_unit(f.drive_axis) for f in fs], dtype=float)
        beat = np.cross(axes, [0.0, 0.0, 1.0])
        return AngleWave3D(
            base=np.array([[f.base_x, f.base_y, s.base_height] for f in fs], dtype=float),
            **angles, lean=lean, lean_swing=np.full(n_f, float(self.lean_swing)),
            drive_axis=axes, beat_direction=beat / np.linalg.norm(beat, axis=1)[:, None])

    def exact_state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(y*(t), dy*/dt) of the inner state (without the time entry)."""
        sol = self.solution()
        size = _state_size(sol)
        y, dy = np.empty(size), np.empty(size)
        SOLUTIONS[type(sol)](sol, float(t), y, dy)
        return y, dy

    def _inner_alpha0(self) -> np.ndarray:
        return np.asarray(self.scene.initial_state()[1], dtype=float)

    def exact_events(self) -> tuple[np.ndarray, np.ndarray]:
        """(times (K,), switch index (K,)) of y*'s own switches up to ``horizon``: the roots of
        t -> g_k(y*(t), alpha*) by Brent's method on a bracketing scan of 400 points per
        period (each crossing is transversal), in time order."""
        # imported here, not with the module: unpickling numba's cache index of the time loop
        # imports every problem module it holds, so every `stokesfil run` after a
        # verification imports this one, and scipy.optimize costs about 0.4 s of it
        from scipy.optimize import brentq

        inner = self.scene.system()
        fns = problem.functions_of(inner)
        alpha = self._inner_alpha0().copy()
        g = np.empty(alpha.size)

        def g_at(t: float, k: int) -> float:
            fns.switch_functions(inner, alpha, self.exact_state(t)[0], g)
            return float(g[k])

        times, index = [], []
        grid = np.arange(0.0, self.horizon + 1e-12, self.period / 400.0)
        t_prev = 0.0
        for t in grid[1:]:
            while True:
                fns.switch_functions(inner, alpha, self.exact_state(t)[0], g)
                crossed = [k for k in range(alpha.size) if g[k] >= 0.0]
                if not crossed:
                    break
                roots = [(brentq(g_at, t_prev, t, args=(k,), xtol=1e-15, rtol=1e-15), k)
                         for k in crossed]
                t_root, k = min(roots)
                times.append(t_root)
                index.append(k)
                alpha[k] = -alpha[k]
                t_prev = t_root
            t_prev = t
        return np.array(times), np.array(index, dtype=np.int64)

    def system(self) -> ManufacturedSystem:
        return ManufacturedSystem(inner=self.scene.system(), solution=self.solution())

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(y*(0) with the time entry 0, alpha0)."""
        y0, _ = self.exact_state(0.0)
        return np.append(y0, 0.0), self._inner_alpha0()
