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

Tables: ``meta(key, value)`` (the run's ``settings``, see :class:`ResultStore`), ``points(point, parameters)``, ``chunks(point, chunk, start, stop)``
and ``trials`` with one row per trial (columns in :data:`TRIAL_COLUMNS`).
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np

from fieldassembly.errors import StoreError

__all__ = ["ResultStore", "TRIAL_COLUMNS"]

TRIAL_COLUMNS = (
    "success", "cause", "position_error", "orientation_error", "inserted_position_error",
    "inserted_orientation_error", "violated", "overlapped", "overlap_area", "exact",
    "final_x1", "final_y1", "final_theta1", "final_x2", "final_y2", "final_theta2",
    "push_x1", "push_y1", "push_theta1",
    "start_x1", "start_y1", "start_theta1", "start_x2", "start_y2", "start_theta2",
    "sensed_theta1", "sensed_theta2", "gain_radial", "gain_curl", "gain_push", "damping",
    "contact", "contact_state", "penetration", "first_contact", "corrections", "correction_time",
)

TEXT_COLUMNS = ("cause", "contact_state")

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS points (point INTEGER PRIMARY KEY, parameters TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS chunks (point INTEGER NOT NULL, chunk INTEGER NOT NULL, start INTEGER NOT NULL,
                                   stop INTEGER NOT NULL, PRIMARY KEY (point, chunk));
CREATE TABLE IF NOT EXISTS trials (point INTEGER NOT NULL, trial INTEGER NOT NULL,
    {", ".join(f"{c} {'TEXT' if c in TEXT_COLUMNS else 'REAL'}" for c in TRIAL_COLUMNS)},
    PRIMARY KEY (point, trial));
"""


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
        exists = self.path.exists()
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
        self.con = sqlite3.connect(self.path, timeout=60.0)
        self.con.execute("PRAGMA journal_mode=DELETE")
        self.con.execute("PRAGMA synchronous=FULL")
        self.con.executescript(_SCHEMA)
        if not resume:
            with self.con:
                self.con.execute("INSERT OR REPLACE INTO meta VALUES ('settings', ?)", (text,))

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

    def set_meta(self, key: str, value) -> None:
        with self.con:
            self.con.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, json.dumps(value)))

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
            raise ValueError(f"chunk {chunk}: expected {n} rows, got {len(trial)}")
        values = [
            (point, int(trial[i]), *[(str(rows[c][i]) if c in TEXT_COLUMNS else float(rows[c][i])) for c in TRIAL_COLUMNS])
            for i in range(n)
        ]
        with self.con:
            if self.con.execute("SELECT 1 FROM chunks WHERE point = ? AND chunk = ?", (point, chunk)).fetchone():
                return False
            self.con.executemany(
                f"INSERT INTO trials VALUES ({', '.join(['?'] * (2 + len(TRIAL_COLUMNS)))})", values)
            self.con.execute("INSERT INTO chunks VALUES (?, ?, ?, ?)", (point, chunk, start, stop))
        return True

    def read(self, point: int = 0, columns: tuple[str, ...] = TRIAL_COLUMNS) -> dict[str, np.ndarray]:
        """Stored trials of a point, ordered by trial index, one numpy array per column.

        Columns are read one at a time into arrays, so reading a few columns of 10^6 trials takes
        a few times 8 MB, not a Python object per value.
        """
        unknown = sorted(set(columns) - set(TRIAL_COLUMNS))
        if unknown:
            raise ValueError(f"unknown trial columns {unknown}; expected some of {TRIAL_COLUMNS}")
        n = self.count(point)
        out = {"trial": self._column("trial", point, n, int)}
        for c in columns:
            out[c] = self._column(c, point, n, object if c in TEXT_COLUMNS else float)
        return out

    def _column(self, name: str, point: int, n: int, dtype) -> np.ndarray:
        cur = self.con.execute(f"SELECT {name} FROM trials WHERE point = ? ORDER BY trial", (point,))
        if dtype is object:
            return np.array([r[0] for r in cur], dtype=object)
        return np.fromiter((r[0] for r in cur), dtype=dtype, count=n)

    def count(self, point: int = 0) -> int:
        return int(self.con.execute("SELECT COUNT(*) FROM trials WHERE point = ?", (point,)).fetchone()[0])

    def close(self) -> None:
        self.con.close()
