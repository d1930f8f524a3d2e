"""The store: one SQLite row per finished run, each committed in its own transaction.

Layout (schema version :data:`SCHEMA_VERSION`)::

    meta(name TEXT PRIMARY KEY, value TEXT)      application, schema_version, created
    runs(key TEXT PRIMARY KEY, kind, model_version, params JSON, status 'ok'|'failed',
         error, results JSON, wall_seconds, package_version, git_commit, mc_seed, mc_index,
         worker, finished_at)

The journal is in WAL mode with ``synchronous=FULL``: a run is in the store once its
transaction commits, and killing the writer at any moment (SIGKILL included) leaves every
committed row and no partial one. Only the process that owns the store writes to it; workers
return their results to it. One sweep writes a store at a time: a second one started while
the first is live is refused (an ``flock`` on the file, dropped by the kernel when its holder
dies), since it would compute the same missing runs again. Readers (``sweep show``, ``plot``,
``--dry-run``) never wait for it.

What a row's key covers (:func:`stokesfil.sweep.grid.run_key`): the kind, the kind's
``model_version`` and every resolved parameter (scene, integrator, tolerances, T, T*). A
change of any of them is a different run. The package version and git commit are recorded
in the row but are not part of the key: a commit that does not change the model keeps every
row valid, and a change that does must bump the kind's ``model_version``.

Every reader (:meth:`Store.rows`, :meth:`Store.statuses`, so a resumed sweep and ``--dry-run``,
and :meth:`Store.merge`) checks each row with one function, :func:`check_row`: every field
of the right type and present where required, params and results valid JSON objects, the
status ok or failed, the key the hash of the kind, model version and params (a row whose
params were changed is not the run its key names), and the kind's result columns numbers.
A bad row is left out and named with its key and why (:meth:`Store.bad_row_lines`): shown
and plotted stores skip it, a resumed sweep computes it again (its new row replaces it) and
a merge does not copy it.

Opening an existing file first checks it read-only (SQLite header, page count against the
file size, ``PRAGMA quick_check``, the meta table): a file that is not a store, a truncated
or corrupt one, or one written by a newer schema is refused with one line and never opened
for writing.
"""

from __future__ import annotations

import datetime
import fcntl
import json
import os
import sqlite3
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import StokesfilError
from ..jsonio import jsonable
from .grid import key_of
from .kinds import load_kinds

APPLICATION = "stokesfil-sweep"
SCHEMA_VERSION = 1
_SQLITE_MAGIC = b"SQLite format 3\x00"

_SCHEMA = """
CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE runs (
    key TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    model_version TEXT NOT NULL,
    params TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    error TEXT,
    results TEXT NOT NULL,
    wall_seconds REAL,
    package_version TEXT,
    git_commit TEXT,
    mc_seed INTEGER,
    mc_index INTEGER,
    worker TEXT,
    finished_at TEXT NOT NULL
);
CREATE INDEX runs_kind ON runs (kind);
"""

ROW_FIELDS = ("key", "kind", "model_version", "params", "status", "error", "results",
              "wall_seconds", "package_version", "git_commit", "mc_seed", "mc_index", "worker",
              "finished_at")


_KEY, _STATUS = ROW_FIELDS.index("key"), ROW_FIELDS.index("status")
#: the fields of a row that may not be NULL
REQUIRED_FIELDS = ("key", "kind", "model_version", "params", "status", "results",
                   "finished_at")
_NUMBER, _INTEGER, _TEXT = (int, float), (int,), (str,)
_SCALARS = (str, bool, int, float)  # what a parameter may be (JSON null aside)
#: the SQLite value types each field may hold
FIELD_TYPES: dict[str, tuple[type, ...]] = {
    "key": _TEXT, "kind": _TEXT, "model_version": _TEXT, "params": _TEXT, "status": _TEXT,
    "error": _TEXT, "results": _TEXT, "wall_seconds": _NUMBER, "package_version": _TEXT,
    "git_commit": _TEXT, "mc_seed": _INTEGER, "mc_index": _INTEGER, "worker": _TEXT,
    "finished_at": _TEXT}
_TYPE_WORDS = {_NUMBER: "a number", _INTEGER: "an integer", _TEXT: "text"}


class StoreError(StokesfilError):
    """A file that cannot be used as a store (the CLI prints it on one line, exit 2)."""


class BadRow(ValueError):
    """A row that is not a valid run (:func:`check_row`); the message says why."""


def _decoded_object(row: dict[str, Any], name: str) -> dict[str, Any]:
    try:
        value = json.loads(row[name])
    except ValueError as exc:
        raise BadRow(f"{name} is not valid JSON ({exc})") from None
    if not isinstance(value, dict):
        raise BadRow(f"{name} is not a JSON object (got {type(value).__name__})")
    return value


def _is_number(value: Any) -> bool:
    return isinstance(value, _NUMBER) and not isinstance(value, bool)


def check_row(values: Sequence[Any]) -> dict[str, Any]:
    """A row (the values of :data:`ROW_FIELDS`) as a dict with params and results decoded,
    after checking it; :class:`BadRow` saying what is wrong otherwise. The one check of every
    reader of a store (module docstring)."""
    row = dict(zip(ROW_FIELDS, values, strict=True))
    for name in ROW_FIELDS:
        value = row[name]
        if value is None:
            if name in REQUIRED_FIELDS:
                raise BadRow(f"{name} is missing (NULL)")
            continue
        types = FIELD_TYPES[name]
        if not isinstance(value, types) or isinstance(value, bool):
            raise BadRow(f"{name} must be {_TYPE_WORDS[types]}, got {value!r}")
    if row["status"] not in ("ok", "failed"):
        raise BadRow(f"status must be ok or failed, got {row['status']!r}")
    row["params"] = _decoded_object(row, "params")
    row["results"] = _decoded_object(row, "results")
    for name, value in row["params"].items():
        if not (value is None or isinstance(value, _SCALARS)):
            raise BadRow(f"parameter {name} must be a number, text or true/false, got "
                         f"{value!r}")
    if key_of(row["kind"], row["model_version"], row["params"]) != row["key"]:
        raise BadRow("its params and model version do not hash to its key (a parameter was "
                     "changed, added or removed): it is not the run its key names")
    kind = load_kinds().get(row["kind"])
    if kind is not None and row["status"] == "ok":
        for column in kind.columns:
            value = row["results"].get(column.name)
            if not (value is None or isinstance(value, bool) or _is_number(value)):
                raise BadRow(f"result {column.name} must be a number, got {value!r}")
    return row


def check_existing(path: Path) -> int:
    """Check an existing file read-only; return its schema version or raise StoreError."""
    try:
        size = path.stat().st_size
        with path.open("rb") as fh:
            header = fh.read(100)
    except OSError as exc:
        raise StoreError(f"cannot read store {path}: {exc.strerror}") from None
    if size == 0 or not header.startswith(_SQLITE_MAGIC):
        raise StoreError(f"{path} is not a sweep store (not an SQLite file); refusing to touch it")
    if len(header) < 100:
        raise StoreError(f"{path} is truncated ({size} bytes); refusing to touch it")
    page_size = int.from_bytes(header[16:18], "big")
    page_size = 65536 if page_size == 1 else page_size
    pages = int.from_bytes(header[28:32], "big")
    header_count_valid = header[24:28] == header[92:96]
    wal = Path(str(path) + "-wal")
    if header_count_valid and not wal.exists() and size < pages * page_size:
        raise StoreError(f"{path} is truncated ({size} bytes, its header says "
                         f"{pages * page_size}); refusing to touch it")
    try:
        conn = sqlite3.connect(read_only_uri(path), uri=True)
        try:
            check = conn.execute("PRAGMA quick_check").fetchall()
            if check != [("ok",)]:
                raise StoreError(f"{path} is corrupt ({check[0][0]}); refusing to touch it")
            tables = {r[0] for r in conn.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
            if "meta" not in tables:
                raise StoreError(f"{path} is an SQLite file but not a sweep store (no meta "
                                 "table); refusing to touch it")
            columns = {r[1] for r in conn.execute("PRAGMA table_info(runs)")}
            try:
                meta = dict(conn.execute("SELECT name, value FROM meta").fetchall())
            except sqlite3.OperationalError:
                raise StoreError(f"{path} is an SQLite file of another application (its meta "
                                 "table is not a store's); refusing to touch it") from None
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        raise StoreError(describe_sqlite_error(path, exc)) from None
    if meta.get("application") != APPLICATION:
        raise StoreError(f"{path} is an SQLite file of another application "
                         f"({meta.get('application')!r}); refusing to touch it")
    try:
        version = int(meta.get("schema_version", ""))
    except ValueError:
        raise StoreError(f"{path} has no valid schema version; refusing to touch it") from None
    if version > SCHEMA_VERSION:
        raise StoreError(f"{path} has store schema {version}, newer than this stokesfil's "
                         f"{SCHEMA_VERSION}: upgrade stokesfil to read it")
    if "runs" not in tables:
        raise StoreError(f"{path} has no runs table; refusing to touch it")
    missing = [name for name in ROW_FIELDS if name not in columns]
    if missing:
        raise StoreError(f"{path} has a runs table without the column(s) "
                         f"{', '.join(missing)} of store schema {version}; refusing to touch "
                         "it")
    return version


def read_only_uri(path: Path) -> str:
    """The URI that opens ``path`` read-only. A store in WAL mode needs its ``-shm`` file
    to be read, which SQLite creates beside it: in a directory that cannot be written
    (a store shipped read-only, a read-only mount) and with no ``-wal`` file (so no writer
    can be live: a writer keeps one), the file is opened as immutable instead."""
    uri = f"{path.resolve().as_uri()}?mode=ro"
    wal = Path(f"{path}-wal")
    if not _directory_writable(path.parent) and not wal.exists():
        uri += "&immutable=1"
    return uri


def _directory_writable(directory: Path) -> bool:
    """Whether a file can be created in ``directory`` (tried, not guessed from the mode
    bits: root ignores them, an immutable directory does not)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".stokesfil-write-test-", dir=directory)
    except OSError:
        return False
    os.close(fd)
    os.unlink(probe)
    return True


def describe_sqlite_error(path: Path, exc: sqlite3.Error) -> str:
    """One line for an SQLite error on ``path`` that says what is wrong with it: a file
    that cannot be opened or written is not called corrupt (a user could delete a good store
    because of that word)."""
    code = getattr(exc, "sqlite_errorname", "")
    if code.startswith("SQLITE_CANTOPEN") or code.startswith("SQLITE_PERM"):
        return f"cannot open store {path} ({exc}): check the permissions of it and its directory"
    if code.startswith("SQLITE_READONLY"):
        return f"cannot write store {path}: it or its directory is read-only ({exc})"
    if code.startswith("SQLITE_BUSY") or code.startswith("SQLITE_LOCKED"):
        return f"store {path} is locked by another process ({exc}); try again when it is done"
    if code.startswith("SQLITE_NOTADB"):
        return f"{path} is not a sweep store (not an SQLite database); refusing to touch it"
    if code.startswith("SQLITE_CORRUPT"):
        return f"{path} is corrupt ({exc}); refusing to touch it"
    return f"cannot use store {path} ({code or type(exc).__name__}: {exc}); refusing to touch it"


def check_writable(path: str | Path) -> Path:
    """Raise StoreError (one line) unless the store at ``path`` can be written: an existing
    file opened for writing (nothing is changed), or a directory in which the new store (and
    SQLite's ``-wal`` and ``-shm`` files) can be created. Called before any run is computed,
    so results are never computed and then lost."""
    path = Path(path)
    if path.is_dir():
        raise StoreError(f"cannot write store {path}: it is a directory")
    if not path.parent.is_dir():
        raise StoreError(f"cannot write store {path}: directory {path.parent} does not exist")
    if path.exists():
        try:
            with path.open("r+b"):
                pass
        except OSError as exc:
            raise StoreError(f"cannot write store {path}: {exc.strerror} (the file is "
                             "read-only or immutable)") from None
    if not _directory_writable(path.parent):
        raise StoreError(f"cannot write store {path}: its directory {path.parent} is not "
                         f"writable (SQLite keeps {path.name}-wal and -shm beside the store)")
    return path


class Store:
    """A sweep store at ``path`` (created when missing and ``create`` is true).

    ``readonly`` opens it without write access (``sweep show`` / ``plot``).
    """

    def __init__(self, path: str | Path, *, create: bool = True, readonly: bool = False):
        self.path = Path(path)
        self.readonly = readonly
        self._writer_lock = None
        #: the rows the last read left out, {key: why} (:func:`check_row`)
        self.bad_rows: dict[str, str] = {}
        if self.path.exists():
            check_existing(self.path)
        elif not create or readonly:
            raise StoreError(f"store {self.path} does not exist")
        if not readonly:
            check_writable(self.path)
            if not self.path.exists():
                _create(self.path)
            self._writer_lock = _take_writer_lock(self.path)
        uri = read_only_uri(self.path) if readonly else self.path.resolve().as_uri()
        try:
            self.conn = sqlite3.connect(uri, uri=True, timeout=30.0, isolation_level=None)
            if not readonly:
                self.conn.execute("PRAGMA journal_mode=WAL")
                self.conn.execute("PRAGMA synchronous=FULL")
        except sqlite3.Error as exc:
            self._release()
            raise StoreError(describe_sqlite_error(self.path, exc)) from None

    def transaction(self):
        return _Transaction(self.conn)

    def close(self) -> None:
        self.conn.close()
        self._release()

    def _release(self) -> None:
        lock, self._writer_lock = self._writer_lock, None
        if lock is not None:
            lock.close()  # closing the descriptor drops the flock

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _read(self, kind: str | None = None) -> list[tuple[tuple, dict[str, Any]]]:
        """(the stored values, the checked row) of every valid row (of ``kind``), in the
        order written; the others go to :attr:`bad_rows`. A store SQLite cannot read is a
        one-line StoreError."""
        sql = f"SELECT rowid, {', '.join(ROW_FIELDS)} FROM runs"
        args: tuple = ()
        if kind is not None:
            sql += " WHERE kind = ?"
            args = (kind,)
        good, self.bad_rows = [], {}
        try:
            for rowid, *values in self.conn.execute(sql + " ORDER BY rowid", args):
                try:
                    good.append((tuple(values), check_row(values)))
                except BadRow as exc:
                    key = values[_KEY]
                    self.bad_rows[key if isinstance(key, str) and key else
                                  f"(rowid {rowid})"] = str(exc)
        except sqlite3.DatabaseError as exc:
            raise StoreError(describe_sqlite_error(self.path, exc)) from None
        return good

    def bad_row_line(self, key: str) -> str:
        """The store, the key of a row the last read left out, and why."""
        return f"{self.path}: row {key} left out: {self.bad_rows[key]}"

    def bad_row_lines(self) -> list[str]:
        """:meth:`bad_row_line` of every row the last read left out."""
        return [self.bad_row_line(key) for key in self.bad_rows]

    def statuses(self) -> dict[str, str]:
        """{key: status} of every valid row (a bad one is not done: :attr:`bad_rows`)."""
        return {row["key"]: row["status"] for _, row in self._read()}

    def record(self, point, outcome: dict[str, Any], package_version: str,
               git_commit: str | None) -> None:
        """Write one finished run (replacing a failed row of the same key), one transaction."""
        row = (point.key, point.kind, outcome["model_version"],
               json.dumps(jsonable(point.params), sort_keys=True), outcome["status"],
               outcome.get("error"), json.dumps(jsonable(outcome.get("results", {}))),
               outcome.get("wall_seconds"), package_version, git_commit, point.mc_seed,
               point.mc_index, outcome.get("worker"), _now())
        with self.transaction():
            self.conn.execute(f"INSERT OR REPLACE INTO runs ({', '.join(ROW_FIELDS)}) VALUES "
                              f"({', '.join('?' * len(ROW_FIELDS))})", row)

    def rows(self, kind: str | None = None) -> list[dict[str, Any]]:
        """Every valid row (of ``kind``) as a dict (params and results decoded), in the
        order written; the bad ones are in :attr:`bad_rows`."""
        return [row for _, row in self._read(kind)]

    def count(self) -> int:
        return int(self.conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def merge(self, source: Store) -> dict[str, int]:
        """Copy into this store every row of ``source`` (opened read-only) that it lacks,
        field for field (times, workers and commits as recorded), in one transaction; a
        failed row here is replaced by an ok row of the same key there, as a rerun would,
        and so is a bad row here. A bad row there is not copied (``source.bad_rows`` names
        them). Returns the counts {"added", "replaced_failed", "present", "bad"} (present: the
        key is here already and was kept; bad: rows of the source left out)."""
        if source.path.resolve() == self.path.resolve():
            raise StoreError(f"cannot merge store {self.path} into itself")
        have = self.statuses()
        rows = source._read()
        counts = {"added": 0, "replaced_failed": 0, "present": 0,
                  "bad": len(source.bad_rows)}
        names = ", ".join(ROW_FIELDS)
        insert = (f"INSERT OR REPLACE INTO runs ({names}) VALUES "
                  f"({', '.join('?' * len(ROW_FIELDS))})")
        with self.transaction():
            for row, _ in rows:
                key, status = row[_KEY], row[_STATUS]
                if key not in have:
                    counts["added"] += 1
                elif have[key] == "failed" and status == "ok":
                    counts["replaced_failed"] += 1
                else:
                    counts["present"] += 1
                    continue
                self.conn.execute(insert, row)
                have[key] = status
        return counts


def _take_writer_lock(path: Path):
    """An open descriptor of ``path`` holding an exclusive ``flock``: one writing sweep per
    store. A second sweep started on a store that a live sweep is writing would compute the
    same missing runs again (both read the store's contents at their start); it is refused
    instead. The kernel drops the lock when its holder exits, SIGKILL included, so a killed
    sweep never leaves a stale lock. (flock and SQLite's own POSIX locks do not interact;
    the descriptor stays open until the store is closed, so SQLite's locks are not dropped by
    closing it early.)"""
    fh = path.open("rb")
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.close()
        raise StoreError(f"store {path} is being written by another sweep that is still "
                         "running: wait for it to finish (then rerun this command to add "
                         "what it did not compute), or give another --store") from None
    return fh


def _create(path: Path) -> None:
    """A new empty store, built under a temporary name and renamed into place, so a kill
    during creation never leaves a half-made file at ``path`` (the caller, Store, has
    checked that it can be written: :func:`check_writable`)."""
    tmp = path.with_name(f".{path.name}.creating-{os.getpid()}")
    conn = sqlite3.connect(tmp, isolation_level=None)
    try:
        conn.execute("PRAGMA journal_mode=WAL")
        with _Transaction(conn):
            for stmt in _SCHEMA.strip().split(";"):
                if stmt.strip():
                    conn.execute(stmt)
            conn.executemany("INSERT INTO meta VALUES (?, ?)", [
                ("application", APPLICATION), ("schema_version", str(SCHEMA_VERSION)),
                ("created", _now())])
    finally:
        conn.close()  # the last connection checkpoints and removes the -wal file
    os.replace(tmp, path)


class _Transaction:
    def __init__(self, conn: sqlite3.Connection):
        self.conn = conn

    def __enter__(self):
        self.conn.execute("BEGIN IMMEDIATE")
        return self.conn

    def __exit__(self, exc_type, *rest) -> None:
        self.conn.execute("ROLLBACK" if exc_type else "COMMIT")


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
