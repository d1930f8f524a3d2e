"""``stokesfil verify [--quick | --full] [--only NAME ...] [--suite DIR] [--out DIR]
[--junit FILE] [--scene FILE] [scene flags]``.

With ``--scene FILE`` (or any scene flag, which overrides the file) the checks whose suite
definition says how they run on a scene (``scene`` key) run on it, the others (``not_for_scene``
key, or neither) are reported as INFO, not applicable, and skipped in the JUnit XML. On a 3D
scene (docs/model.md §10) a check with a ``not_for_3d_scene`` key is not applicable either,
with that reason.

Reads the suite definition (``verification/`` of the checkout, or ``--suite DIR``), runs the
checks of :data:`stokesfil.studies.verification.SUITE` through the study engine,
prints one line per check as it finishes, and writes ``DIR/verification.json``,
``DIR/verification.md`` and the figures in ``DIR/figures/`` (and JUnit XML with
``--junit``). Exit code 1 if a check
FAILed, else 0 (a FINDING is reported, not failed). A check that raises is recorded as
failed with the exception text (the other checks still run).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ...blas import limit_blas_threads
from ...cli import add_scene_arguments, scene_dict
from ...errors import ParameterError
from ...model.scene import Scene, scene_label
from ..engine import (
    Provenance,
    StudyContext,
    ensure_writable_dir,
    exit_code,
    run_studies,
    write_report,
)
from ..engine.junit import write_junit
from ..engine.markdown import status_counts
from . import MODES, SUITE, load_definitions, select

FIGURE_SUBDIR = "figures"
TITLE = "stokesfil verification report"
INTRO = ("The model is stated in `docs/model.md`; the suite (sizes, tolerances, the paper's "
         "statements) in `verification/`. The full numbers are in `verification.json` next "
         "to this file.")


def scene_flags() -> tuple[str, ...]:
    """The scene flags of ``verify`` other than --scene (their argparse dests), read from
    :func:`stokesfil.cli.add_scene_arguments` itself, so a flag added there is never
    ignored here."""
    parser = argparse.ArgumentParser(add_help=False)
    add_scene_arguments(parser)
    return tuple(a.dest for a in parser._actions if a.dest != "scene")


def user_scene_of(args: argparse.Namespace):
    """The scene of ``--scene FILE`` and the scene flags (None when neither is given: the
    suite runs on its own scenes). Any scene flag makes a scene, which is built and checked
    like ``stokesfil run``'s: a bad value is refused, a good one is what the checks run on."""
    from ...cli import build_scene

    given = [k for k in scene_flags() if getattr(args, k, None) not in (None, False)]
    if not getattr(args, "scene", None) and not given:
        return None
    return build_scene(args)


def not_for_scene(definition: dict) -> str:
    """Why a check does not run on a user's scene (its suite definition's reason)."""
    return definition.get("not_for_scene") or "its suite definition has no `scene` entry"


def skip_reason(definition: dict, scene: Scene) -> str | None:
    """Why a check does not run on ``scene`` (None: it runs): no `scene` entry (the
    reason of :func:`not_for_scene`), or a 3D scene (``scene.dim == 3``, docs/model.md §10)
    and a `not_for_3d_scene` entry (its reason)."""
    if "scene" not in definition:
        return not_for_scene(definition)
    if scene.dim == 3 and definition.get("not_for_3d_scene"):
        return f"a 3D scene: {definition['not_for_3d_scene']}"
    return None


def full_only_reason(name: str, definition: dict) -> str | None:
    """Why a check with a ``full_only`` entry is not run by a plain ``--quick`` (each is a
    compiled problem of its own, a minute or more of compile: the quick suite stays lean);
    ``--full`` runs it, and so does ``--quick --only NAME`` (its quick sizes). None for
    the other checks."""
    why = definition.get("full_only")
    if not why:
        return None
    return f"runs with --full or --quick --only {name} ({why})"


def main(args: argparse.Namespace) -> int:
    """Entry point of ``stokesfil verify`` (arguments parsed in :mod:`.cli`)."""
    mode = "full" if getattr(args, "full", False) else "quick"
    assert mode in MODES
    only = getattr(args, "only", None)
    names = select(only)
    suite_dir = getattr(args, "suite", None)
    definitions = load_definitions(suite_dir)
    out = ensure_writable_dir(args.out)
    junit = getattr(args, "junit", None)
    if junit:
        ensure_writable_dir(Path(junit).resolve().parent, "--junit")
        if Path(junit).is_dir():
            raise ParameterError(f"--junit must name a file, got the directory {junit}")
    scene = user_scene_of(args)
    skip = ({} if scene is None else
            {n: why for n in names if (why := skip_reason(definitions[n], scene)) is not None})
    if mode == "quick" and not only:
        skip.update({n: why for n in names if n not in skip
                     and (why := full_only_reason(n, definitions[n])) is not None})
    figure_dir = out / FIGURE_SUBDIR
    figure_dir.mkdir(parents=True, exist_ok=True)
    command = ("stokesfil verify --" + mode + (" --only " + " ".join(names) if only else "")
               + (f" --suite {suite_dir}" if suite_dir else "")
               + (f" --scene {args.scene}" if getattr(args, "scene", None) else ""))
    if scene is not None and sys.argv[1:2] == ["verify"]:
        command = "stokesfil " + " ".join(sys.argv[1:])  # the scene flags too
    options = {} if scene is None else {"scene": scene}
    if scene is not None:
        print(f"verify on the {scene.dim}D scene {scene_label(scene)}: "
              f"{len(names) - len(skip)} of "
              f"{len(names)} checks apply", flush=True)
    provenance = Provenance.start(command, blas_threads_limited=limit_blas_threads(1))
    results = run_studies(
        SUITE, names, lambda name: StudyContext(mode, figure_dir, definitions[name],
                                                options=options, name=name),
        sys.stdout, skip=skip)
    provenance.finish()
    on_scene = ("" if scene is None else
                f"On the scene {scene_label(scene)} (`--scene`): the checks that apply run on "
                "it, the others are reported as not applicable. ")
    json_path, md_path = write_report(
        out, "verification", TITLE, results, provenance,
        intro=f"Mode `{mode}`, {len(results)} checks: {status_counts(results)}. " + on_scene
        + INTRO, figure_subdir=FIGURE_SUBDIR, results_key="checks", sections=True,
        extra={"mode": mode, "selected": names,
               **({} if scene is None else {"scene": scene_dict(scene)})})
    if junit:
        write_junit(junit, "stokesfil-verification", results)
    failed = [r.name for r in results if r.failed]
    findings = [r.name for r in results if r.status == "FINDING"]
    print(f"{status_counts(results)} of {len(results)} checks in "
          f"{provenance.wall_seconds:.0f} s"
          + (f"; FAILED: {', '.join(failed)}" if failed else "")
          + (f"; findings (reported, not failed): {', '.join(findings)}" if findings else "")
          + f". Wrote {json_path}, {md_path}, {figure_dir}/" + (f", {junit}" if junit else ""))
    return exit_code(results)
