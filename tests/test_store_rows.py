"""A store's rows are checked on read (issue 34, cause A): for every reader (``sweep show``,
``sweep plot``, ``sweep merge``, a resumed sweep and its dry run) a row with malformed
JSON, a row whose params lack a field (its key no longer matches), a result of the wrong
type and a field of the wrong type are each named with their key and left out (recomputed by
a resumed sweep, never copied by a merge), never a traceback; a garbage, truncated or
wrong-schema store file is one line, exit 2, for each of them.
"""

from __future__ import annotations

import json
import shutil
import sqlite3
from pathlib import Path

import pytest
from clihelpers import one_error_line, run_cli

from stokesfil.sweep import Grid, Store, run_sweep
from stokesfil.sweep.store import BadRow, check_row

AXES = ["--kind", "filament-pair", "--Mb", "1,2", "--dphi0", "0.2,0.4", "--N", "10", "--T",
        "0.6", "--Tstar", "0.3"]
GRID = Grid("filament-pair", {"Mb": (1.0, 2.0), "dphi0": (0.2, 0.4), "N": (10,),
                              "T": (0.6,), "Tstar": (0.3,)})


@pytest.fixture(scope="module")
def good_store(tmp_path_factory) -> Path:
    """Four tiny pair runs, computed once (closed: the WAL is checkpointed into the file)."""
    path = tmp_path_factory.mktemp("good") / "good.sqlite"
    summary = run_sweep(GRID, path, workers=0, progress=False, log=None)
    assert (summary.computed, summary.ok) == (4, 4)
    return path


def json_error(text: str) -> str:
    """What the json module says of ``text`` (its wording differs between versions)."""
    try:
        json.loads(text)
    except ValueError as exc:
        return str(exc)
    raise AssertionError(f"{text!r} is valid JSON")


MALFORMED = '{"Q": 0.5,'
#: (the change to the first row, what the reader says about it)
DAMAGE = {
    "malformed-json": (f"UPDATE runs SET results = '{MALFORMED}' WHERE rowid = 1",
                       f"results is not valid JSON ({json_error(MALFORMED)})"),
    "missing-field": ("UPDATE runs SET params = json_remove(params, '$.Mb') WHERE rowid = 1",
                      "its params and model version do not hash to its key (a parameter was "
                      "changed, added or removed): it is not the run its key names"),
    "wrong-result-type": ("UPDATE runs SET results = json_set(results, '$.Q', 'high') "
                          "WHERE rowid = 1", "result Q must be a number, got 'high'"),
    "wrong-field-type": ("UPDATE runs SET wall_seconds = 'slow' WHERE rowid = 1",
                         "wall_seconds must be a number, got 'slow'"),
}


@pytest.fixture(params=list(DAMAGE))
def damaged(request, good_store, tmp_path) -> tuple[Path, str, str]:
    """(a copy of the good store with its first row damaged, that row's key, the line
    naming it without the reader's prefix and suffix)."""
    path = tmp_path / "damaged.sqlite"
    shutil.copy(good_store, path)
    sql, why = DAMAGE[request.param]
    conn = sqlite3.connect(path)
    with conn:
        conn.execute(sql)
        (key,) = conn.execute("SELECT key FROM runs WHERE rowid = 1").fetchone()
    conn.close()
    return path, key, f"{path}: row {key} left out: {why}"


def stderr_lines(capsys) -> tuple[str, list[str]]:
    out, err = capsys.readouterr()
    assert "Traceback" not in err, err
    return out, err.splitlines()


def test_show_names_the_bad_row_and_shows_the_others(damaged, capsys):
    path, key, line = damaged
    assert run_cli(["sweep", "show", str(path)]) == 0
    out, err = stderr_lines(capsys)
    assert err == [f"sweep show: {line}; not shown"]
    assert "# filament-pair: 3 rows" in out and key[:8] not in out
    assert run_cli(["sweep", "show", str(path), "--format", "json"]) == 0
    out, _ = stderr_lines(capsys)
    assert len(json.loads(out)) == 3


def test_plot_names_the_bad_row_and_draws_the_others(damaged, tmp_path, capsys):
    path, _, line = damaged
    assert run_cli(["sweep", "plot", str(path), "--out", str(tmp_path / "figs")]) == 0
    out, err = stderr_lines(capsys)
    assert f"sweep plot: {line}; not drawn" in err
    assert out.startswith("wrote ")


def test_merge_does_not_copy_the_bad_row(damaged, tmp_path, capsys):
    path, key, line = damaged
    dest = tmp_path / "dest.sqlite"
    assert run_cli(["sweep", "merge", str(dest), str(path)]) == 0
    _, err = stderr_lines(capsys)
    assert err[0] == f"sweep merge: {line}; not copied"
    assert err[1] == (f"sweep merge: {path}: 3 added, 0 replacing failed runs, 0 already in "
                      f"{dest}, 1 bad rows not copied")
    with Store(dest, readonly=True) as store:
        assert key not in store.statuses() and len(store.rows()) == 3
        assert store.bad_rows == {}
    # merged the other way, the good store's row replaces the bad one
    shutil.copy(dest, tmp_path / "good-part.sqlite")
    assert run_cli(["sweep", "merge", str(path), str(tmp_path / "good-part.sqlite")]) == 0
    _, err = stderr_lines(capsys)
    assert err[0].startswith(f"sweep merge: {line}; replaced by the source's row if it has ")
    with Store(path, readonly=True) as store:
        assert len(store.rows()) == 3 and store.bad_rows[key]  # no source had it valid


def test_a_resumed_sweep_computes_the_bad_row_again(damaged, capsys):
    path, key, line = damaged
    assert run_cli(["sweep", *AXES, "--dry-run", "--store", str(path)]) == 0
    out, err = stderr_lines(capsys)
    assert err == [f"sweep: {line}; a sweep of a grid that holds it computes it again"]
    assert out.splitlines()[-1] == f"4 runs in the grid, 3 in {path}, 1 to run"
    assert run_cli(["sweep", *AXES, "--workers", "0", "--quiet", "--store", str(path)]) == 0
    _, err = stderr_lines(capsys)
    assert err[0] == f"sweep: {line}; computed again"
    assert err[1].startswith(f"sweep: 4 runs in the grid, 3 already in {path} (skipped), 1 "
                             "to compute")
    with Store(path, readonly=True) as store:
        rows = store.rows()
        assert store.bad_rows == {} and len(rows) == 4
        assert key in {r["key"] for r in rows}  # the new row replaced the bad one


def test_check_row_is_the_check_of_every_reader(good_store):
    """Fields that may not be NULL, integers, statuses, JSON objects."""
    conn = sqlite3.connect(f"{good_store.as_uri()}?mode=ro", uri=True)
    values = list(conn.execute("SELECT * FROM runs ORDER BY rowid").fetchone())
    conn.close()
    assert check_row(values)["status"] == "ok"
    cases = {("kind", None): "kind is missing (NULL)",
             ("mc_index", 1.5): "mc_index must be an integer, got 1.5",
             ("status", "done"): "status must be ok or failed, got 'done'",
             ("params", "[1, 2]"): "params is not a JSON object (got list)"}
    names = ["key", "kind", "model_version", "params", "status", "error", "results",
             "wall_seconds", "package_version", "git_commit", "mc_seed", "mc_index", "worker",
             "finished_at"]
    for (name, value), why in cases.items():
        bad = list(values)
        bad[names.index(name)] = value
        with pytest.raises(BadRow) as info:
            check_row(bad)
        assert str(info.value) == why


# --- files that are not stores -------------------------------------------------------------

def garbage(path: Path, good: Path) -> str:
    path.write_bytes(b"not a database at all\n" * 200)
    return f"{path} is not a sweep store (not an SQLite file); refusing to touch it"


def truncated(path: Path, good: Path) -> str:
    data = good.read_bytes()
    path.write_bytes(data[:5000])
    return f"{path} is truncated (5000 bytes, its header says {len(data)}); refusing to touch it"


def wrong_schema(path: Path, good: Path) -> str:
    shutil.copy(good, path)
    conn = sqlite3.connect(path)
    conn.execute("ALTER TABLE runs DROP COLUMN worker")
    conn.close()
    return (f"{path} has a runs table without the column(s) worker of store schema 1; "
            "refusing to touch it")


@pytest.mark.parametrize("make", [garbage, truncated, wrong_schema],
                         ids=["garbage", "truncated", "wrong-schema"])
@pytest.mark.parametrize("reader", ["show", "plot", "merge-source", "merge-target", "resume",
                                    "dry-run"])
def test_a_file_that_is_not_a_store_is_one_line_for_every_reader(make, reader, good_store,
                                                                  tmp_path, capsys):
    path = tmp_path / "bad.sqlite"
    why = make(path, good_store)
    before = path.read_bytes()
    argv = {"show": ["sweep", "show", str(path)],
            "plot": ["sweep", "plot", str(path), "--out", str(tmp_path / "figs")],
            "merge-source": ["sweep", "merge", str(tmp_path / "new.sqlite"), str(path)],
            "merge-target": ["sweep", "merge", str(path), str(good_store)],
            "resume": ["sweep", *AXES, "--workers", "0", "--quiet", "--store", str(path)],
            "dry-run": ["sweep", *AXES, "--dry-run", "--store", str(path)]}[reader]
    assert run_cli(argv) == 2
    assert one_error_line(capsys) == f"stokesfil: error: {why}"
    assert path.read_bytes() == before  # untouched
