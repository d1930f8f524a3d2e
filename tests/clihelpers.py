"""Helpers the CLI tests share: run a command in this process, read its one error line."""

from __future__ import annotations

from stokesfil.cli import main


def run_cli(argv: list[str]) -> int:
    """``stokesfil ARGV`` in this process; its exit code (argparse's exits included)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def one_error_line(capsys) -> str:
    """The single stderr line of a refused command (fails on a traceback or more lines)."""
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(("stokesfil: error: ", "stokesfil sweep: error: ")), lines[0]
    return lines[0]
