"""The durable, resumable results store: one SQLite file per run.

Why SQLite (stdlib ``sqlite3``) rather than a Parquet dataset: every chunk of trials is written in
one transaction together with its row in ``chunks``, so a run killed at any moment — even by
SIGKILL in the middle of a write — leaves either the whole chunk or none of it (the rollback
journal), and ``--resume`` simply runs the chunks that are not in ``chunks``. Trials are keyed by
``(point, trial)``, so nothing can be counted twice. It needs no extra dependency, one process
(the coordinator) writes while workers only compute, and pandas reads it directly::

    import sqlite3, pandas as pd
    con = sqlite3.connect("out/results.sqlite")
    df = pd.read_sql("SELECT * FROM trials WHERE point = 0", con)
    df.groupby("cause").size()

Tables: ``meta(key, value)`` (the run's ``settings``, see :class:`ResultStore`), ``points(point, parameters)``,
``chunks(point, chunk, start, stop, checksum)`` and ``trials`` with one row per trial (columns in
:data:`TRIAL_COLUMNS`).

A store is data a user can edit, replace or link. So each chunk carries the SHA-256 of its rows as
written (:func:`chunk_checksum`), and resuming checks every chunk against it first: a store whose
rows were edited, deleted or added, or whose numbers were replaced by text, is refused (a
:class:`~fieldassembly.errors.StoreError`), never resumed into a wrong summary. The store and its
journal must be regular files with one name (no symbolic or hard link that would write elsewhere),
and a write that fails (a full disk, a file size limit) is a StoreError that keeps the finished chunks.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import stat
from pathlib import Path

import numpy as np

from fieldassembly.errors import StoreError
from fieldassembly.interrupts import deferred_signals

__all__ = ["ResultStore", "TRIAL_COLUMNS", "chunk_checksum", "check_store_file"]

TRIAL_COLUMNS = (
    "success", "cause", "position_error", "orientation_error", "inserted_position_error",
    "inserted_orientation_error", "violated", "overlapped", "overlap_area", "exact",
    "final_x1", "final_y1", "final_theta1", "final_x2", "final_y2", "final_theta2",
    "push_x1", "push_y1", "push_theta1",
    "start_x1", "start_y1", "start_theta1", "start_x2", "start_y2", "start_theta2",
    "sensed_theta1", "sensed_theta2", "gain_radial", "gain_curl", "gain_push", "damping",
    "contact", "contact_state", "penetration", "first_contact", "corrections", "correction_time",
    "push_angle", "push_jitter",
)

TEXT_COLUMNS = ("cause", "contact_state")

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS points (point INTEGER PRIMARY KEY, parameters TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS chunks (point INTEGER NOT NULL, chunk INTEGER NOT NULL, start INTEGER NOT NULL,
                                   stop INTEGER NOT NULL, checksum TEXT NOT NULL, PRIMARY KEY (point, chunk));
CREATE TABLE IF NOT EXISTS trials (point INTEGER NOT NULL, trial INTEGER NOT NULL,
    {", ".join(f"{c} {'TEXT' if c in TEXT_COLUMNS else 'REAL'}" for c in TRIAL_COLUMNS)},
    PRIMARY KEY (point, trial));
"""


def chunk_checksum(rows: list[tuple]) -> str:
    """SHA-256 of a chunk's rows ``(point, trial, *TRIAL_COLUMNS)``, in trial order, as SQLite gives them back."""
    digest = hashlib.sha256()
    for row in rows:
        digest.update(repr(row).encode())
    return digest.hexdigest()


def check_store_file(path: str | Path) -> None:
    """Refuse a store, or its journal, that is not a regular file with one name.

    Raises
    ------
    StoreError
        A symbolic link (writing would go wherever it points), a hard link (another name would
        change too), a folder or a special file.
    """
    for name in (Path(path), Path(f"{path}-journal")):
        try:
            info = os.lstat(name)
        except FileNotFoundError:
            continue
        except OSError as exc:
            raise StoreError(f"{name}: cannot read the result store ({exc.strerror or exc})") from None
        if stat.S_ISLNK(info.st_mode):
            raise StoreError(f"{name}: is a symbolic link; a result store is never written through a link (replace "
                             "it by the store itself, or start a new run in another --out)")
        if not stat.S_ISREG(info.st_mode):
            raise StoreError(f"{name}: is not a regular file; expected this run's result store")
        if info.st_nlink > 1:
            raise StoreError(f"{name}: has {info.st_nlink} names (hard links); writing it would change the others "
                             "too (copy it instead, or start a new run in another --out)")


def _differences(stored: dict, wanted: dict, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two settings mappings."""
    out = []
    for key in sorted(set(stored) | set(wanted)):
        a, b = stored.get(key), wanted.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}")
    return out


class ResultStore:
    """A run's SQLite store. Only the coordinating process writes to it.

    Parameters
    ----------
    path : path
        The SQLite file.
    settings : dict
        Everything that decides the run's trials and their chunking (scenario, Monte Carlo spec
        including trials and chunk size, grid, package version). It is stored with the results; a
        resumed run must bring exactly the same settings, or it is refused with the keys that differ.
    resume : bool
        Continue the run stored at ``path`` (which must exist) instead of starting a new one (which
        must not).
    """

    def __init__(self, path: str | Path, settings: dict, resume: bool):
        self.path = Path(path)
        check_store_file(self.path)
        exists = os.path.lexists(self.path)
        if exists and not resume:
            raise StoreError(f"--out: {self.path} already holds results; pass --resume to continue that run "
                             "or choose another --out")
        if resume and not exists:
            raise StoreError(f"--resume: there is no run to resume at {self.path}")
        text = json.dumps(settings, sort_keys=True)
        if resume:
            stored = self.read_settings(self.path)
            if stored != json.loads(text):
                keys = _differences(stored, json.loads(text))
                raise StoreError(f"--resume: {self.path} holds a run with other settings ({', '.join(keys[:6])}"
                                 f"{' …' if len(keys) > 6 else ''} differ); resume with the same scenario and "
                                 "options, or start a new run in another --out")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            # A new store gets its tables and settings in one transaction, with signals held: a stop between
            # the file's creation and its settings would leave a store that neither --resume nor --overwrite
            # accepts (it appears as soon as the run starts).
            with deferred_signals():
                self.con = sqlite3.connect(self.path, timeout=60.0)
                self.con.execute("PRAGMA journal_mode=DELETE")
                self.con.execute("PRAGMA synchronous=FULL")
                if not resume:
                    with self.con:
                        self.con.execute("BEGIN")
                        for statement in filter(str.strip, _SCHEMA.split(";")):
                            self.con.execute(statement)
                        self.con.execute("INSERT OR REPLACE INTO meta VALUES ('settings', ?)", (text,))
            if resume:
                columns = {r[1] for r in self.con.execute("PRAGMA table_info(chunks)")}
                if "checksum" not in columns:
                    self.con.close()
                    raise StoreError(f"--resume: {self.path} has no chunk checksums (written by an earlier version); "
                                     "start a new run in another --out")
                stored = {r[1] for r in self.con.execute("PRAGMA table_info(trials)")}
                missing = [c for c in TRIAL_COLUMNS if c not in stored]
                if missing:
                    self.con.close()
                    raise StoreError(f"--resume: {self.path} has no {', '.join(missing[:4])} column (written by an "
                                     "earlier version); start a new run in another --out")
                self.verify()   # before anything is written
                self.con.executescript(_SCHEMA)
        except sqlite3.Error as exc:
            raise self._failed("create", exc) from None
        except StoreError:
            self.con.close()
            raise

    def _failed(self, doing: str, exc: sqlite3.Error) -> StoreError:
        return StoreError(f"{self.path}: cannot {doing} the result store ({exc}); the chunks finished so far are "
                          "kept: make room (disk space, file size limit) and run the same command with --resume")

    def verify(self) -> None:
        """Check every stored chunk against its checksum, and that no trial lies outside a chunk.

        Raises
        ------
        StoreError
            A row edited, deleted or added since it was written, or a value of the wrong type.
        """
        where = f"--resume: {self.path}"
        try:
            chunks = self.con.execute("SELECT point, chunk, start, stop, checksum FROM chunks ORDER BY point, chunk")
            expected: dict[int, int] = {}
            for point, chunk, start, stop, checksum in chunks.fetchall():
                rows = self.con.execute("SELECT * FROM trials WHERE point = ? AND trial >= ? AND trial < ? "
                                        "ORDER BY trial", (point, start, stop)).fetchall()
                if len(rows) != stop - start or chunk_checksum(rows) != checksum:
                    raise StoreError(f"{where}: chunk {chunk} of point {point} (trials {start}..{stop - 1}) does not "
                                     "match its checksum: the store was edited; start a new run in another --out")
                expected[point] = expected.get(point, 0) + stop - start
            counts = dict(self.con.execute("SELECT point, COUNT(*) FROM trials GROUP BY point").fetchall())
        except sqlite3.Error as exc:
            raise StoreError(f"{where}: is not a readable result store ({exc})") from None
        for point, n in counts.items():
            if n != expected.get(point, 0):
                raise StoreError(f"{where}: point {point} holds {n} trials, its chunks {expected.get(point, 0)}: the "
                                 "store was edited; start a new run in another --out")

    @staticmethod
    def read_settings(path: str | Path) -> dict:
        """The settings a store was created with (read-only; raises StoreError if it is not a store)."""
        path = Path(path)
        try:
            con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=60.0)
            try:
                row = con.execute("SELECT value FROM meta WHERE key = 'settings'").fetchone()
            finally:
                con.close()
        except sqlite3.Error as exc:
            raise StoreError(f"--resume: {path} is not a result store of this version ({exc})") from None
        if row is None:
            raise StoreError(f"--resume: {path} holds no run settings (written by another version); start a new "
                             "run in another --out")
        return json.loads(row[0])

    def set_point(self, point: int, parameters: dict) -> None:
        with self.con:
            self.con.execute("INSERT OR REPLACE INTO points VALUES (?, ?)", (point, json.dumps(parameters)))

    def done_chunks(self, point: int) -> set[int]:
        return {r[0] for r in self.con.execute("SELECT chunk FROM chunks WHERE point = ?", (point,))}

    def write_chunk(self, point: int, chunk: int, start: int, stop: int, rows: dict) -> bool:
        """Write one chunk's rows and mark it done, in one transaction. False if it was already done."""
        n = stop - start
        trial = np.asarray(rows["trial"], dtype=int)
        if len(trial) != n:
            raise StoreError(f"chunk {chunk}: expected {n} rows, got {len(trial)}")
        # a column at a time (the same Python floats and strings as element by element, 5x faster)
        columns = [[str(v) for v in rows[c]] if c in TEXT_COLUMNS else np.asarray(rows[c], dtype=float).tolist()
                   for c in TRIAL_COLUMNS]
        values = list(zip([point] * n, trial.tolist(), *columns))
        try:
            with self.con:
                if self.con.execute("SELECT 1 FROM chunks WHERE point = ? AND chunk = ?", (point, chunk)).fetchone():
                    return False
                self.con.executemany(
                    f"INSERT INTO trials VALUES ({', '.join(['?'] * (2 + len(TRIAL_COLUMNS)))})", values)
                # the checksum of the rows as SQLite gives them back (it stores -0.0 as 0.0, NaN as NULL)
                stored = self.con.execute("SELECT * FROM trials WHERE point = ? AND trial >= ? AND trial < ? "
                                          "ORDER BY trial", (point, start, stop)).fetchall()
                self.con.execute("INSERT INTO chunks VALUES (?, ?, ?, ?, ?)",
                                 (point, chunk, start, stop, chunk_checksum(stored)))
        except sqlite3.IntegrityError as exc:
            raise StoreError(f"{self.path}: chunk {chunk} of point {point} collides with trials already stored "
                             f"({exc}); the store was edited; start a new run in another --out") from None
        except sqlite3.Error as exc:
            raise self._failed("write", exc) from None
        return True

    def read(self, point: int = 0, columns: tuple[str, ...] = TRIAL_COLUMNS) -> dict[str, np.ndarray]:
        """Stored trials of a point, ordered by trial index, one numpy array per column.

        Columns are read one at a time into arrays, so reading a few columns of 10^6 trials takes
        a few times 8 MB, not a Python object per value.
        """
        unknown = sorted(set(columns) - set(TRIAL_COLUMNS))
        if unknown:
            raise StoreError(f"unknown trial columns {unknown}; expected some of {TRIAL_COLUMNS}")
        n = self.count(point)
        out = {"trial": self._column("trial", point, n, int)}
        for c in columns:
            out[c] = self._column(c, point, n, object if c in TEXT_COLUMNS else float)
        return out

    def _column(self, name: str, point: int, n: int, dtype) -> np.ndarray:
        try:
            cur = self.con.execute(f"SELECT {name} FROM trials WHERE point = ? ORDER BY trial", (point,))
            if dtype is object:
                return np.array([r[0] for r in cur], dtype=object)
            return np.fromiter((r[0] for r in cur), dtype=dtype, count=n)
        except (ValueError, TypeError):
            raise StoreError(f"{self.path}: column {name} of point {point} holds a value that is not a number: the "
                             "store was edited; start a new run in another --out") from None
        except sqlite3.Error as exc:
            raise StoreError(f"{self.path}: cannot read the result store ({exc})") from None

    def count(self, point: int = 0) -> int:
        return int(self.con.execute("SELECT COUNT(*) FROM trials WHERE point = ?", (point,)).fetchone()[0])

    def close(self) -> None:
        self.con.close()
