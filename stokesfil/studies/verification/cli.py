"""``stokesfil verify``: the parser; the runner is :mod:`.runner`."""

from __future__ import annotations

import argparse

from ..engine import DEFAULT_OUT


def register(sub, help_text: str) -> None:
    """Add this subcommand's parser to ``sub`` (help_text: its line in ``stokesfil --help``)."""
    p = sub.add_parser("verify", help=help_text)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="CI-sized studies (default)")
    g.add_argument("--full", action="store_true", help="paper-sized studies")
    p.add_argument("--only", nargs="+", metavar="NAME",
                   help=f"run only these checks: {_check_names_help()}")
    p.add_argument("--suite", metavar="DIR", help="directory of the suite definition "
                   "(suite.toml, paper.toml; default: the suite shipped with stokesfil)")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default "
                   f"./{DEFAULT_OUT}; regenerate the committed reports with --out reports)")
    p.add_argument("--junit", metavar="FILE", help="also write JUnit XML (one test case per "
                   "check, measured value and criterion in the message) for a CI system")
    from ...cli import add_scene_arguments

    # --scene FILE (and the scene flags, which override it): the checks that apply to a
    # scene (suite.toml: `scene`) run on it, the others are reported as not applicable
    add_scene_arguments(p)
    p.set_defaults(handler=_run)


def _check_names_help() -> str:
    """The check names, from the suite file (cheap: the check modules are not imported)."""
    from ...errors import ParameterError
    from .suite import check_names_in, find_suite_dir

    try:
        return ", ".join(check_names_in(find_suite_dir()))
    except ParameterError:  # no checkout: a bad --only name still lists the registered ones
        return "see verification/suite.toml"


def _run(args: argparse.Namespace) -> int:
    from .runner import main

    return main(args)
