"""``integrate()``: the one entry point. Looks the method up once and hands it, with the
resolved settings, to the native driver or to the peer libraries."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import ParameterError, check_int, check_range
from . import registry
from .result import DEFAULTS, RunResult, check_scene, default_method, resolve_settings


def integrate(
    scene: Any,
    method: Any = None,
    t_end: float = DEFAULTS["T"],
    *,
    dt: float | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    events: str = DEFAULTS["events"],
    sample_dt: float = DEFAULTS["sample_dt"],
    y0: np.ndarray | None = None,
    alpha0: np.ndarray | None = None,
    max_steps: int = DEFAULTS["max_steps"],
    progress: bool = False,
    stop_after_events: int | None = None,
    adaptive: bool | None = None,
    max_strain: float = DEFAULTS["max_strain"],
    on_start: Callable[[], None] | None = None,
    on_running: Callable[[], None] | None = None,
) -> RunResult:
    """Integrate a scene from t = 0 to t_end (units of T = l^4 mu / B).

    scene : a :class:`~stokesfil.model.scene.Scene` (or any scene whose ``system()`` is a
        registered problem, e.g. an oscillator scene)
    method : a registered integrator name (``stokesfil integrators``), or a method object
        such as a variant ``BDF(jacobian="dense")`` (what the registry holds: a native
        method or a peer); None: the default for the scene's size
        (:func:`~stokesfil.integrators.result.default_method`), with its default rtol unless
        rtol is given
    dt : step (fixed-step methods) or first step (adaptive); default the method's own
    rtol, atol : tolerances of adaptive methods (atol defaults to rtol; positions are O(l));
        refused for a run without step-size control, where they would do nothing
    events : "located" (the crossing found inside the step) or "step-end" (the paper's)
    sample_dt : the stored trajectory holds the state at t = 0, at every multiple
        k sample_dt <= t_end (inside a step from the method's interpolant), at every
        switch event and at t_end (:class:`~.result.RunResult`)
    y0, alpha0 : start state (n,) and switch states (F,) instead of the scene's own
    max_steps : stop with an error after this many steps (native methods and peers alike;
        a fixed-step run that needs more is refused at the start)
    stop_after_events : stop right after this many switch events (used by studies)
    adaptive : False runs an adaptive native method at the constant step dt (the step-size
        controller is separate from the method, as in diffrax); None uses the method's own
    max_strain : a step whose segment strain exceeds this is inadmissible (rejected by
        adaptive methods, an IntegrationError otherwise)
    on_start : called once every check has passed, right before the first step (the CLI
        marks its output directory then, so refused input touches nothing)
    on_running : called once the run is under way: for a native method after its first
        compiled chunk, when the compiled code is loaded and the loop runs without the GIL
        (the CLI imports matplotlib then, on the other core); for a peer after on_start
    """
    check_arguments(scene, method, progress=progress, adaptive=adaptive,
                    stop_after_events=stop_after_events, on_start=on_start,
                    on_running=on_running)
    if method is None:
        method, default_rtol = default_method(getattr(scene, "n_filaments", 1))
        if rtol is None:
            rtol = default_rtol
    method_obj = registry.get(method) if isinstance(method, str) else method
    info = method_obj.info
    settings = resolve_settings(info, t_end, dt, rtol, atol, events, sample_dt,
                                adaptive if info.kind in ("native", "plugin") else None)
    settings["max_strain"] = check_range("max_strain", max_strain, 0.0)
    settings["max_steps"] = check_int("max_steps", max_steps, 1)
    if info.kind == "plugin":
        from .plugins import integrate_plugin

        if adaptive is not None and adaptive and not info.adaptive:
            raise ParameterError(f"{info.name} has no error estimate: it cannot adapt its "
                                 "step")
        settings["adaptive"] = info.adaptive if adaptive is None else bool(adaptive)
        return integrate_plugin(scene, method_obj, settings, y0=y0, alpha0=alpha0,
                                progress=progress, stop_after_events=stop_after_events,
                                on_start=on_start, on_running=on_running)
    if info.kind != "native":
        if adaptive is not None:
            raise ParameterError(
                f"adaptive applies to native methods only; {info.name} always adapts its step"
            )
        if info.name in registry.COMPILED_PEERS:
            from .cvode_compiled import integrate_cvode_compiled

            return integrate_cvode_compiled(
                scene, method_obj, settings, y0=y0, alpha0=alpha0, progress=progress,
                stop_after_events=stop_after_events, on_start=on_start, on_running=on_running)
        if info.name == registry.LSODA_COMPILED:
            from .lsoda_compiled import integrate_lsoda_compiled

            return integrate_lsoda_compiled(
                scene, method_obj, settings, y0=y0, alpha0=alpha0, progress=progress,
                stop_after_events=stop_after_events, on_start=on_start, on_running=on_running)
        from .peers import integrate_peer

        return integrate_peer(scene, method_obj, settings, y0=y0, alpha0=alpha0,
                              progress=progress, stop_after_events=stop_after_events,
                              on_start=on_start, on_running=on_running)
    if adaptive is not None and adaptive and not info.adaptive:
        raise ParameterError(f"{info.name} has no error estimate: it cannot adapt its step")
    if adaptive is not None and not adaptive and not info.constant_step:
        raise ParameterError(f"{info.name} chooses its step and order together: it has no "
                             f"constant-step mode (adaptive=False)")
    settings["adaptive"] = info.adaptive if adaptive is None else bool(adaptive)
    from .driver import integrate_native

    return integrate_native(scene, method_obj, settings, y0=y0, alpha0=alpha0,
                            progress=progress, stop_after_events=stop_after_events,
                            on_start=on_start, on_running=on_running)


def check_arguments(scene: Any, method: Any, **options: Any) -> None:
    """One-line ParameterError for arguments of :func:`integrate` of the wrong kind (the
    numbers are checked by :func:`~.result.resolve_settings`, the scene by its own
    ``validate``): a scene is an object with ``system()`` and ``initial_state()``, a method a
    registered name or a method object (``info``), the flags True or False, the callbacks
    callables."""
    check_scene(scene)
    if method is not None and not isinstance(method, str) and not hasattr(method, "info"):
        raise ParameterError(f"method must be a registered integrator name (stokesfil "
                             f"integrators) or a method object, got {method!r}")
    for name in ("progress", "adaptive"):
        value = options[name]
        if not (isinstance(value, bool) or (name == "adaptive" and value is None)):
            raise ParameterError(f"{name} must be True or False"
                                 f"{' or None' if name == 'adaptive' else ''}, got {value!r}")
    if options["stop_after_events"] is not None:
        check_int("stop_after_events", options["stop_after_events"], 1)
    for name in ("on_start", "on_running"):
        if options[name] is not None and not callable(options[name]):
            raise ParameterError(f"{name} must be a callable or None, got {options[name]!r}")
