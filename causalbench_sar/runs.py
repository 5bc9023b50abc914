"""The store of a run directory: ``results.sqlite`` (one row per fit) and ``manifest.json``.

The results table is keyed by the cell (a unique text column ``cell``). Rows are written in one
transaction per completed task, in SQLite's WAL mode, so a process killed at any moment
(kill -9) leaves every committed cell intact and the file readable; a cell is either wholly in
the table or not at all. Columns are added as new metric names appear.

The manifest (``manifest``) records what the run is (its sweep spec, compared on resume so that two
different sweeps never mix in one directory) and where it came from; ``listing`` lists runs.
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import json
import math
import os
import sqlite3
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from . import executor
from .errors import InputError, Interrupted
from .manifest import (MANIFEST, _first_difference, _json_default, git_commit, now, package_versions,
                       read_manifest, write_manifest)  # also runs.* for callers

RESULTS = "results.sqlite"
LOCK = ".lock"
# Columns every results table starts with, and their SQLite types; metric columns are REAL.
BASE_COLUMNS = {
    "cell": "TEXT PRIMARY KEY", "universe": "TEXT", "universe_params": "TEXT", "learner": "TEXT",
    "learner_params": "TEXT", "n": "INTEGER", "replicate": "INTEGER", "restart": "INTEGER",
    "seed": "INTEGER", "learner_seed": "INTEGER", "converged": "INTEGER", "iterations": "INTEGER",
    "h": "REAL", "seconds": "REAL", "error": "TEXT",
}
ORDER = ["universe", "universe_params", "learner", "learner_params", "n", "replicate", "restart"]


def _sql_type(value: Any) -> str:
    if isinstance(value, bool | int):
        return "INTEGER"
    if isinstance(value, float):
        return "REAL"
    return "TEXT"


class CorruptStore(InputError):
    """A run's ``results.sqlite`` is empty, damaged or not a results store: nothing is read or
    recomputed until the user moves it away or asks to start over (``--force``)."""


def store_problem(path: str | Path) -> str:
    """What is wrong with a ``results.sqlite`` file, in a few words, or "" when it reads as a
    results store (SQLite's quick check passes and the ``results`` table exists)."""
    path = Path(path)
    if path.stat().st_size == 0 and not Path(f"{path}-wal").exists():
        return "is empty (0 bytes)"
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=30)
        try:
            check = con.execute("PRAGMA quick_check").fetchone()
            tables = {row[0] for row in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        finally:
            con.close()
    except sqlite3.DatabaseError as exc:
        return f"is not a readable SQLite database ({exc})"
    if check is None or check[0] != "ok":
        return f"is damaged (SQLite quick_check: {check[0] if check else 'no answer'})"
    if "results" not in tables:
        return "holds no results table"
    return ""


def check_store(run_dir: str | Path, action: str) -> None:
    """Raise ``CorruptStore`` (one line: the file, what is wrong, what to do) when the run's
    ``results.sqlite`` exists but is not a readable results store; ``action`` says what the
    caller did not do (such as "nothing was recomputed")."""
    path = Path(run_dir) / RESULTS
    if path.exists():
        problem = store_problem(path)
        if problem:
            raise CorruptStore(f"{path} {problem}; {action}. Restore it from a copy, move it away, or rerun "
                               "the sweep with --force (curve, scale, reproduce discovery) to set it aside "
                               "(renamed .corrupt-TIME) and start over")


def _set_aside(path: Path) -> str:
    """Rename a corrupt store (and its WAL files) to ``NAME.corrupt-TIME``; return the new name."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    target = path.with_name(f"{path.name}.corrupt-{stamp}")
    for suffix in ("", "-wal", "-shm"):
        part = Path(f"{path}{suffix}")
        if part.exists():
            os.replace(part, f"{target}{suffix}")
    return target.name


def remove_if_empty(run_dir: str | Path, *, folder: bool = True) -> bool:
    """Delete a run directory that holds no stored cell (no ``results.sqlite`` with a row in it,
    at any depth): its manifest, lock and empty stores, then the folder if nothing else is left.
    Return whether the run is gone; a corrupt store is never deleted, and ``folder`` False keeps
    ``run_dir`` itself (a folder that existed before the run). For a run this invocation started
    and then failed in, so that no orphan run is left behind."""
    root = Path(run_dir)
    if not root.is_dir():
        return not root.exists()
    for store in root.glob(f"**/{RESULTS}"):
        if store_problem(store) or _counts(store)[0] > 0:  # a corrupt store is kept for the user
            return False
    ours = {MANIFEST, LOCK, RESULTS, f"{RESULTS}-wal", f"{RESULTS}-shm", "manifest.json.tmp"}
    for sub in sorted({p for p in root.glob("**/*") if p.is_dir()} | {root}, key=lambda p: -len(p.parts)):
        for item in sub.iterdir():
            if item.is_file() and item.name in ours:
                item.unlink()
        if not any(sub.iterdir()) and (folder or sub != root):
            sub.rmdir()
    return not (root / MANIFEST).exists()


def make_run_dir(run_dir: str | Path) -> bool:
    """Make a run folder (and its parents) unless it exists; return whether it was made. A path
    that is a file, or lies below one, is an InputError naming ``--run-dir``."""
    path = Path(run_dir)
    if path.is_dir():
        return False
    blocker = next((p for p in [path, *path.parents] if p.exists() and not p.is_dir()), None)
    if blocker is not None:
        where = "is a file" if blocker == path else f"lies below {blocker}, a file"
        raise InputError(f"--run-dir {path}: {where}; expected a folder (new, or a run's to resume)")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--run-dir {path}: cannot make the folder: {exc.strerror or exc}") from None
    return True


def _connect(path: Path) -> sqlite3.Connection:
    con = sqlite3.connect(path, timeout=30)
    con.execute("PRAGMA journal_mode=WAL")
    # In WAL mode, NORMAL loses no committed transaction when the process dies (only on power loss).
    con.execute("PRAGMA synchronous=NORMAL")
    return con


class RunStore:
    """An open run directory: the results table and the manifest, for one sweep spec."""

    def __init__(self, run_dir: str | Path, kind: str, spec: Mapping[str, Any], *,
                 command: list[str] | None = None, notes: Iterable[str] = (),
                 details: Mapping[str, Any] | None = None, expected_cells: int | None = None,
                 extendable: Sequence[str] = (), force: bool = False) -> None:
        """Open (or create) ``run_dir`` for a sweep of ``spec`` (a JSON-able dict).

        If the directory already holds a run with another kind or spec, that is an InputError
        naming the first difference, and nothing is touched; spec keys in ``extendable`` (such
        as a collection's seed count) may change, and the stored spec takes the new value. ``details`` (such as resolved
        universe parameters) and ``notes`` go into the manifest; ``command`` defaults to sys.argv.

        A ``results.sqlite`` that is empty or unreadable is a ``CorruptStore`` error, and nothing
        is touched; with ``force`` it is set aside as ``results.sqlite.corrupt-TIME`` (recorded in
        the manifest's history) and the run starts over. A new run (no manifest before) is removed
        again if opening fails (its folder too, when this call made it).
        """
        self.dir = Path(run_dir)
        spec = json.loads(json.dumps(spec, default=_json_default))
        command = list(sys.argv if command is None else command)
        started = now()
        self._new_folder = make_run_dir(self.dir)
        self.created = not (self.dir / MANIFEST).exists()  # a new run: removed again if it fails empty
        # One writer per run directory; the OS drops the lock when the process dies, even by kill -9.
        self._lock = open(self.dir / LOCK, "w")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise InputError(f"--run-dir {self.dir}: in use by another running sweep") from None
        try:
            self._open(kind, spec, command, started, notes, details, expected_cells, tuple(extendable), force)
        except BaseException:
            self._lock.close()
            if self.created:
                remove_if_empty(self.dir, folder=self._new_folder)
            raise

    def _open(self, kind: str, spec: dict[str, Any], command: list[str], started: str,
              notes: Iterable[str], details: Mapping[str, Any] | None, expected_cells: int | None,
              extendable: tuple[str, ...], force: bool) -> None:
        results = self.dir / RESULTS
        problem = store_problem(results) if results.exists() else ""
        if problem and not force:
            check_store(self.dir, "nothing was recomputed")
        if (self.dir / MANIFEST).exists():
            manifest = read_manifest(self.dir)

            def identity(k: Any, sp: Any) -> dict[str, Any]:
                return {"kind": k, "spec": {a: b for a, b in (sp or {}).items() if a not in extendable}}

            old, new = identity(manifest.get("kind"), manifest.get("spec")), identity(kind, spec)
            if old != new:
                raise InputError(f"--run-dir {self.dir}: holds a different run "
                                 f"({_first_difference(old, new)}); use another --run-dir")
            manifest["spec"] = spec
        else:
            manifest = {"kind": kind, "spec": spec, "created": started, "command": command,
                        "seed": spec.get("seed"), "versions": package_versions(), "git": git_commit(),
                        "history": []}
        manifest["notes"] = list(notes)
        manifest.update(json.loads(json.dumps(dict(details or {}), default=_json_default)))
        if expected_cells is not None:
            manifest["expected_cells"] = expected_cells
        manifest["history"].append({"command": command, "started": started, "finished": None,
                                    "versions": package_versions(), "git": git_commit()})
        if problem:
            manifest["history"][-1]["set_aside"] = f"{_set_aside(results)} ({RESULTS} {problem})"
        self.manifest = manifest
        write_manifest(self.dir, manifest)
        self.con = _connect(self.dir / RESULTS)
        with self.con:
            cols = ", ".join(f'"{k}" {t}' for k, t in BASE_COLUMNS.items())
            self.con.execute(f"CREATE TABLE IF NOT EXISTS results ({cols})")
        self.columns = self._columns()

    def _columns(self) -> set[str]:
        return {row[1] for row in self.con.execute("PRAGMA table_info(results)")}

    def done(self) -> set[str]:
        """The keys of every cell already stored (failed cells included: they are results too)."""
        return {row[0] for row in self.con.execute("SELECT cell FROM results")}

    def write(self, rows: list[Mapping[str, Any]]) -> None:
        """Store rows in one transaction (a row whose cell is already stored is left as it was)."""
        if not rows:
            return
        with self.con:
            for key in dict.fromkeys(k for row in rows for k in row):
                if key not in self.columns:
                    kind = next((_sql_type(r[key]) for r in rows if r.get(key) is not None), "REAL")
                    self.con.execute(f'ALTER TABLE results ADD COLUMN "{key}" {kind}')
                    self.columns.add(key)
            for row in rows:
                keys = list(row)
                values = [None if isinstance(v, float) and math.isnan(v) else v for v in row.values()]
                names = ", ".join(f'"{k}"' for k in keys)
                self.con.execute(f"INSERT OR IGNORE INTO results ({names}) VALUES "
                                 f"({', '.join('?' * len(keys))})", values)

    def finish(self, **summary: Any) -> None:
        """Mark this invocation finished in the manifest, with a few counts, and close the store."""
        self.manifest["history"][-1].update(finished=now(), **summary)
        write_manifest(self.dir, self.manifest)
        self.close()

    def close(self) -> None:
        """Close the database connection and release the directory."""
        self.con.close()
        self._lock.close()

    def abandon(self) -> None:
        """Close after a failure; a run this store started is removed again if no cell was stored."""
        self.close()
        if self.created:
            remove_if_empty(self.dir, folder=self._new_folder)

    def count(self) -> int:
        """How many cells the store holds (every invocation's, failed ones included)."""
        return int(self.con.execute("SELECT COUNT(*) FROM results").fetchone()[0])

    @contextlib.contextmanager
    def running(self, unit: str = "cells") -> Iterator[None]:
        """The block that fills the store: when it raises, the store is closed (``abandon``); a
        Ctrl-C (KeyboardInterrupt, or the ``Interrupted`` of a store filled inside the block, as
        an RL run within a serial collection) becomes ``Interrupted``, whose one line says how
        many rows (``unit``) this store holds and that the same command resumes. A second Ctrl-C
        while closing is ignored."""
        try:
            yield
        except (KeyboardInterrupt, Interrupted):
            with executor.sigint_ignored():
                stored, expected = self.count(), self.manifest.get("expected_cells")
                self.abandon()
            of = f" (of {expected})" if expected is not None else ""
            raise Interrupted(f"interrupted: {stored} {unit} stored{of} in {self.dir}; rerun the same command to "
                              "resume") from None
        except BaseException:
            self.abandon()
            raise


def load(run_dir: str | Path) -> pd.DataFrame:
    """Every stored row of a run as a DataFrame, in cell order (universe, learner, n, replicate,
    restart); ``converged`` is a nullable boolean (missing for failed cells), and every REAL column
    (the metrics) is float even where no fit succeeded. A corrupt store is a ``CorruptStore``
    error."""
    path = Path(run_dir) / RESULTS
    if not path.exists():
        raise InputError(f"{run_dir}: not a run directory (no {RESULTS})")
    check_store(run_dir, "nothing was read")
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=30)
    try:
        df = pd.read_sql_query("SELECT * FROM results", con)
        real = [row[1] for row in con.execute("PRAGMA table_info(results)") if row[2] == "REAL"]
    finally:
        con.close()
    # A REAL column that holds only NULLs (a metric of a run whose every fit failed) stays numeric. A
    # column is typed by the first value it got, so one that was NULL at first and text later (a
    # label that most rows leave empty) is REAL by type yet holds text: it stays as it is.
    numeric = [c for c in real if not df[c].map(lambda v: isinstance(v, str)).any()]
    df[numeric] = df[numeric].astype(float)
    df = df.sort_values(ORDER, kind="stable").reset_index(drop=True)
    df["converged"] = df["converged"].astype("boolean")
    df["error"] = df["error"].fillna("")
    return df


def _counts(path: Path) -> tuple[int, int]:
    """Rows and failed rows of a store (a store with no results table yet counts 0)."""
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=30)
    try:
        total, failed = con.execute("SELECT COUNT(*), SUM(error != '') FROM results").fetchone()
    except sqlite3.OperationalError:
        return 0, 0
    finally:
        con.close()
    return int(total), int(failed or 0)



def __getattr__(name: str) -> Any:
    """``runs.list_runs`` and ``runs.LIST_COLUMNS``, which live in ``listing`` (it reads this module)."""
    if name in ("list_runs", "LIST_COLUMNS"):
        from . import listing

        return getattr(listing, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
