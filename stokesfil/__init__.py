"""stokesfil: elastic microfilaments in Stokes flow above a no-slip wall.

The model is Guo, Fauci, Shelley & Kanso (J. Fluid Mech. 2018) as stated in docs/model.md:
filaments driven at the base by a moment that flips sign at target base angles, coupled by
regularized Stokeslets with the Ainley et al. (2008) wall image system in the sign-corrected
form of Smith (2009).

The public Python API (imported on first use, so ``import stokesfil`` compiles nothing)::

    import stokesfil as sf

    scene = sf.single_scene(1.0)               # one filament, M_b = 1, the paper's N, K, eps
    result = sf.integrate(scene, "ros34pw2", 5.0)
    omega = sf.observables.frequency(result, 0, t_from=2.0)   # left switches per unit time
    nodes = sf.observables.node_positions(result, 0)          # (samples, N + 1, 2): x, z

- :class:`Scene`, :class:`Filament`, :func:`single_scene`, :func:`pair_scene`,
  :func:`row_scene`: what to simulate (``stokesfil.model.scene``);
- :func:`integrate`: run a scene with a registered integrator, returning a
  :class:`RunResult` (``stokesfil.integrators``);
- :mod:`observables`: phase, frequency, Sperm number, waviness, synchronization order;
- :func:`ode`: the scene's problem for any solver (an :class:`OdeProblem`: ``rhs(t, y,
  alpha)``, ``jac``, ``switch``, the flip rule, ``y0``, ``alpha0``, the observables from
  switch times; ``stokesfil.integrators.ode``).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: public name -> (module, attribute or None for the module itself)
_PUBLIC = {
    "Scene": ("stokesfil.model.scene", "Scene"),
    "Filament": ("stokesfil.model.scene", "Filament"),
    "single_scene": ("stokesfil.model.scene", "single_scene"),
    "pair_scene": ("stokesfil.model.scene", "pair_scene"),
    "row_scene": ("stokesfil.model.scene", "row_scene"),
    "integrate": ("stokesfil.integrators.solve", "integrate"),
    "RunResult": ("stokesfil.integrators.result", "RunResult"),
    "observables": ("stokesfil.observables", None),
    "ode": ("stokesfil.integrators.ode", "ode"),
    "OdeProblem": ("stokesfil.integrators.ode", "OdeProblem"),
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name: str) -> Any:
    """Import a public name on first use (PEP 562)."""
    try:
        module, attribute = _PUBLIC[name]
    except KeyError:
        raise AttributeError(f"module 'stokesfil' has no attribute {name!r}") from None
    value = importlib.import_module(module)
    if attribute is not None:
        value = getattr(value, attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
