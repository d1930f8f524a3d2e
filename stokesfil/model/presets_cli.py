"""``stokesfil presets``: list the named readings of :mod:`.presets`."""

from __future__ import annotations

import argparse
import textwrap


def register(sub, help_text: str) -> None:
    """Add this subcommand's parser to ``sub`` (help_text: its line in ``stokesfil --help``)."""
    p = sub.add_parser("presets", help=help_text,
                       description="Each preset reads one under-specified sentence of the "
                       "paper; `stokesfil run --preset NAME` or `preset = \"NAME\"` in a scene "
                       "file's [scene] table selects it. Flags and scene-file keys override "
                       "what a preset sets.")
    p.add_argument("--long", action="store_true", help="also the source sentence and what "
                   "each preset changes")
    p.set_defaults(handler=cmd_presets)


def cmd_presets(args: argparse.Namespace) -> int:
    from .presets import DEFAULT_PRESET, PRESETS

    width = max(len(name) for name in PRESETS)
    for name, p in PRESETS.items():
        mark = " (default)" if name == DEFAULT_PRESET else ""
        print(f"{name.ljust(width)}  {p.description}{mark}")
        if args.long:
            for label, text in (("reads", p.source), ("changes", p.changes)):
                print(textwrap.fill(text, 96, initial_indent=" " * (width + 2) + f"{label}: ",
                                    subsequent_indent=" " * (width + 4)))
    return 0
