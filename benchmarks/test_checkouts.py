"""The helpers of benchmarks/checkouts.py on made-up measurements (no checkout is run)."""

from __future__ import annotations

import argparse
import os

import pytest
from checkouts import (
    add_checkout_arguments,
    checkout_env,
    interleaved_rounds,
    median_spread,
    median_spread_text,
    parse_checkouts,
    per_round_ratios,
    print_and_write,
    ratio_of_medians,
)


def parser(labels: bool = True) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    add_checkout_arguments(p, repeats=3, labels=labels, out="file to write")
    return p


def test_median_spread_and_its_text():
    assert median_spread([3.0, 1.0, 2.0, 10.0]) == (2.5, 9.0)
    assert median_spread_text([1.0, 1.25, 2.0]) == "1.25 (1.00)"
    assert median_spread_text([0.0411, 0.0372, 0.0543], digits=3) == "0.041 (0.017)"


def test_ratios_to_the_reference():
    assert ratio_of_medians([2.0, 4.0, 9.0], [1.0, 8.0, 2.0]) == pytest.approx(2.0, rel=1e-15)
    assert per_round_ratios([2.0, 3.0], [4.0, 1.5]) == pytest.approx([0.5, 2.0], rel=1e-15)
    with pytest.raises(ValueError):
        per_round_ratios([1.0, 2.0], [1.0])


def test_a_round_runs_every_checkout_once_before_the_next(capsys):
    calls = []

    def measure(checkout: str, round_index: int) -> float:
        calls.append((checkout, round_index))
        return 10.0 * round_index + len(calls)

    rounds = interleaved_rounds(["b", "a"], 2, measure, lambda r, c, m: f"round {r} {c}: {m:g}")
    assert calls == [("b", 0), ("a", 0), ("b", 1), ("a", 1)]
    assert rounds.by_checkout == {"b": [1.0, 13.0], "a": [2.0, 14.0]}
    assert list(rounds.by_checkout) == ["b", "a"]
    assert capsys.readouterr().out.splitlines() == [
        "round 1 b: 1", "round 1 a: 2", "round 2 b: 13", "round 2 a: 14"]
    assert len(rounds.load_before) == 3 and len(rounds.load_after) == 3


def test_arguments_labels_default_to_the_checkouts():
    args, labels = parse_checkouts(parser(), ["x", "y", "--out", "o.json"])
    assert (args.checkouts, args.repeats, args.out, labels) == (["x", "y"], 3, "o.json",
                                                               ["x", "y"])
    args, labels = parse_checkouts(parser(), ["x", "y", "--labels", "before,after"])
    assert labels == ["before", "after"]
    args, labels = parse_checkouts(parser(labels=False), ["x", "--repeats", "1"])
    assert (labels, args.repeats) == (["x"], 1)


@pytest.mark.parametrize("argv", [["x", "x"], ["x", "y", "--labels", "a"],
                                  ["x", "y", "--labels", "a,a"], ["x", "--repeats", "0"]])
def test_bad_arguments_are_refused(argv, capsys):
    with pytest.raises(SystemExit) as exit_:
        parse_checkouts(parser(), argv)
    assert exit_.value.code == 2
    error = capsys.readouterr().err.splitlines()[-1]
    assert any(name in error for name in ("checkouts:", "--labels:", "--repeats:"))


def test_checkout_env(monkeypatch):
    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")  # the children use the bytecode cache
    env = checkout_env("some/checkout", XDG_CACHE_HOME="/c")
    assert "PYTHONDONTWRITEBYTECODE" not in env
    assert env["PYTHONPATH"] == os.path.abspath("some/checkout")
    assert (env["OPENBLAS_NUM_THREADS"], env["XDG_CACHE_HOME"]) == ("1", "/c")
    env = checkout_env(".", one_blas_thread=False)
    assert env.get("OPENBLAS_NUM_THREADS") == os.environ.get("OPENBLAS_NUM_THREADS")


def test_print_and_write(tmp_path, capsys):
    print_and_write(["# title", "", "| a |"], str(tmp_path / "r.md"))
    assert (tmp_path / "r.md").read_text() == "# title\n\n| a |\n"
    assert capsys.readouterr().out == "# title\n\n| a |\n\n"
    print_and_write(["x"], None)
    assert capsys.readouterr().out == "x\n\n" and sorted(tmp_path.iterdir()) == [tmp_path / "r.md"]
