"""Named readings of the paper's under-specified choices (docs/model.md; Guo, Fauci, Shelley &
Kanso, J. Fluid Mech. 2018).

A preset is a reading of one sentence of the paper: it changes a few :class:`~.scene.Scene`
fields (some in units of the segment length ds, resolved with the scene's N), run options
(integrator, dt, switch policy) and, for ``limit-cycle-start``, the start state. Explicit
settings (command-line flags, keys of a scene file) override a preset; the preset overrides
the defaults. ``literal`` (docs/model.md as written: eps = a = ds, nodes as Stokeslets, base
node on the wall, K = 5000) is the default; reports/fidelity.md says why it stays so.

``stokesfil presets`` lists them; ``stokesfil run --preset NAME`` or ``preset = "NAME"`` in
the ``[scene]`` table of a scene file selects one, and summary.json records its name and
what it changed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..errors import ParameterError

#: the paper's N (docs/model.md section 1)
PAPER_N = 20
#: the paper's forward-Euler step (docs/model.md section 1)
PAPER_DT = 2e-5
#: the ``chord-switch`` preset: the paper's thickness and switch arclength at N = 20, fixed
CHORD_SWITCH_EPS = 0.05
CHORD_SWITCH_ARCLENGTH = 0.05
#: the ``convergent`` preset's scene: the paper's thickness fixed, the chord switch at the
#: same s*, tensions as constraints and the damped near-wall mobility (model/constrained.py)
CONVERGENT_SCENE = {"eps": CHORD_SWITCH_EPS, "switch_arclength": CHORD_SWITCH_ARCLENGTH,
                    "tension": "constraint", "wall_mobility": "damped"}


@dataclass(frozen=True)
class Preset:
    """One reading.

    name : the registry key; description : one line
    source : the sentence of the paper (or of docs/model.md) that it interprets
    changes : what it changes, in words
    scene : Scene fields set outright, e.g. {"stiffness": 3500.0}
    eps_per_ds, base_height_per_ds : eps and the base height in units of ds = 1/N (None:
        unchanged), resolved with the N of the scene they are applied to
    run : run options (keys of scene.RUN_KEYS: integrator, dt, events, ...)
    start : "limit-cycle" starts every filament after the first from the single filament's
        limit-cycle shape at its phase (see :func:`limit_cycle_start`); None: straight
    """

    name: str
    description: str
    source: str
    changes: str
    scene: dict[str, Any] = field(default_factory=dict)
    eps_per_ds: float | None = None
    base_height_per_ds: float | None = None
    run: dict[str, Any] = field(default_factory=dict)
    start: str | None = None

    def scene_overrides(self, n_segments: int) -> dict[str, Any]:
        """Scene keyword arguments of this preset for a scene of N = n_segments."""
        out = dict(self.scene)
        ds = 1.0 / n_segments
        if self.eps_per_ds is not None:
            out["eps"] = self.eps_per_ds * ds
        if self.base_height_per_ds is not None:
            out["base_height"] = self.base_height_per_ds * ds
        out["preset"] = self.name
        return out

    def record(self) -> dict[str, Any]:
        """What summary.json stores about the preset."""
        return {"name": self.name, "description": self.description, "changes": self.changes,
                "scene": dict(self.scene), "eps_per_ds": self.eps_per_ds,
                "base_height_per_ds": self.base_height_per_ds, "run": dict(self.run),
                "start": self.start}


_PRESET_LIST = (
    Preset(
        name="literal",
        description="docs/model.md as written: Stokeslets at the nodes, eps = a = ds, base "
                    "node on the wall, K = 5000 (the default)",
        source="docs/model.md §1-4: regularization eps = a = ds; the nodes r_0..r_N are the "
               "sphere centres and carry the Stokeslets, r_0 fixed at the base on the wall",
        changes="nothing",
    ),
    Preset(
        name="midpoint-stokeslets",
        description="each node force f_n applied at the midpoint of segment n (between "
                    "r_{n-1} and r_n); node n moves with the fluid velocity there",
        source="the paper's spheres are \"placed at the center r_n of each segment\" (Guo et "
               "al. 2018, numerical method)",
        changes="the mobility is evaluated at the segment midpoints c_n = (r_{n-1} + r_n)/2 "
                "instead of the nodes: dr_n/dt = sum_m S(c_n, c_m) f_m (forces unchanged; "
                "the mobility stays symmetric, so the force-velocity pairing of the literal "
                "model is kept, shifted half a segment towards the base)",
        scene={"stokeslets": "midpoints"},
    ),
    Preset(
        name="spheres",
        description="eps = a/2 (the sphere radius) and the base sphere centred at z = a/2",
        source="docs/model.md §1: segment length = sphere diameter, ds = a, and eps = a; here "
               "the regularization is read as the sphere radius and the base sphere as "
               "resting on the wall",
        changes="eps = ds/2 and the base node at height ds/2",
        eps_per_ds=0.5, base_height_per_ds=0.5,
    ),
    Preset(
        name="limit-cycle-start",
        description="filament 2 starts from the single filament's limit-cycle shape at its "
                    "phase instead of straight",
        source="docs/model.md §6: filament 1 straight, filament 2 placed so that "
               "phi_2(0) - phi_1(0) = dphi(0); the shape of filament 2 at that phase is not "
               "stated",
        changes="every filament after the first starts with the segment angles of a single "
                "filament (same M_b, N, K, eps) on its late-time beat at the phase it is given",
        start="limit-cycle",
    ),
    Preset(
        name="chord-switch",
        description="eps = 0.05 l fixed and the switch read from the chord base -> "
                    "arclength 0.05 l (at N = 20: the literal model); a step towards a "
                    "discretization that converges in N, not one (see reports/fidelity.md)",
        source="docs/model.md §5: the switch reads theta_b, the angle of the first segment; "
               "§1: eps = a = ds = 0.05 at N = 20",
        changes="eps = 0.05 whatever N, and the switch angle is that of the chord from the "
                "base to the node at arclength s* = 0.05 (model/chord_switch.py): at fixed eps "
                "the first segment kinks away from the filament as N grows, which drives the "
                "literal model's omega drift for N <= 40; at eps/ds = 4 near the wall a "
                "second effect (indefinite mobility, strained base segments) remains",
        scene={"eps": CHORD_SWITCH_EPS, "switch_arclength": CHORD_SWITCH_ARCLENGTH},
    ),
    Preset(
        name="convergent",
        description="eps = 0.05 l fixed, chord switch at s* = 0.05 l, constraint tensions, "
                    "damped near-wall mobility (docs/model.md §8): runs at every N, but omega "
                    "still drifts at N = 80",
        source="docs/model.md §1: eps = a and K = 5000 \"(numerical)\"; §3: the tension "
               "penalty K e_n; §4: positive definiteness of the image system not "
               "guaranteed; §5: the switch reads the first segment",
        changes="eps = 0.05 whatever N; the switch reads the chord from the base to the "
                "point at arclength 0.05 (model/chord_switch.py); the segment lengths are "
                "held by constraint tensions instead of the K penalty (K unused; "
                "model/constrained.py); the image system is evaluated at lifted heights "
                "z + eps exp(-z/eps) with rows and columns scaled by 1 - exp(-z/eps), which "
                "keeps the mobility positive definite for nodes closer to the wall than eps "
                "(without it the tension solve breaks down at N = 80)",
        scene=dict(CONVERGENT_SCENE),
    ),
    Preset(
        name="euler-paper-step",
        description="the paper's forward Euler at dt = 2e-5 with step-end switching, made "
                    "stable by K = 3500 instead of 5000",
        source="docs/model.md §1: time step (forward Euler) dt = 2e-5, K = 5000, switch "
               "checked after each step (§5); under the literal reading that Euler step's "
               "spectral limit is 1.54e-5, so the stated integrator diverges",
        changes="integrator euler, dt = 2e-5, events step-end, K = 3500 (the tension "
                "penalty is numerical; its spectral limit scales as 1/K: 2.20e-5 at K = "
                "3500; the smallest eps/a that is stable, 1.2, moves the hydrodynamics "
                "instead)",
        scene={"stiffness": 3500.0},
        run={"integrator": "euler", "dt": PAPER_DT, "events": "step-end"},
    ),
)

PRESETS: dict[str, Preset] = {p.name: p for p in _PRESET_LIST}
DEFAULT_PRESET = "literal"


def get(name: str) -> Preset:
    """The preset called name (ParameterError listing the names otherwise)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ParameterError(
            f"preset must be one of {', '.join(PRESETS)}, got {name!r}") from None


def preset(name: str) -> dict[str, Any]:
    """Scene keyword arguments of a preset at the paper's N = 20."""
    return get(name).scene_overrides(PAPER_N)
