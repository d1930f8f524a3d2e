"""Command line: ``stokesfil run | integrators`` here, and the subcommands of
:data:`SUBCOMMAND_MODULES` (``verify``, ``stability``, ``bench``, ...).

Every bad parameter ends with a one-line message naming it and its allowed range, exit
code 2; a diverging run ends the same way with the time and step where it failed, and so
does a file that cannot be read or written (an OSError at this boundary).
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from . import __version__, signals
from .errors import ParameterError, StokesfilError, check_int, check_range
from .measured import format_measured, format_measured_values
from .model.parameters import (
    BASE_MOMENT,
    HALF_WIDTH,
    LATTICES,
    MAX_FILAMENTS,
    PAIR_ANGLE,
    PHASE_DIFFERENCE,
    ROW_AXES,
    SEPARATION,
)
from .output import remove_unused_directories

PAPER_THETA = 0.15 * math.pi
#: strain above which ``run`` warns (stable runs at the paper's parameters stay below 1 %)
STRAIN_WARNING = 0.02


def _method_defaults(field: str, kinds: tuple[bool, ...]) -> str:
    """'euler 1e-05, rk4 2e-05, ...': a default of every registered method (from the
    registry, so the help cannot drift from the code); kinds selects adaptive (True) and/or
    fixed-step (False) methods."""
    from .integrators.registry import METHODS

    by_value: dict[str, list[str]] = {}
    for name, m in METHODS.items():
        value = getattr(m.info, field)
        if m.info.adaptive in kinds and value is not None:
            by_value.setdefault(f"{value:g}", []).append(name)
    return "; ".join(f"{', '.join(names)} {v}" for v, names in by_value.items())


class HyphenKeepingHelpFormatter(argparse.HelpFormatter):
    """argparse's formatter, but a line never breaks inside a hyphenated name (the method
    names: "scipy-radau", not "scipy-" and "radau")."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        import textwrap

        return textwrap.wrap(self._whitespace_matcher.sub(" ", text).strip(), width,
                             break_on_hyphens=False)


def _add_run_parser(sub, help_text: str) -> None:
    from .integrators.result import DEFAULTS

    p = sub.add_parser(
        "run", help=help_text,
        formatter_class=HyphenKeepingHelpFormatter,
        description="Simulate filaments of Guo et al. (2018) above a no-slip wall; writes "
        "summary.json, trajectory.npz and beat.png to --out (and pair.png for a pair, row.png "
        "for a row, carpet.png for a carpet; summary.json last, with a status field). Flags "
        "override a --scene file. Units: lengths in the filament length l, time in T = l^4 "
        "mu / B (0.2 s at the paper's values), moments in B / l.")
    add_scene_arguments(p)
    add_integration_arguments(p)
    p.add_argument("--sample-dt", type=float, help="trajectory.npz holds the state at t = 0, "
                   "at every multiple k SAMPLE_DT <= T (inside a step from the method's "
                   "interpolant, docs/methods.md), at every switch event and at T; in T "
                   f"(default {DEFAULTS['sample_dt']:g})")
    p.add_argument("--out", default="stokesfil-run", help="output directory "
                   "(default ./stokesfil-run); the outputs of an earlier run there are "
                   "replaced")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="write trajectory.npz and "
                   "summary.json only (scripts and loops: the figures add 1 to 2 s)")
    p.set_defaults(handler=cmd_run)


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    """The flags that describe a scene (read by :func:`build_scene`); shared by ``run`` and
    the studies that take a scene."""
    from .model.scene import (
        HYDRODYNAMICS,
        MAX_EPS,
        MAX_RADIUS,
        MIN_EPS_PER_DS,
        MIN_SEPARATION,
        PAPER_RADIUS,
    )

    p.add_argument("--scene", metavar="FILE", help="TOML scene file ([scene], [[filament]], "
                   "[run] tables; see README)")
    p.add_argument("--filaments", type=int, metavar="N_F", help="filaments: 1 (default), 2 (the "
                   f"paper's pair) or a row of up to {MAX_FILAMENTS} along x (or --row-axis), "
                   "--d apart, each --dphi0 ahead of the one before")
    p.add_argument("--psi", type=float, help="angle of the pair's bond to the beat plane x-z "
                   f"in rad, in {PAIR_ANGLE.text()}: filament 2 at (d cos psi, d sin psi); 0 "
                   "along x (default), pi/2 side by side across the beat plane; needs "
                   "--filaments 2")
    p.add_argument("--row-axis", metavar="AXIS", help=f"{' or '.join(ROW_AXES)}: the axis the "
                   "row of --filaments stands along (default x, the beat direction; y: side "
                   "by side across the beat plane, a 3D scene)")
    p.add_argument("--carpet", metavar="NXxNY", help="a carpet of NX x NY filaments (NX, NY "
                   f">= 2, NX NY <= {MAX_FILAMENTS}; a 3D scene) on the --lattice, --d apart, "
                   "each column (along x) --dphi0 ahead of the one before; e.g. 4x4")
    p.add_argument("--lattice", metavar="KIND", help=f"{' or '.join(LATTICES)}: the lattice "
                   "of --carpet (default square; hex: rows d sqrt(3)/2 apart, every other "
                   "one shifted by d/2)")
    p.add_argument("--preset", metavar="NAME", help="a named reading of the paper (see "
                   "stokesfil presets; default literal); flags and scene-file keys override it")
    p.add_argument("--Mb", type=float, help="base moment magnitude M_b in B / l, "
                   f"in {BASE_MOMENT.text()} (default 1)")
    p.add_argument("--d", type=float, help=f"pair base separation in l, > {MIN_SEPARATION:g} "
                   "(default 0.7)")
    p.add_argument("--dphi0", type=float, help="pair initial phase difference phi_2 - phi_1 "
                   "in cycles, in [-1, 1] (default 0.49)")
    p.add_argument("--N", type=int, help="segments per filament, 2..2000 (default 20; "
                   "segment length ds = l / N)")
    p.add_argument("--K", type=float, help="tensile stiffness K in B / l^2 (default 5000)")
    p.add_argument("--eps", type=float, help=f"Stokeslet regularization in l, in "
                   f"[{MIN_EPS_PER_DS:g} ds, {MAX_EPS:g}] (default ds)")
    p.add_argument("--theta", type=float, help="symmetric switch half-width Theta in rad, "
                   "in (0, pi/2) (default 0.15 pi = 0.4712)")
    p.add_argument("--theta-left", type=float, help="signed left target theta_L in rad "
                   "(default -Theta)")
    p.add_argument("--theta-right", type=float, help="signed right target theta_R in rad "
                   "(default +Theta)")
    p.add_argument("--no-wall", action="store_true", help="free space instead of the wall")
    p.add_argument("--no-coupling", action="store_true", help="no hydrodynamic coupling "
                   "between filaments")
    p.add_argument("--hydrodynamics", metavar="MODEL", help=f"{', '.join(HYDRODYNAMICS)}: "
                   "stokeslets (docs/model.md §4, default), rft or sbt (slender-body models, "
                   "§9)")
    p.add_argument("--radius", "--a", dest="radius", type=float, help="filament radius a in "
                   f"l, in (0, {MAX_RADIUS:g}], read by rft and sbt (default {PAPER_RADIUS:g})")
    p.add_argument("--threads", type=int, help="threads of the mobility product between "
                   "coupled filaments, 1 .. the cores (default 1; the same result to round-off: "
                   "pays from rows of about 4 filaments: reports/rows/cost.md)")


def add_integration_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of a run's time integration (read by :func:`_merged_run_options`)."""
    from .integrators.registry import METHODS
    from .integrators.result import DEFAULTS, MAX_T

    p.add_argument("--T", type=float, help=f"end time in T = l^4 mu / B, in (0, {MAX_T:g}] "
                   f"(default {DEFAULTS['T']:g})")
    p.add_argument("--Tstar", type=float, help="start of the late window over which omega "
                   "and Q are measured, in T (default 0.75 T, 15 for T = 20)")
    p.add_argument("--integrator", metavar="NAME", help=f"one of {', '.join(METHODS)} "
                   "(default: the fastest at omega error <= 1e-3 for the scene size; see "
                   "stokesfil integrators)")
    p.add_argument("--dt", type=float, help="time step in T of fixed-step methods (default "
                   f"{_method_defaults('default_dt', (False,))}), first step of adaptive "
                   f"ones ({_method_defaults('default_dt', (True,))}; peers choose their own)")
    p.add_argument("--rtol", type=float, help="relative tolerance, adaptive methods only "
                   f"(default {_method_defaults('default_rtol', (True,))})")
    p.add_argument("--atol", type=float, help="absolute tolerance in l, adaptive methods "
                   "only (default: rtol)")
    p.add_argument("--events", choices=("located", "step-end"),
                   help="switch policy: located inside the step (default) or at the step end "
                   "(the paper's)")
    p.add_argument("--max-strain", type=float, help="segment strain at which a run counts as "
                   f"unstable and stops (default {DEFAULTS['max_strain']:g})")


def _merged_run_options(args: argparse.Namespace) -> dict[str, Any]:
    """Scene-file [run] values, overridden by flags given on the command line."""
    from .model import presets
    from .model.scene import RUN_KEYS

    opts: dict[str, Any] = {}
    if args.scene:
        from .model.scene import load_scene_file

        _, run = load_scene_file(args.scene, getattr(args, "preset", None))
        opts.update(run)
    else:
        opts.update(presets.get(getattr(args, "preset", None) or presets.DEFAULT_PRESET).run)
    for key in RUN_KEYS:
        val = getattr(args, key, None)
        if val is not None:
            opts[key] = val
    return opts


def build_scene(args: argparse.Namespace):
    """The scene described by --scene, --preset and the flags (in rising precedence)."""
    from .model import starts

    scene = _build_scene(args)
    return starts.prepare(scene).validate()


def _build_scene(args: argparse.Namespace):
    from .model import presets
    from .model.scene import (
        Filament,
        Scene,
        carpet_scene,
        load_scene_file,
        pair_scene,
        row_scene,
        single_scene,
    )

    preset_name = getattr(args, "preset", None)
    options: dict[str, Any] = {}
    if not args.scene:
        reading = presets.get(preset_name or presets.DEFAULT_PRESET)
        options.update(reading.scene_overrides(20 if args.N is None else args.N))
    if args.N is not None:
        options["n_segments"] = args.N
    if args.K is not None:
        options["stiffness"] = args.K
    if args.eps is not None:
        options["eps"] = args.eps
    if args.no_wall:
        options["wall"] = False
    if args.no_coupling:
        options["coupled"] = False
    for flag, field in (("hydrodynamics", "hydrodynamics"), ("radius", "radius"),
                        ("threads", "threads")):
        if getattr(args, flag, None) is not None:
            options[field] = getattr(args, flag)
    fil: dict[str, Any] = {}
    if args.theta is not None:
        theta = HALF_WIDTH.check("theta", args.theta)
        fil.update(theta_left=-theta, theta_right=theta)
    if args.theta_left is not None:
        fil["theta_left"] = args.theta_left
    if args.theta_right is not None:
        fil["theta_right"] = args.theta_right
    if args.Mb is not None:
        fil["base_moment"] = args.Mb
    geometry = [flag for flag, dest in GEOMETRY_FLAGS.items()
                if getattr(args, dest, None) is not None]
    if args.scene and geometry:
        raise ParameterError(f"{geometry[0]} places the bases of a built scene; the scene "
                             f"file {args.scene} places its own: give one or the other")
    if args.scene and (args.d is not None or args.dphi0 is not None):
        flag = "--d" if args.d is not None else "--dphi0"
        raise ParameterError(f"{flag} sets the bases or starts of a built pair or row; the "
                             f"scene file {args.scene} sets its filaments' own (x, y, phase "
                             f"in its [[filament]] tables): give one or the other")
    if args.scene:
        scene, _ = load_scene_file(args.scene, preset_name)
        from dataclasses import replace

        if fil:
            scene = scene.with_filaments(**fil)
        scene = replace(scene, **options)
        if args.filaments is not None and args.filaments != scene.n_filaments:
            raise ParameterError(
                f"--filaments {args.filaments} contradicts the scene file's "
                f"{scene.n_filaments} filament(s)"
            )
        _check_coupling_flag(args, scene.n_filaments)
        return scene.validate()
    carpet = getattr(args, "carpet", None)
    if carpet is not None:
        nx, ny = parse_carpet(carpet)
        others = [flag for flag in ("--filaments", "--psi", "--row-axis")
                  if getattr(args, GEOMETRY_FLAGS.get(flag, "filaments"), None) is not None]
        if others:
            raise ParameterError(f"--carpet {carpet} sets the filaments and their bases; "
                                 f"{others[0]} contradicts it: give one or the other")
        n_fil = check_int("filaments", nx * ny, 1, MAX_FILAMENTS)
    else:
        n_fil = 1 if args.filaments is None else int(
            check_int("filaments", args.filaments, 1, MAX_FILAMENTS))
    _check_coupling_flag(args, n_fil)
    if getattr(args, "lattice", None) is not None and carpet is None:
        raise ParameterError("--lattice needs --carpet NXxNY")
    if getattr(args, "psi", None) is not None and n_fil != 2:
        raise ParameterError(f"--psi needs --filaments 2 (a pair), got {n_fil} filament(s)")
    if getattr(args, "row_axis", None) is not None:
        if n_fil < 2:
            raise ParameterError("--row-axis needs --filaments 2 or more")
        if getattr(args, "psi", None) is not None:
            raise ParameterError("--row-axis and --psi both place the second filament: "
                                 "give one (--row-axis y is --psi pi/2)")
    if n_fil == 1:
        if args.d is not None or args.dphi0 is not None:
            raise ParameterError("--d and --dphi0 need --filaments 2 or more")
        scene = single_scene(**{**options, **fil})
    else:
        d = 0.7 if args.d is None else args.d
        SEPARATION.check("d", d)
        dphi = 0.49 if args.dphi0 is None else PHASE_DIFFERENCE.check("dphi0", args.dphi0)
        if carpet is not None:
            scene = carpet_scene(nx, ny, separation=d, lattice=args.lattice or "square",
                                 phase_difference=dphi, **{**options, **fil})
        elif getattr(args, "psi", None) is not None:
            scene = pair_scene(d, dphi, psi=args.psi, **{**options, **fil})
        else:
            scene = row_scene(n_fil, separation=d, phase_difference=dphi,
                              axis=args.row_axis or "x", **{**options, **fil})
    assert isinstance(scene, Scene) and isinstance(scene.filaments[0], Filament)
    return scene.validate()


#: the flags that place the bases of a built scene, and their argparse dests
GEOMETRY_FLAGS = {"--psi": "psi", "--row-axis": "row_axis", "--carpet": "carpet",
                  "--lattice": "lattice"}


def parse_carpet(text: str) -> tuple[int, int]:
    """(NX, NY) of ``--carpet NXxNY``: integers >= 2 with NX NY <= MAX_FILAMENTS (one-line
    ParameterError otherwise, the message of --filaments for too many)."""
    import re

    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    if not match:
        raise ParameterError(f"carpet must be NXxNY with integers NX, NY >= 2 (e.g. 4x4), got "
                             f"{text!r}")
    nx, ny = int(match.group(1)), int(match.group(2))
    if nx < 2 or ny < 2:
        raise ParameterError(f"carpet must be NXxNY with NX, NY >= 2 (a line of filaments is "
                             f"--filaments with --row-axis), got {text!r}")
    check_int("filaments", nx * ny, 1, MAX_FILAMENTS)
    return nx, ny


def _check_coupling_flag(args: argparse.Namespace, n_filaments: int) -> None:
    """--no-coupling changes nothing for one filament: refused, not ignored."""
    if args.no_coupling and n_filaments == 1:
        raise ParameterError("--no-coupling needs 2 or more filaments (one filament has no "
                             "coupling to switch off)")


#: the modules `stokesfil run` draws its figures with (matplotlib among their imports)
_FIGURE_MODULES = ("stokesfil.plotting", "stokesfil.plotting.pair", "stokesfil.plotting.row",
                   "stokesfil.plotting.carpet")


class _BackgroundImport:
    """Import ``modules`` in a daemon thread from :meth:`start` on, then call ``then()``
    there (work that warms what the outputs use); :meth:`join` waits for it. An import
    error surfaces when the caller imports the module itself; an error of ``then`` is
    left to the outputs, which do the same work again."""

    def __init__(self, modules: tuple[str, ...], then: Callable[[], Any] | None = None):
        self.modules = modules
        self.then = then
        self.thread: threading.Thread | None = None

    def start(self) -> None:
        if self.modules and self.thread is None:
            self.thread = threading.Thread(target=self._run, name="stokesfil-import",
                                           daemon=True)
            self.thread.start()

    def _run(self) -> None:
        for name in self.modules:
            try:
                importlib.import_module(name)
            except Exception:  # noqa: S110 - reported where the module is imported again
                return
        if self.then is not None:
            try:
                self.then()
            except Exception:  # noqa: S110 - the outputs do this work again and report it
                pass

    def join(self) -> None:
        if self.thread is not None:
            self.thread.join()


def _warm_figures(scene) -> None:
    """What the first figure of a process pays once (fonts, text layout caches, the RHS
    the beat figure's rates call): done while the loop runs, so the figure processes forked
    after it start warm."""
    from . import observables as obs
    from .plotting import warm_up

    warm_up()
    obs.load_rate_kernel(scene)


def _save_trajectory(path: Path, result) -> None:
    """trajectory.npz, not compressed: the samples' mantissas do not compress (a pair at
    T = 20: 12.8 MB raw, 11.9 MB deflated) and deflating them took 10-20 times the CPU of
    the write itself (reports/speed/waiting.md)."""
    from . import observables as obs

    with open(path, "wb") as fh:
        np.savez(
            fh, t=result.t, y=result.y, alpha=result.alpha, theta_b=obs.base_angles(result),
            phi=obs.phases(result), event_t=result.event_t,
            event_filament=result.event_filament, event_alpha=result.event_alpha,
        )


def cmd_run(args: argparse.Namespace) -> int:
    from . import observables as obs
    from .integrators import integrate
    from .integrators.registry import default_for
    from .integrators.result import DEFAULTS, MAX_T
    from .output import RunDirectory

    scene = build_scene(args)
    opts = _merged_run_options(args)
    t_end = check_range("T", opts.get("T", DEFAULTS["T"]), 0.0, MAX_T, high_open=False)
    t_star = check_range("Tstar", opts.get("Tstar", 0.75 * t_end), 0.0, t_end,
                         low_open=False)
    method = opts.get("integrator")
    rtol = opts.get("rtol")
    if method is None:  # the fastest setting at omega error <= 1e-3 for this scene size
        method, default_rtol = default_for(scene.n_filaments)
        if rtol is None:
            rtol = default_rtol
    run_dir = RunDirectory(args.out).check()
    if run_dir.earlier_note:  # a run left "running" there: killed, or on another host
        print(f"note: {run_dir.earlier_note}", file=sys.stderr)
    start_info = {"integrator": method, "T": t_end, "Tstar": t_star,
                  "options": {k: v for k, v in opts.items() if k not in ("T", "Tstar")},
                  "scene": scene_dict(scene)}
    # matplotlib's import (about a second) runs on the other core while the compiled loop
    # runs without the GIL: started once that code is loaded, not before, where the import
    # and the loading would take turns at the GIL
    plotting = _BackgroundImport(() if args.no_figures else _FIGURE_MODULES,
                                 then=lambda: _warm_figures(scene))
    wall0 = time.perf_counter()
    try:
        result = integrate(
            scene, method, t_end, dt=opts.get("dt"), rtol=rtol,
            atol=opts.get("atol"), events=opts.get("events", DEFAULTS["events"]),
            sample_dt=opts.get("sample_dt", DEFAULTS["sample_dt"]), progress=not args.quiet,
            max_strain=opts.get("max_strain", DEFAULTS["max_strain"]),
            on_start=lambda: run_dir.begin(start_info), on_running=plotting.start)
        total = time.perf_counter() - wall0
        jobs = [("trajectory.npz", lambda path: _save_trajectory(path, result))]
        if not args.no_figures:  # matplotlib is imported only to draw
            plotting.join()
            from .plotting import beat_figure
            from .plotting.pair import pair_figure
            from .plotting.row import row_figure

            jobs.append(("beat.png", lambda path: beat_figure(result, path, t_star)))
            if scene.n_filaments == 2:
                jobs.append(("pair.png", lambda path: pair_figure(result, path, t_star)))
            if scene.n_filaments >= 3 and obs.line_positions(scene) is not None:
                jobs.append(("row.png", lambda path: row_figure(result, path, t_star)))
            if obs.is_carpet(scene):  # the figure measures the carpet itself, in its child
                from .plotting.carpet import run_carpet_figure

                jobs.append(("carpet.png", lambda path: run_carpet_figure(
                    result, path, t_star)))
        summary: dict = {}

        def summarize() -> None:
            summary.update(obs.summarize(result, t_star))
            summary.update(
                steps=result.stats["steps"], rhs_evals=result.stats["rhs_evals"],
                stats=result.stats, wall_seconds=result.wall_seconds,
                compile_seconds=result.compile_seconds, wall_seconds_total=total,
                integrator=result.integrator,
                dt=result.settings.get("dt"), rtol=result.settings.get("rtol"),
                atol=result.settings.get("atol"), events=result.settings["events"],
                T=t_end, Tstar=t_star,
            )

        # each figure in a process of its own, started first; the summary and the
        # trajectory here meanwhile
        run_dir.write_all(jobs, meanwhile=summarize)
        run_dir.finish(summary)
    except BaseException as exc:
        run_dir.fail(exc)
        raise
    omegas = format_measured_values(summary["omega"], ".5g")
    line = (f"{result.integrator}: T={t_end:g} in {result.wall_seconds:.2f} s "
            f"(+ {result.compile_seconds:.2f} s compile or cache load), "
            f"{result.stats['steps']} steps, omega = {omegas} cycles/T, "
            f"Sp = {format_measured_values(summary['sperm_number'], '.4g')}")
    if scene.n_filaments == 2:
        line += f", Q = {_measured(summary['Q'], '.3f')}"
    if "row" in summary and "wave_number" in summary["row"]:
        row = summary["row"]
        line += (f", wave number = {row['wave_number']:.3g} cycles/l "
                 f"({row['wave_direction']}), Kuramoto R = {row['kuramoto_mean']:.3f}")
    if "carpet" in summary:
        line += ", " + carpet_line(summary["carpet"])
    print(line)
    print(f"wrote {', '.join(str(run_dir.path / n) for n in run_dir.files)}, "
          f"{run_dir.path / 'summary.json'}")
    if run_dir.replaced:  # a rerun into the same directory does not overwrite silently
        print(f"(replaced an earlier run's {', '.join(run_dir.replaced)} in {run_dir.path})")
    for note in [*summary["omega_notes"], summary["Q_note"],
                 summary.get("carpet", {}).get("note")]:
        if note:
            print(f"note: {note}", file=sys.stderr)
    if summary["length_error_max"] > STRAIN_WARNING:
        print(f"warning: max segment strain {summary['length_error_max']:.3g} is far above the "
              f"~1/K of a resolved beat; the run may be unstable or under-resolved: reduce "
              f"--dt or --rtol", file=sys.stderr)
    return 0


_measured = format_measured  # the run line's numbers (stokesfil.measured)


def carpet_line(carpet: dict[str, Any]) -> str:
    """The run line's words on a carpet: its wave state, k, Kuramoto R and lock time, or
    "carpet not measured" (the note is printed after the line)."""
    if carpet.get("wave_vector") is None:
        return "carpet not measured"
    kx, ky = carpet["wave_vector"]
    text = f"carpet: {carpet['wave_state']}, k = ({kx:.3g}, {ky:.3g}) cycles/l"
    if carpet.get("wave_angle_deg") is not None:
        text += f" at {carpet['wave_angle_deg']:.0f} deg from the beat"
    locked = carpet.get("locked_from_t")
    return (text + f", Kuramoto R = {carpet['kuramoto_mean']:.3f}, "
            + (f"locked from t = {locked:.3g}" if locked is not None else "not locked"))


def scene_dict(scene) -> dict[str, Any]:
    from dataclasses import asdict

    from .model import presets

    d = asdict(scene)
    d["preset_parameters"] = presets.get(scene.preset).record()
    d["eps_used"] = scene.regularization
    d["ds"] = scene.ds
    return d


def cmd_integrators(args: argparse.Namespace) -> int:
    from .integrators.registry import METHODS, defaults_by_size
    from .integrators.result import DEFAULTS_VALIDATION

    rows = [("name", "order", "treatment", "adaptive", "default", "summary")]
    for name, m in METHODS.items():
        i = m.info
        default = (f"rtol={i.default_rtol:g}" if i.adaptive else f"dt={i.default_dt:g}")
        rows.append((name, str(i.order), i.treatment, "yes" if i.adaptive else "no", default,
                     i.summary + (f" [extra: {i.requires}]" if i.requires else "")))
    widths = [max(len(r[c]) for r in rows) for c in range(5)]
    for r in rows:
        print("  ".join(r[c].ljust(widths[c]) for c in range(5)) + "  " + r[5])
    print()
    print(f"default when no --integrator is given ({DEFAULTS_VALIDATION}):")
    for size, (name, rtol) in defaults_by_size().items():
        what = "one filament" if size == "single" else "two or more filaments"
        print(f"  {size:6s} ({what}): {name}" + (f" rtol={rtol:g}" if rtol else ""))
    return 0


#: every subcommand: (the module whose ``register(subparsers, help_text)`` adds its parser,
#: None for the two defined here; its line in ``stokesfil --help``). Only the subcommand
#: that runs is imported and built, so ``--help`` and ``--version`` load no numba, no
#: matplotlib and no study (each handler is ``set_defaults(handler=fn)``, ``fn(args) ->
#: exit code``)
SUBCOMMANDS: dict[str, tuple[str | None, str]] = {
    "run": (None, "simulate one filament or a pair and draw the beat"),
    "integrators": (None, "list the registered integrators"),
    "verify": ("stokesfil.studies.verification.cli",
               "run the verification studies and write reports"),
    "stability": ("stokesfil.studies.stability.cli",
                  "largest stable dt of each fixed-step method (bisection vs spectral "
                  "estimate), and the hard-case table"),
    "bench": ("stokesfil.studies.bench.cli", "benchmarks: work-precision diagrams, RHS "
              "scaling"),
    "oscillator": ("stokesfil.oscillator.cli", "the low-order shape-dependent oscillator "
                   "(one, or a pair with far-field coupling)"),
    "sweep": ("stokesfil.sweep.cli", "map a grid of runs (pairs: M_b, d, dphi0, Monte Carlo) "
              "into a store"),
    "study": ("stokesfil.studies.cli", "studies of your own scene: converge (observed order, "
              "Richardson extrapolation, GCI), work-precision (cheapest integrator at an "
              "accuracy)"),
    "presets": ("stokesfil.model.presets_cli", "list the named readings of the paper "
                "(--preset NAME)"),
    "fidelity": ("stokesfil.studies.fidelity.cli", "each preset's Sp range, waviness onset, "
                 "Euler step limit and pair outcomes against the paper (reports/fidelity.md)"),
}


#: subcommands that only list things (no integration: BLAS threads are left alone)
LISTING_SUBCOMMANDS = ("integrators", "presets")


def subcommand_of(argv: list[str]) -> str | None:
    """The subcommand ``argv`` names (the top level takes no option with a value, so it is
    the first token that is one), or None."""
    return next((a for a in argv if a in SUBCOMMANDS), None)


def add_subcommand(sub, name: str) -> None:
    """Build the full parser of one subcommand (importing its module)."""
    module, help_text = SUBCOMMANDS[name]
    if name == "run":
        _add_run_parser(sub, help_text)
    elif name == "integrators":
        sub.add_parser(name, help=help_text).set_defaults(handler=cmd_integrators)
    else:
        importlib.import_module(module).register(sub, help_text)


def make_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of ``stokesfil``: every subcommand fully built when ``argv`` is None,
    else only the one ``argv`` names (the others listed by name and help line)."""
    parser = argparse.ArgumentParser(
        prog="stokesfil",
        description="Elastic microfilaments in Stokes flow above a no-slip wall "
        "(Guo, Fauci, Shelley & Kanso 2018).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--plugin", metavar="MODULE_OR_FILE", action="append",
                        help="register the integrators of a plugin (a module or .py file "
                        "with STOKESFIL_INTEGRATORS; docs/methods.md); may be repeated and "
                        "given after the subcommand too")
    sub = parser.add_subparsers(dest="command", required=True)
    chosen = None if argv is None else subcommand_of(argv)
    for name, (_, help_text) in SUBCOMMANDS.items():
        if argv is None or name == chosen:
            add_subcommand(sub, name)
        else:
            sub.add_parser(name, help=help_text, add_help=False)
    return parser


def join_negative_values(argv: list[str]) -> list[str]:
    """``--dt -1e-5`` as ``--dt=-1e-5`` and ``--dphi0 -0.5:0.5:0.25`` as
    ``--dphi0=-0.5:0.5:0.25``: argparse takes a token that starts with '-' for an option
    unless it looks like -1 or -.5, so a negative number in exponent form, or a sweep grid
    (list or range) that starts with a negative number, would be refused as a missing
    value instead of reaching the check that names it."""
    out: list[str] = []
    for tok in argv:
        prev = out[-1] if out else ""
        if (tok.startswith("-") and prev.startswith("--") and "=" not in prev
                and _is_numeric_value(tok)):
            out[-1] = f"{prev}={tok}"
        else:
            out.append(tok)
    return out


def _is_numeric_value(text: str) -> bool:
    """A number, or a sweep grid of numbers: a comma list whose items are numbers or
    start:stop:step ranges of them."""
    for piece in text.replace(":", ",").split(","):
        try:
            float(piece)
        except ValueError:
            return False
    return True


def _os_error_line(exc: OSError) -> str:
    where = f"{exc.filename}: " if exc.filename else ""
    return f"{where}{exc.strerror or exc}"


def split_plugin_arguments(argv: list[str]) -> tuple[list[str], list[str]]:
    """(argv without them, sources): the ``--plugin MODULE_OR_FILE`` options, taken out
    wherever they stand (before or after the subcommand), so that every subcommand (run,
    verify, study, sweep, integrators) sees the plugins' integrators."""
    rest: list[str] = []
    sources: list[str] = []
    tokens = iter(argv)
    for tok in tokens:
        if tok == "--plugin":
            value = next(tokens, None)
            if value is None or value.startswith("--"):
                raise ParameterError("--plugin needs a module name or a .py file")
            sources.append(value)
        elif tok.startswith("--plugin="):
            sources.append(tok.split("=", 1)[1])
        else:
            rest.append(tok)
    return rest, sources


def main(argv: list[str] | None = None) -> int:
    argv = join_negative_values(sys.argv[1:] if argv is None else list(argv))
    try:
        argv, plugins = split_plugin_arguments(argv)
        if plugins:
            from .integrators.registry import load_plugin

            for source in plugins:
                load_plugin(source)
    except StokesfilError as exc:
        print(f"stokesfil: error: {exc}", file=sys.stderr)
        return 2
    args = make_parser(argv).parse_args(argv)
    try:
        return args.handler(args)
    except BrokenPipeError:
        return _closed_pipe()
    except StokesfilError as exc:
        remove_unused_directories()  # a refused command leaves no empty --out behind
        print(f"stokesfil: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file that cannot be read or written: one line, not a traceback
        remove_unused_directories()
        print(f"stokesfil: error: {_os_error_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (signals.Terminated)
        print(f"stokesfil: {signals.ending_line(exc)}", file=sys.stderr)
        return signals.exit_code(exc)


#: exit code of an interrupted command (128 + SIGINT; SIGTERM 143, SIGHUP 129:
#: :data:`stokesfil.signals.SIGNAL_EXIT_CODES`)
INTERRUPTED = 130
#: exit code when the reader of the output went away (``| head``): 128 + SIGPIPE, as the
#: shell reports a command that SIGPIPE ended
CLOSED_PIPE = 141


def _closed_pipe() -> int:
    """The reader of stdout closed it (``stokesfil ... | head``): end quietly. What is
    still buffered is dropped into /dev/null, so that flushing it at exit does not print
    a BrokenPipeError either."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return CLOSED_PIPE


def entry() -> None:
    """The ``stokesfil`` command and ``python -m stokesfil``: :func:`main`, then exit.

    An interrupted command leaves at once (its outputs are written and marked by then):
    after Ctrl-C during a costly step the driver's worker thread may still be inside
    compiled code without the GIL, and interpreter shutdown under it crashed the process
    with SIGSEGV (seen at N = 2000) instead of exiting with 130.
    """
    try:
        signals.install()  # SIGTERM and SIGHUP end the command as Ctrl-C does
        command = subcommand_of(sys.argv[1:])
        if command is not None and command not in LISTING_SUBCOMMANDS:
            from .blas import limit_blas_threads

            # the process is this command's: stokesfil's matrices are small, and BLAS
            # threads only contend (main() called from Python leaves the caller's setting)
            limit_blas_threads(1)
        code = main()
    except KeyboardInterrupt as exc:  # during start-up (imports, the parser), before main's
        print(f"stokesfil: {signals.ending_line(exc)}", file=sys.stderr)
        code = signals.exit_code(exc)
    leave(code)


def leave(code: int) -> NoReturn:
    """End the process with ``code`` now: the exit functions registered with ``atexit`` run,
    then :func:`stokesfil.exiting.exit_now` (stdio flushed, the interpreter's teardown of
    every module skipped). It also makes an interrupted command leave at once (see
    :func:`entry`)."""
    import atexit

    from .exiting import exit_now

    if code not in signals.SIGNAL_EXIT_CODES:  # after a signal a worker thread may still
        # be in compiled code
        atexit._run_exitfuncs()  # the public atexit API has no "run them now"
    exit_now(code)


if __name__ == "__main__":
    entry()
