"""Scenes: filaments on the wall, their parameters and initial state (docs/model.md §1-5).

A scene declares what it contains; :meth:`Scene.system` assembles only what that needs:
planar x-z arithmetic (every filament of docs/model.md beats in the x-z plane), the wall image
system only when ``wall`` is on, and inter-filament coupling only for two or more filaments
with ``coupled`` on.

Lengths are in filament length l; the filament has N segments of rest length ds = 1/N.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numba
import numpy as np

from ..errors import ParameterError, check_field_types, check_int, check_range
from ..jsonio import canonical_float
from ..kernels.mobility import pair_coupling, pair_kernel
from . import filament3d, presets, rft, sbt, slender3d
from .parameters import (
    BASE_MOMENT,
    LATTICES,
    MAX_FILAMENTS,
    MIN_SEPARATION,
    PAIR_ANGLE,
    PHASE_DIFFERENCE,
    ROW_AXES,
    SEGMENTS,
    SEPARATION,
    STIFFNESS,
    TARGET_ANGLE,
)
from .system import PlanarSystem

PAPER_THETA = 0.15 * math.pi  # Theta of docs/model.md §1
#: allowed eps / ds: a blob much smaller than the node spacing leaves the filament a row of
#: point forces with gaps (and steps shrink with eps); larger than the filament is no model
MIN_EPS_PER_DS = 0.05
MAX_EPS = 1.0
#: where the node forces act (Scene.stokeslets)
STOKESLET_PLACEMENTS = ("nodes", "midpoints")
#: how the segment lengths are held (Scene.tension)
TENSION_MODELS = ("penalty", "constraint")
#: the mobility near the wall (Scene.wall_mobility)
WALL_MOBILITIES = ("images", "damped")
#: the hydrodynamic models besides today's node Stokeslets (Scene.hydrodynamics): each is
#: one module with ``check(scene)`` (ParameterError for what it cannot represent) and
#: ``build_system(scene)`` (its compiled system); docs/methods.md "Adding a hydrodynamic model"
HYDRODYNAMIC_MODELS = {"rft": rft, "sbt": sbt}
HYDRODYNAMICS = ("stokeslets", *HYDRODYNAMIC_MODELS)
#: the hydrodynamic models that have a three-dimensional problem (docs/model.md §10): each
#: has ``check(scene)`` and ``build_system(scene)``, as above
THREE_D_MODELS = {"stokeslets": filament3d, "rft": slender3d.RFT_3D, "sbt": slender3d.SBT_3D}
#: the drive axis of docs/model.md §3 (e2): a scene whose filaments all keep it, stand on
#: the x axis and start in the x-z plane runs the planar problem
PLANAR_DRIVE_AXIS = (0.0, 1.0, 0.0)


def has_wall(hydrodynamics: str) -> bool:
    """Does the hydrodynamic model have the wall (False for rft, a local drag law)?"""
    model = HYDRODYNAMIC_MODELS.get(hydrodynamics)
    return getattr(model, "HAS_WALL", True)


#: the filament radius a of [Guo 2018] (l), and the range a scene may set
PAPER_RADIUS = 0.05
MAX_RADIUS = 0.2


#: how error messages name the fields of Filament and Scene (the flags' names)
FILAMENT_LABELS = {"base_x": "base x", "base_y": "base y", "base_moment": "Mb",
                   "theta_left": "theta-left", "theta_right": "theta-right",
                   "segment_angles": "segment angles"}
SCENE_LABELS = {"n_segments": "N", "stiffness": "K", "base_height": "base height",
                "switch_arclength": "switch arclength", "wall_mobility": "wall mobility",
                "motor_length": "motor length", "radius": "a (filament radius)"}


@dataclass(frozen=True)
class Filament:
    """One filament: base position, drive, switch targets and initial state.

    base_x, base_y : base position (x, y) on the wall (l); a base off the x axis
        (base_y != 0) makes the scene three-dimensional (docs/model.md §10)
    base_moment : M_b (B / l)
    theta_left, theta_right : signed switch targets (rad), -pi/2 < theta_left < theta_right < pi/2
    phase : initial phase in [0, 1) (docs/model.md §6); if given it sets tilt and alpha
    tilt : initial base angle (rad) when phase is None; alpha : initial switch state (+1 or -1)
    curvature : initial uniform curvature (1/l) of the starting arc (0 = straight)
    segment_angles : initial angles theta_n (rad) of all N segments instead of the arc
        (the ``limit-cycle-start`` preset sets them; None: the arc)
    lean : initial angle (rad) of the start out of the beat plane, towards the drive axis
        (docs/model.md §10; 0: in the plane)
    drive_axis : axis a of the base motor, parallel to the wall (docs/model.md §10; the
        default e2 drives the beat in the x-z plane)
    """

    base_x: float = 0.0
    base_y: float = 0.0
    base_moment: float = 1.0
    theta_left: float = -PAPER_THETA
    theta_right: float = PAPER_THETA
    phase: float | None = None
    tilt: float = 0.0
    alpha: int = 1
    curvature: float = 0.0
    segment_angles: tuple[float, ...] | None = None
    lean: float = 0.0
    drive_axis: tuple[float, float, float] = PLANAR_DRIVE_AXIS

    @property
    def in_beat_plane(self) -> bool:
        """Whether the filament starts in the x-z plane with the planar drive axis."""
        return (self.lean == 0.0 and filament3d.drive_axis_unit(self.drive_axis).tolist()
                == list(PLANAR_DRIVE_AXIS))

    def __post_init__(self) -> None:
        """Each field of its annotated type (one-line ParameterError): the API's check of what
        the scene file's key types check; a list of segment angles is kept as a tuple."""
        check_field_types(self, "filament", FILAMENT_LABELS)
        if isinstance(self.segment_angles, list):
            object.__setattr__(self, "segment_angles", tuple(self.segment_angles))

    @property
    def mean_angle(self) -> float:
        return 0.5 * (self.theta_left + self.theta_right)

    @property
    def half_width(self) -> float:
        return 0.5 * (self.theta_right - self.theta_left)

    def initial_tilt_alpha(self) -> tuple[float, int]:
        """(base angle, alpha) at t = 0, from the phase if one is given."""
        if self.phase is None:
            return self.tilt, self.alpha
        return tilt_alpha_from_phase(self.phase, self.theta_left, self.theta_right)

    def validate(self, name: str = "filament") -> None:
        BASE_MOMENT.check(f"{name} Mb", self.base_moment)
        check_range(f"{name} base x", self.base_x)
        check_range(f"{name} base y", self.base_y)
        tl = TARGET_ANGLE.check(f"{name} theta-left", self.theta_left)
        tr = TARGET_ANGLE.check(f"{name} theta-right", self.theta_right)
        if not tl < tr:
            raise ParameterError(
                f"{name} targets must be ordered -pi/2 < theta-left < theta-right < pi/2, "
                f"got theta-left={tl:g}, theta-right={tr:g}"
            )
        if self.phase is not None:
            check_range(f"{name} phase", self.phase, 0.0, 1.0, low_open=False)
            if self.tilt != 0.0 or self.alpha != 1:
                raise ParameterError(
                    f"{name} gives a phase and a tilt or alpha: the phase sets both; give "
                    f"one or the other (tilt={self.tilt:g}, alpha={self.alpha:+d})")
        else:
            check_range(f"{name} tilt", self.tilt, -math.pi / 2, math.pi / 2)
            if self.alpha not in (1, -1):
                raise ParameterError(f"{name} alpha must be +1 or -1, got {self.alpha!r}")
        check_range(f"{name} curvature", self.curvature, -math.pi, math.pi)
        check_range(f"{name} lean", self.lean, -math.pi / 2, math.pi / 2)
        try:
            filament3d.drive_axis_unit(self.drive_axis)
        except ParameterError as exc:
            raise ParameterError(f"{name} {exc}") from None


def base_positions(filaments: Sequence[Filament]) -> np.ndarray:
    """The bases (x, y) on the wall, shape (F, 2) in l."""
    return np.array([[f.base_x, f.base_y] for f in filaments], dtype=float).reshape(-1, 2)


def check_base_separation(filaments: Sequence[Filament]) -> None:
    """One-line ParameterError when two bases are MIN_SEPARATION or closer on the wall (the
    distance in the wall plane, sqrt(dx^2 + dy^2)), naming the closest such pair."""
    if len(filaments) < 2:
        return
    xy = base_positions(filaments)
    i, j = np.triu_indices(len(filaments), 1)
    dist = np.hypot(xy[j, 0] - xy[i, 0], xy[j, 1] - xy[i, 1])
    p = int(np.argmin(dist))
    if dist[p] <= MIN_SEPARATION:
        raise ParameterError(
            f"d (base separation) must be > {MIN_SEPARATION} so filaments cannot touch "
            f"(docs/model.md §1), got {dist[p]:g} between filaments {i[p] + 1} and "
            f"{j[p] + 1}"
        )


def tilt_alpha_from_phase(phase: float, theta_left: float, theta_right: float) -> tuple[float, int]:
    """Invert phi = (Theta + alpha (theta_b - m)) / (4 Theta) + (1 - alpha)/4 (docs/model.md §6)."""
    mean = 0.5 * (theta_left + theta_right)
    half = 0.5 * (theta_right - theta_left)
    phase = phase % 1.0
    if phase < 0.5:
        return mean + 4.0 * half * phase - half, 1
    return mean + half - 4.0 * half * (phase - 0.5), -1


def phase_of(
    theta_b: np.ndarray, alpha: np.ndarray, theta_left: float, theta_right: float
) -> np.ndarray:
    """Phase phi in [0, 1] of docs/model.md §6, with theta_b - m for a tilted switch."""
    mean = 0.5 * (theta_left + theta_right)
    half = 0.5 * (theta_right - theta_left)
    alpha = np.asarray(alpha, dtype=float)
    return (half + alpha * (np.asarray(theta_b) - mean)) / (4.0 * half) + (1.0 - alpha) / 4.0


@dataclass(frozen=True)
class Scene:
    """Filaments on a wall sharing N, K and eps.

    n_segments : N, segments per filament (>= 2); ds = 1 / N
    stiffness : tensile stiffness K (> 0)
    eps : regularization (> 0); None means eps = ds (the paper's eps = a)
    wall : no-slip wall at z = 0 (False: free space); a model that has no wall (rft)
        records False whatever it is given (:func:`has_wall`)
    coupled : hydrodynamic coupling between filaments
    base_height : height of the base node above the wall (l, >= 0)
    preset : the named reading the scene was built under (model/presets.py; recorded only)
    stokeslets : where the node forces act: "nodes" (docs/model.md) or "midpoints" of the
        segments (the ``midpoint-stokeslets`` preset, model/midpoint.py)
    switch_arclength : None (docs/model.md §5: the switch reads the first segment) or s* in
        (0, 1]: the switch reads the chord from the base to the point at arclength s*,
        interpolated between nodes (model/chord_switch.py)
    tension : "penalty" (docs/model.md §3: the K e_n forces) or "constraint" (tensions as
        Lagrange multipliers that hold every segment at ds, model/constrained.py; K unused)
    hydrodynamics : "stokeslets" (docs/model.md §4, regularized Stokeslets at the nodes),
        "rft" (local resistive-force theory) or "sbt" (nonlocal slender-body theory above
        the wall), docs/model.md §9
    radius : the filament radius a (l), a physical parameter independent of N, read by
        rft and sbt only (stokeslets' thickness is eps)
    dimensions : None (the problem the scene needs: planar when every filament stands on
        the x axis, starts in the x-z plane and keeps the drive axis e2, else 3D), 3 (the
        3D problem on any scene, docs/model.md §10) or 2 (planar; refused for a scene that
        needs 3D)
    threads : threads of the mobility product between coupled filaments (1 .. numba's
        thread count; the product agrees with the serial one to round-off): an execution
        setting, not part of the model, so it is left out of the scene's key
        (:func:`scene_to_json`)
    """

    filaments: tuple[Filament, ...] = (Filament(),)
    n_segments: int = 20
    stiffness: float = 5000.0
    eps: float | None = None
    wall: bool = True
    coupled: bool = True
    base_height: float = 0.0
    preset: str = "literal"
    stokeslets: str = "nodes"
    switch_arclength: float | None = None
    tension: str = "penalty"
    wall_mobility: str = "images"
    motor_length: float = 0.0
    hydrodynamics: str = "stokeslets"
    radius: float = PAPER_RADIUS
    threads: int = 1
    dimensions: int | None = None

    @property
    def needs_3d(self) -> bool:
        """Whether a filament stands off the x axis (base_y != 0), leaves the x-z plane at
        the start or is driven about another axis than e2 (so that the planar problem
        cannot represent the scene)."""
        return not all(f.in_beat_plane and f.base_y == 0.0 for f in self.filaments)

    @property
    def dim(self) -> int:
        """2 (the planar problem) or 3 (docs/model.md §10): the state has dim * F * N
        entries."""
        return 3 if self.dimensions == 3 or self.needs_3d else 2

    def __post_init__(self) -> None:
        """Each field of its annotated type (one-line ParameterError naming the field as the
        CLI does: ``Scene(n_segments="20")``, ``Scene(wall="no")`` are refused, as the flags
        and scene-file keys refuse them); a list of filaments is kept as a tuple."""
        check_field_types(self, "scene", SCENE_LABELS)
        if isinstance(self.filaments, list):
            object.__setattr__(self, "filaments", tuple(self.filaments))
        if self.wall and not has_wall(self.hydrodynamics):
            # a model without a wall (rft) records what it computes: wall = False, so
            # summary.json, the run line ("no wall") and the store key say so
            object.__setattr__(self, "wall", False)

    @property
    def ds(self) -> float:
        return 1.0 / self.n_segments

    @property
    def regularization(self) -> float:
        return self.ds if self.eps is None else float(self.eps)

    @property
    def drag_radius(self) -> float:
        """The radius a (l) of the Sperm number's xi_perp = 4 pi mu / ln(2 l / a): the
        filament's radius under a slender model (docs/model.md §9), else the paper's reading
        a = eps = ds (docs/model.md §6)."""
        return float(self.radius) if self.hydrodynamics in HYDRODYNAMIC_MODELS else self.ds

    @property
    def n_filaments(self) -> int:
        return len(self.filaments)

    @property
    def dof(self) -> int:
        return self.dim * self.n_filaments * self.n_segments

    @property
    def needs_coupling(self) -> bool:
        return self.coupled and self.n_filaments > 1

    def validate(self) -> Scene:
        check_int("N", self.n_segments, int(SEGMENTS.low), int(SEGMENTS.high))
        STIFFNESS.check("K", self.stiffness)
        if self.eps is not None:
            check_range("eps", self.eps, 0.0, math.inf)
            low = MIN_EPS_PER_DS * self.ds
            if not low <= self.eps <= MAX_EPS:
                raise ParameterError(
                    f"eps must be in [{MIN_EPS_PER_DS:g} ds, {MAX_EPS:g}] = [{low:.3g}, "
                    f"{MAX_EPS:g}] for N = {self.n_segments} (ds = {self.ds:g}), got "
                    f"{self.eps!r}"
                )
        check_range("base height", self.base_height, 0.0, 1.0, low_open=False)
        if self.stokeslets not in STOKESLET_PLACEMENTS:
            raise ParameterError(f"stokeslets must be one of {', '.join(STOKESLET_PLACEMENTS)}"
                                 f", got {self.stokeslets!r}")
        if self.switch_arclength is not None:
            check_range("switch arclength", self.switch_arclength, 0.0, 1.0, high_open=False)
            if self.stokeslets != "nodes":
                raise ParameterError("switch arclength works with stokeslets = nodes only")
        if self.tension not in TENSION_MODELS:
            raise ParameterError(f"tension must be one of {', '.join(TENSION_MODELS)}, got "
                                 f"{self.tension!r}")
        if self.tension == "constraint" and self.stokeslets != "nodes":
            raise ParameterError("tension = constraint works with stokeslets = nodes only")
        if self.wall_mobility not in WALL_MOBILITIES:
            raise ParameterError(f"wall mobility must be one of {', '.join(WALL_MOBILITIES)}"
                                 f", got {self.wall_mobility!r}")
        check_range("motor length", self.motor_length, 0.0, 1.0, low_open=False)
        if self.hydrodynamics not in HYDRODYNAMICS:
            raise ParameterError(f"hydrodynamics must be one of {', '.join(HYDRODYNAMICS)}, "
                                 f"got {self.hydrodynamics!r}")
        check_range("a (filament radius)", self.radius, 0.0, MAX_RADIUS, high_open=False)
        if self.radius != PAPER_RADIUS and self.hydrodynamics not in HYDRODYNAMIC_MODELS:
            # a value that changes nothing is refused, not ignored (stokeslets' thickness is eps)
            raise ParameterError(f"a (filament radius) is read by {', '.join(HYDRODYNAMIC_MODELS)}"
                                 f" only; hydrodynamics = {self.hydrodynamics} uses eps, got "
                                 f"a = {self.radius!r}")
        check_int("threads", self.threads, 1, numba.config.NUMBA_NUM_THREADS)
        if self.dimensions not in (None, 2, 3):
            raise ParameterError(f"dimensions must be 2, 3 or unset (as the scene needs), got "
                                 f"{self.dimensions!r}")
        if self.dimensions == 2 and self.needs_3d:
            raise ParameterError("dimensions = 2, but this scene needs 3D: a base stands off "
                                 "the x axis, a filament leans out of the x-z plane or has "
                                 "another drive axis than e2")
        if self.dim == 3:
            THREE_D_MODELS[self.hydrodynamics].check(self)
        elif self.hydrodynamics in HYDRODYNAMIC_MODELS:
            HYDRODYNAMIC_MODELS[self.hydrodynamics].check(self)
        if self.motor_length > 0 and self.tension != "constraint":
            raise ParameterError("motor length > 0 works with tension = constraint only")
        if self.wall_mobility == "damped" and self.tension != "constraint":
            raise ParameterError("wall mobility = damped works with tension = constraint only")
        for i, f in enumerate(self.filaments):
            if f.segment_angles is not None and len(f.segment_angles) != self.n_segments:
                raise ParameterError(f"filament {i + 1} segment angles must be N = "
                                     f"{self.n_segments} values, got {len(f.segment_angles)}")
        if not self.filaments:
            raise ParameterError("a scene needs at least one filament")
        # the one check of the number of filaments, whatever built the scene (--filaments,
        # a scene file's [[filament]] tables, the API): the message of --filaments
        check_int("filaments", self.n_filaments, 1, MAX_FILAMENTS)
        if self.threads > 1 and not self.needs_coupling:
            raise ParameterError(f"threads = {self.threads} changes nothing here: the threaded "
                                 "product is between coupled filaments, and this scene has none")
        for i, f in enumerate(self.filaments):
            f.validate(f"filament {i + 1}" if self.n_filaments > 1 else "filament")
        check_base_separation(self.filaments)
        return self

    def planar_fields(self) -> dict[str, Any]:
        """The fields of :class:`~.system.PlanarSystem` for this scene (the literal model's;
        a model changes what it reads differently)."""
        fs = self.filaments
        return dict(
            n_filaments=len(fs),
            n_segments=int(self.n_segments),
            base=np.array([[f.base_x, self.base_height] for f in fs], dtype=float),
            base_moment=np.array([f.base_moment for f in fs], dtype=float),
            theta_left=np.array([f.theta_left for f in fs], dtype=float),
            theta_right=np.array([f.theta_right for f in fs], dtype=float),
            stiffness=float(self.stiffness),
            ds=self.ds,
            eps=self.regularization,
            wall=bool(self.wall),
            coupled=self.needs_coupling,
            kernel=pair_kernel(bool(self.wall)),
            # one filament: its nodes are one group, all of whose pairs interact
            coupling=pair_coupling(self.needs_coupling or len(fs) == 1,
                                   self.threads if self.needs_coupling else 1),
        )

    def system(self) -> Any:
        """The compiled-system parameters for this scene (validated): a
        :class:`~.system.PlanarSystem` or one of its variants, or the system of the
        hydrodynamic model (:data:`HYDRODYNAMIC_MODELS`)."""
        self.validate()
        if self.dim == 3:
            return THREE_D_MODELS[self.hydrodynamics].build_system(self)
        if self.hydrodynamics in HYDRODYNAMIC_MODELS:
            return HYDRODYNAMIC_MODELS[self.hydrodynamics].build_system(self)
        kind, extra = PlanarSystem, {}
        stiffness = float(self.stiffness)
        if self.stokeslets == "midpoints":
            from .midpoint import MidpointPlanarSystem as kind
        switch_position = 1.0  # the chord to node 1 is the first segment: the literal switch
        if self.switch_arclength is not None:
            from .chord_switch import ChordSwitchSystem as kind

            switch_position = float(self.switch_arclength) / self.ds
            extra["switch_position"] = switch_position
        if self.tension == "constraint":
            from .constrained import RELAXATION_TIME
            from .constrained import ConstrainedPlanarSystem as kind

            stiffness = 0.0  # the forces f_e have no penalty part; tensions hold the lengths
            extra = {"switch_position": switch_position, "relaxation_time": RELAXATION_TIME,
                     "wall_damping": self.wall_mobility == "damped",
                     "motor_length": float(self.motor_length)}
        return kind(**{**self.planar_fields(), "stiffness": stiffness}, **extra)

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(y0, alpha0): nodes on an arc (straight by default) leaving the base at its tilt
        (in 3D: :func:`.filament3d.start_nodes`, y0 of dim * F * N entries)."""
        self.validate()
        if self.dim == 3:
            return filament3d.start_nodes(self)
        n, ds = self.n_segments, self.ds
        y = np.empty((self.n_filaments, n, 2))
        alpha = np.empty(self.n_filaments)
        for k, f in enumerate(self.filaments):
            tilt, a = f.initial_tilt_alpha()
            angles = tilt + f.curvature * ds * np.arange(n)  # angle of segment j
            if f.segment_angles is not None:
                angles = np.asarray(f.segment_angles, dtype=float)
            y[k, :, 0] = f.base_x + ds * np.cumsum(np.sin(angles))
            y[k, :, 1] = self.base_height + ds * np.cumsum(np.cos(angles))
            alpha[k] = a
        return y.ravel(), alpha

    def describe_start_beyond_target(self, k: int, alpha: float) -> str:
        """The error for a start whose filament k is already past its switch target."""
        return (f"filament {k + 1} starts beyond its switch target (base angle past theta_"
                f"{'right' if alpha > 0 else 'left'} for alpha={alpha:+.0f})")

    def with_filaments(self, **changes: Any) -> Scene:
        """A copy with every filament changed, e.g. ``scene.with_filaments(base_moment=2)``."""
        return replace(self, filaments=tuple(replace(f, **changes) for f in self.filaments))


def single_scene(base_moment: float = 1.0, **options: Any) -> Scene:
    """One filament at x = 0, straight and normal to the wall, alpha = +1."""
    fil = {k: options.pop(k) for k in list(options) if k in Filament.__dataclass_fields__}
    return Scene(filaments=(Filament(base_moment=base_moment, **fil),), **options)


def pair_scene(
    separation: float = 0.7, phase_difference: float = 0.49, base_moment: float = 1.0,
    psi: float = 0.0, **options: Any,
) -> Scene:
    """The paper's pair (docs/model.md §6): filament 1 at the origin straight with alpha =
    +1, filament 2 at distance d placed so that phi_2(0) - phi_1(0) = dphi(0). Its base is
    at (d cos psi, d sin psi): psi = 0 (the paper's pair along x, planar) to pi / 2 (side
    by side across the beat plane; any psi != 0 is a 3D scene), in [-pi, pi]."""
    psi = PAIR_ANGLE.check("psi", psi)
    pair = row_scene(2, separation, phase_difference, base_moment, **options)
    if psi == 0.0:
        return pair
    x, y = _on_lattice(separation * math.cos(psi)), _on_lattice(separation * math.sin(psi))
    second = replace(pair.filaments[1], base_x=x, base_y=y)
    return replace(pair, filaments=(pair.filaments[0], second))


def _on_lattice(v: float) -> float:
    """v with the round-off of cos(pi/2) d or sin(pi) d (~1e-17 d) set to 0, so that a base
    meant to stand on an axis does (the carpet observables then see the lattice exactly)."""
    return 0.0 if abs(v) < 1e-12 else float(v)


def row_scene(
    n_filaments: int, separation: float = 0.7, phase_difference: float = 0.0,
    base_moment: float = 1.0, phases: Sequence[float] | None = None, axis: str = "x",
    **options: Any,
) -> Scene:
    """A row of n filaments along x (``axis`` "x") or y ("y": across the beat plane, a 3D
    scene), all beating in the x-z plane: filament k (0-based) at k d along the axis,
    filament 1 straight at the mean angle with alpha = +1 (phase 0.25), and phi_k(0) =
    0.25 + k dphi0 (mod 1), or 0.25 + phases[k] when ``phases`` (n,) are given (random
    starts). Two filaments along x are the paper's pair."""
    n = int(check_int("filaments", n_filaments, 1, MAX_FILAMENTS))
    if axis not in ROW_AXES:
        raise ParameterError(f"row axis must be one of {', '.join(ROW_AXES)}, got {axis!r}")
    if n > 1:  # the bounds of --d and --dphi0 (model/parameters.py)
        SEPARATION.check("d", separation)
        if phases is None:
            PHASE_DIFFERENCE.check("dphi0", phase_difference)
    offsets = (np.arange(n) * float(phase_difference) if phases is None
               else np.asarray(phases, dtype=float))
    if offsets.shape != (n,):
        raise ParameterError(f"phases must have {n} entries, one per filament, got "
                             f"{offsets.size}")
    positions = np.zeros((n, 2))
    positions[:, ROW_AXES.index(axis)] = np.arange(n) * float(separation)
    return _lattice_scene(positions, offsets, base_moment, options)


def _lattice_scene(positions: np.ndarray, offsets: np.ndarray, base_moment: float,
                   options: dict[str, Any]) -> Scene:
    """Filaments at ``positions`` (F, 2) with phases 0.25 + offsets (F,) (mod 1), filament 1
    at phase 0.25; ``options`` are Scene fields and Filament fields of every filament."""
    fil = {k: options.pop(k) for k in list(options) if k in Filament.__dataclass_fields__}
    phi1 = 0.25
    first = Filament(base_x=0.0, base_moment=base_moment, **fil)
    fils = [replace(first, phase=phi1)]
    fils += [replace(first, base_x=float(positions[k, 0]), base_y=float(positions[k, 1]),
                     phase=float((phi1 + float(offsets[k])) % 1.0))
             for k in range(1, len(positions))]
    return Scene(filaments=tuple(fils), **options)


def carpet_scene(
    nx: int, ny: int, separation: float = 0.7, lattice: str = "square",
    phase_difference: float = 0.0, base_moment: float = 1.0, **options: Any,
) -> Scene:
    """A carpet of nx x ny filaments (a 3D scene), all beating in the x-z plane, on a square
    lattice (filament i + j nx, 0-based, at (i d, j d)) or a hexagonal one (at ((i + (j mod
    2) / 2) d, j d sqrt(3) / 2): every neighbour d apart). nx, ny >= 2 and nx ny <=
    MAX_FILAMENTS; the filaments of column i start at phi(0) = 0.25 + i dphi0 (mod 1)
    (dphi0 = 0: all in phase), filament 1 straight with alpha = +1."""
    cols = int(check_int("carpet NX", nx, 2, MAX_FILAMENTS // 2))
    rows = int(check_int("carpet NY", ny, 2, MAX_FILAMENTS // 2))
    check_int("filaments", cols * rows, 1, MAX_FILAMENTS)
    if lattice not in LATTICES:
        raise ParameterError(f"lattice must be one of {', '.join(LATTICES)}, got "
                             f"{lattice!r}")
    d = SEPARATION.check("d", separation)
    dphi = PHASE_DIFFERENCE.check("dphi0", phase_difference)
    i, j = (a.ravel() for a in np.meshgrid(np.arange(cols), np.arange(rows), indexing="xy"))
    if lattice == "square":
        positions = np.stack([i * d, j * d], axis=1)
    else:
        positions = np.stack([(i + 0.5 * (j % 2)) * d, j * d * math.sqrt(3.0) / 2.0], axis=1)
    return _lattice_scene(positions.astype(float), i * dphi, base_moment, options)


def scene_label(scene: Scene) -> str:
    """The parameters of a scene in one line: filaments, M_b, d, N, K, eps (or the slender
    model and its radius), wall."""
    fils = scene.filaments
    mbs = sorted({f.base_moment for f in fils})
    parts = [f"{len(fils)} filament{'s' if len(fils) > 1 else ''}",
             "M_b = " + "/".join(f"{m:g}" for m in mbs)]
    if len(fils) > 1 and all(f.base_y == 0.0 for f in fils):
        parts.append("d = " + "/".join(f"{b.base_x - a.base_x:g}"
                                       for a, b in zip(fils, fils[1:], strict=False)))
    elif len(fils) > 1:  # bases off the x axis: the closest two on the wall
        xy = base_positions(fils)
        gaps = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
        parts.append(f"nearest bases {gaps[np.triu_indices(len(fils), 1)].min():g} apart")
    parts += [f"N = {scene.n_segments}", f"K = {scene.stiffness:g}"]
    if scene.hydrodynamics in HYDRODYNAMIC_MODELS:
        parts.append(f"{scene.hydrodynamics}, a = {scene.radius:g}")
    else:
        parts.append(f"eps = {scene.regularization:.4g}"
                     + (" (= ds)" if math.isclose(scene.regularization, scene.ds) else ""))
    if not scene.wall:
        parts.append("no wall")
    return ", ".join(parts)


def scene_to_json(scene: Scene) -> str:
    """Canonical JSON of a Scene (sorted keys, floats at 12 significant digits): how the
    ``scene`` run kind keys a scene, and what :func:`scene_from_json` reads back. Under the
    default hydrodynamics (stokeslets, which does not read the radius) the two fields of
    docs/model.md §9 are left out, so that the keys of stores written before them hold."""
    data = asdict(scene)
    data.pop("threads")  # how the product runs, not what it computes
    # the fields of docs/model.md §10 are left out at their defaults (the planar scenes'
    # keys of stores written before them hold)
    if data.get("dimensions") is None:
        data.pop("dimensions")
    for f in data["filaments"]:
        if f.get("lean") == 0.0:
            f.pop("lean")
        if f.get("base_y") == 0.0:
            f.pop("base_y")
        if tuple(f.get("drive_axis", PLANAR_DRIVE_AXIS)) == PLANAR_DRIVE_AXIS:
            f.pop("drive_axis", None)
    if data.get("hydrodynamics") == "stokeslets":
        data.pop("hydrodynamics")
        data.pop("radius")

    def canon(value):
        if isinstance(value, float):
            return canonical_float(value)
        if isinstance(value, dict):
            return {k: canon(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [canon(v) for v in value]
        return value

    return json.dumps(canon(data), sort_keys=True, separators=(",", ":"))


#: what summary.json records about a scene beyond its fields (derived, not input)
RECORDED_ONLY = ("preset_parameters", "eps_used", "ds")


def scene_from_json(text: str, where: str = "--scene-json") -> Scene:
    """The Scene of :func:`scene_to_json`, or of the ``scene`` that summary.json records
    (its derived entries :data:`RECORDED_ONLY` are left out). One-line ParameterError naming
    ``where`` for text that is not such a JSON object (the scene's own checks are
    :meth:`Scene.validate`'s)."""

    def bad(why: str) -> ParameterError:
        return ParameterError(f"{where}: not a scene's JSON ({why}); give the JSON that "
                              f"scene_to_json or summary.json's \"scene\" holds")

    try:
        data = json.loads(text)
    except (TypeError, json.JSONDecodeError) as exc:
        raise bad(str(exc)) from None
    if not isinstance(data, dict) or not isinstance(data.get("filaments"), list):
        raise bad("an object with a filaments list is needed")
    data = {k: v for k, v in data.items() if k not in RECORDED_ONLY}
    unknown = sorted(set(data) - set(Scene.__dataclass_fields__))
    if unknown:
        raise bad(f"unknown scene field(s) {', '.join(unknown)}")
    filaments = []
    for i, f in enumerate(data.pop("filaments")):
        if not isinstance(f, dict) or set(f) - set(Filament.__dataclass_fields__):
            raise bad(f"filament {i + 1} is not an object of Filament fields")
        if f.get("segment_angles") is not None:
            f = {**f, "segment_angles": tuple(f["segment_angles"])}
        if isinstance(f.get("drive_axis"), list):
            f = {**f, "drive_axis": tuple(f["drive_axis"])}
        filaments.append(Filament(**f))
    return Scene(filaments=tuple(filaments), **data)


#: run options of a summary.json that a scene read from it brings along (``--scene``)
SUMMARY_RUN_KEYS = ("T", "Tstar", "integrator", "rtol", "atol", "events")


def load_json_scene(path: Path, preset: str | None) -> tuple[Scene, dict[str, Any]]:
    """A scene from JSON: a summary.json of ``stokesfil run`` (its ``scene``, and the run
    options :data:`SUMMARY_RUN_KEYS` it recorded) or a scene's own JSON
    (:func:`scene_to_json`). The preset is part of such a scene already."""
    if preset is not None:
        raise ParameterError(f"--preset does not apply to the JSON scene {path}: its preset "
                             "is applied in its fields already")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParameterError(f"scene file {path} is not readable JSON ({exc})") from None
    if isinstance(data, dict) and isinstance(data.get("scene"), dict):  # a summary.json
        run = {k: data[k] for k in SUMMARY_RUN_KEYS if data.get(k) is not None}
        return scene_from_json(json.dumps(data["scene"]), str(path)).validate(), run
    return scene_from_json(json.dumps(data), str(path)).validate(), {}


#: the tables of a scene file, and the keys and value types each takes (float: any number)
SCENE_KEYS: dict[str, type] = {"N": int, "K": float, "eps": float, "wall": bool,
                               "coupled": bool, "base_height": float, "preset": str,
                               "hydrodynamics": str, "a": float, "threads": int,
                               "dimensions": int}
FILAMENT_KEYS: dict[str, type] = {"x": float, "y": float, "Mb": float, "theta": float,
                                  "theta_left": float, "theta_right": float, "tilt": float,
                                  "alpha": int, "phase": float, "curvature": float,
                                  "lean": float}
RUN_KEYS: dict[str, type] = {"T": float, "Tstar": float, "integrator": str, "dt": float,
                             "rtol": float, "atol": float, "events": str, "sample_dt": float,
                             "max_strain": float}
SCENE_FILE_TABLES = ("[scene]", "[[filament]]", "[run]")
_TYPE_WORDS = {int: "an integer", float: "a number", bool: "true or false (a TOML boolean)",
               str: "a string"}


def _is_a(value: Any, kind: type) -> bool:
    """TOML value of the kind (bool is not a number here, though Python's bool is an int)."""
    if kind is bool or isinstance(value, bool):
        return kind is bool and isinstance(value, bool)
    if kind is float:
        return isinstance(value, int | float)
    return isinstance(value, kind)


def checked_table(table: Any, where: str, schema: dict[str, type]) -> dict[str, Any]:
    """The table, after checking that it is one and that every key is known and typed right
    (ParameterError naming the key and listing the allowed ones otherwise)."""
    if not isinstance(table, dict):
        raise ParameterError(f"{where} must be a table, got {table!r}")
    for key, value in table.items():
        if key not in schema:
            raise ParameterError(
                f"unknown key {key!r} in {where}; allowed: {', '.join(schema)}"
            )
        if not _is_a(value, schema[key]):
            raise ParameterError(
                f"{where} {key} must be {_TYPE_WORDS[schema[key]]}, got {value!r}"
            )
    return table


#: directory of the shipped scene files (``--scene NAME`` without a file of that name)
SHIPPED_SCENE_DIR = Path(__file__).resolve().parent.parent / "scenes"


def shipped_scene_names() -> list[str]:
    """Names of the shipped scene files (``single``, ``pair-Mb2``, ...), sorted."""
    return sorted(p.stem for p in SHIPPED_SCENE_DIR.glob("*.toml"))


def resolve_scene_path(path: str | Path) -> Path:
    """``path`` if it names an existing file (or anything but a bare shipped name), else the
    shipped scene of that name (``pair-Mb3`` or ``pair-Mb3.toml``)."""
    path = Path(path)
    if path.exists() or path.parent != Path("."):
        return path
    shipped = SHIPPED_SCENE_DIR / (path.name if path.suffix == ".toml" else path.name + ".toml")
    return shipped if shipped.is_file() else path


def read_scene_data(path: str | Path) -> dict[str, Any]:
    """The checked tables of a TOML scene file: {"scene": {...}, "filament": [{...}, ...],
    "run": {...}} (ParameterError for an unreadable file, bad TOML, an unknown table or key,
    or a value of the wrong type). A bare name without such a file is looked up among the
    shipped scenes (:func:`resolve_scene_path`)."""
    path = resolve_scene_path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ParameterError(f"scene file not found: {path} (nor a shipped scene: "
                             f"{', '.join(shipped_scene_names())})") from None
    except IsADirectoryError:
        raise ParameterError(f"scene file {path} is a directory, not a TOML file") from None
    except UnicodeDecodeError as exc:
        raise ParameterError(
            f"scene file {path} is not UTF-8 text (byte {exc.start}): TOML files are UTF-8"
        ) from None
    except OSError as exc:
        raise ParameterError(f"cannot read scene file {path}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"scene file {path} is not valid TOML: {exc}") from None
    allowed = {"scene", "filament", "run"}
    for key in data:
        if key not in allowed:
            raise ParameterError(
                f"unknown table or key {key!r} in scene file {path}; allowed: "
                f"{', '.join(SCENE_FILE_TABLES)}"
            )
    scene = checked_table(data.get("scene", {}), "[scene]", SCENE_KEYS)
    run = checked_table(data.get("run", {}), "[run]", RUN_KEYS)
    if "filament" not in data:
        raise ParameterError(
            f"scene file {path} has no [[filament]] table: give one per filament (an empty "
            f"[[filament]] is one filament at x = 0 with the defaults)"
        )
    filaments = data["filament"]
    if not isinstance(filaments, list):
        raise ParameterError(
            f"filaments in {path} are [[filament]] tables (double brackets, one per "
            f"filament), got a single [filament] table"
        )
    checked = [checked_table(fd, f"[[filament]] {i + 1}", FILAMENT_KEYS)
               for i, fd in enumerate(filaments)]
    for i, fd in enumerate(checked):
        both = [k for k in ("tilt", "alpha") if k in fd]
        if "phase" in fd and both:
            raise ParameterError(
                f"[[filament]] {i + 1} of {path} gives phase and {' and '.join(both)}: the "
                f"phase sets the initial base angle and alpha; give one or the other"
            )
        if "theta" in fd and ("theta_left" in fd or "theta_right" in fd):
            raise ParameterError(
                f"[[filament]] {i + 1} of {path} gives theta and theta_left/theta_right: "
                f"theta is the symmetric half-width; give one or the other"
            )
    return {"scene": scene, "filament": checked, "run": run}


def load_scene_file(
    path: str | Path, preset: str | None = None
) -> tuple[Scene, dict[str, Any]]:
    """Read a TOML scene file: a [scene] table, [[filament]] tables and an optional [run].

    Keys and types: :data:`SCENE_KEYS`, :data:`FILAMENT_KEYS`, :data:`RUN_KEYS` (the run
    options of ``stokesfil run``). The preset (``preset`` argument, else the [scene] key,
    else literal) sets defaults that the file's own keys override. A ``.json`` file is a
    summary.json or a scene's JSON (:func:`load_json_scene`), so what a run records is
    accepted back. Returns (scene, run options).
    """
    if Path(path).suffix == ".json":
        return load_json_scene(Path(path), preset)
    data = read_scene_data(path)
    reading = presets.get(preset or data["scene"].get("preset", presets.DEFAULT_PRESET))
    sc = {**reading.scene_overrides(data["scene"].get("N", 20)), **data["scene"]}
    sc["preset"] = reading.name
    hydrodynamics = sc.get("hydrodynamics", "stokeslets")
    if data["scene"].get("wall") is True and not has_wall(hydrodynamics):
        raise ParameterError(f"[scene] wall = true in {path}: hydrodynamics = {hydrodynamics} "
                             f"has no wall; give wall = false or leave wall out")
    filaments = []
    for fd in data["filament"]:
        theta = fd.get("theta", PAPER_THETA)
        filaments.append(Filament(
            base_x=fd.get("x", 0.0), base_y=fd.get("y", 0.0), base_moment=fd.get("Mb", 1.0),
            theta_left=fd.get("theta_left", -theta), theta_right=fd.get("theta_right", theta),
            tilt=fd.get("tilt", 0.0), alpha=fd.get("alpha", 1), phase=fd.get("phase"),
            curvature=fd.get("curvature", 0.0), lean=fd.get("lean", 0.0),
        ))
    scene = Scene(
        filaments=tuple(filaments), n_segments=sc.get("N", 20),
        stiffness=sc.get("K", sc.get("stiffness", 5000.0)),
        eps=sc.get("eps"), wall=sc.get("wall", True), coupled=sc.get("coupled", True),
        base_height=sc.get("base_height", 0.0), preset=sc["preset"],
        stokeslets=sc.get("stokeslets", "nodes"), switch_arclength=sc.get("switch_arclength"),
        tension=sc.get("tension", "penalty"), wall_mobility=sc.get("wall_mobility", "images"),
        motor_length=sc.get("motor_length", 0.0),
        hydrodynamics=sc.get("hydrodynamics", "stokeslets"), radius=sc.get("a", PAPER_RADIUS),
        threads=sc.get("threads", 1), dimensions=sc.get("dimensions"),
    )
    return scene.validate(), {**reading.run, **data["run"]}
