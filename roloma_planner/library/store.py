"""The library's embedded database: one SQLite file, one row per planned pose, the trajectory as a compressed
`.npz` blob in the same row (so an entry is written whole, in one transaction, or not at all).

Rows are keyed by `key` (task, objective, rate, parameters and the robot's start offset, rounded): a build
skips keys already present, which is what makes it resumable. Only one process writes (the build's driver);
readers may open the file at any time (WAL journal).
"""
from __future__ import annotations

import json
import os
import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path

from roloma_planner.trajectory import Trajectory

SCHEMA = """
CREATE TABLE IF NOT EXISTS entries (
    id            INTEGER PRIMARY KEY,
    key           TEXT UNIQUE NOT NULL,
    task          TEXT NOT NULL,
    objective     TEXT NOT NULL,
    offset_x      REAL NOT NULL,   -- the robot's start offset from its nominal stance [m, m, deg]
    offset_y      REAL NOT NULL,
    offset_yaw    REAL NOT NULL,
    rel_x         REAL,            -- the task target in the robot's start base frame [m, m, deg] (planar)
    rel_y         REAL,
    rel_yaw       REAL,
    params_json   TEXT NOT NULL,
    success       INTEGER NOT NULL,
    status        TEXT NOT NULL,
    reason        TEXT,
    suf_min       REAL,            -- the paper's SUF over the plan [N]
    suf_mean      REAL,
    suf_exact_min REAL,            -- the exact SUF [N]
    suf_exact_mean REAL,
    checks_json   TEXT,
    solve_s       REAL,
    iterations    INTEGER,
    worker        TEXT,
    code_hash     TEXT NOT NULL,
    config_hash   TEXT NOT NULL,
    created       REAL NOT NULL,
    trajectory    BLOB             -- np.savez_compressed of the Trajectory (NULL for a failed solve)
);
CREATE INDEX IF NOT EXISTS entries_task ON entries (task, objective);
"""

COLUMNS = ("key", "task", "objective", "offset_x", "offset_y", "offset_yaw", "rel_x", "rel_y", "rel_yaw",
           "params_json", "success", "status", "reason", "suf_min", "suf_mean", "suf_exact_min", "suf_exact_mean",
           "checks_json", "solve_s", "iterations", "worker", "code_hash", "config_hash", "created", "trajectory")


def default_db_path() -> Path:
    """`$XDG_DATA_HOME/roloma/library.sqlite`, else `~/.local/share/roloma/library.sqlite`."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "roloma" / "library.sqlite"


def library_path(path: str | Path | None = None) -> Path:
    """The database file: `path`, else config/library.yaml's `db`, else `default_db_path()` (None, "" and
    "default" all mean: not given)."""
    if path and str(path) != "default":
        return Path(path)
    from roloma_planner.library.settings import load_library_settings

    return Path(load_library_settings().db or default_db_path())


def open_existing(path: str | Path | None = None) -> "Library":
    """The library at `library_path(path)`; ValueError if there is none (a lookup must not create an empty one)."""
    p = library_path(path)
    if not p.is_file():
        raise ValueError(f"no library at {p}")
    return Library(p)


@dataclass
class Entry:
    """One row, without its trajectory blob (`Library.trajectory(id)` loads it)."""

    id: int
    key: str
    task: str
    objective: str
    offset: tuple[float, float, float]        # (x [m], y [m], yaw [deg])
    relative: tuple[float, float, float] | None   # target in the start base frame (x [m], y [m], yaw [deg])
    params: dict
    success: bool
    status: str
    reason: str | None
    suf_min: float | None
    suf_mean: float | None
    suf_exact_min: float | None
    suf_exact_mean: float | None
    checks: dict
    solve_s: float | None
    iterations: int | None
    worker: str | None
    code_hash: str
    config_hash: str


class Library:
    """The database at `library_path(path)` (created with its folder if missing)."""

    def __init__(self, path: str | Path | None = None):
        self.path = library_path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=30.0)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.executescript(SCHEMA)

    def close(self) -> None:
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def keys(self) -> set[str]:
        return {k for (k,) in self.db.execute("SELECT key FROM entries")}

    def add(self, row: dict) -> None:
        """Insert one result (a dict with COLUMNS' names; `trajectory` as bytes or None) in one transaction."""
        row = {**row, "created": row.get("created", time.time())}
        with self.db:            # commits, or rolls back on an exception: no half-written entry
            self.db.execute(f"INSERT OR REPLACE INTO entries ({', '.join(COLUMNS)}) VALUES "
                            f"({', '.join('?' * len(COLUMNS))})", [row.get(c) for c in COLUMNS])

    def entries(self, task: str | None = None, objective: str | None = None,
                success: bool | None = None) -> list[Entry]:
        where, args = [], []
        for col, val in (("task", task), ("objective", objective)):
            if val is not None:
                where.append(f"{col} = ?")
                args.append(val)
        if success is not None:
            where.append("success = ?")
            args.append(int(success))
        sql = "SELECT id, " + ", ".join(c for c in COLUMNS if c not in ("trajectory", "created")) + " FROM entries"
        if where:
            sql += " WHERE " + " AND ".join(where)
        return [self._entry(r) for r in self.db.execute(sql + " ORDER BY id", args)]

    def trajectory(self, entry_id: int) -> Trajectory:
        (blob,) = self.db.execute("SELECT trajectory FROM entries WHERE id = ?", (entry_id,)).fetchone()
        if blob is None:
            raise ValueError(f"library entry {entry_id} has no trajectory (its solve failed)")
        return Trajectory.from_bytes(blob, f"library entry {entry_id}")

    @staticmethod
    def _entry(r) -> Entry:
        (i, key, task, objective, ox, oy, oyaw, rx, ry, ryaw, params_json, success, status, reason, smin, smean,
         emin, emean, checks_json, solve_s, iterations, worker, code_hash, config_hash) = r
        return Entry(i, key, task, objective, (ox, oy, oyaw), None if rx is None else (rx, ry, ryaw),
                     json.loads(params_json), bool(success), status, reason, smin, smean, emin, emean,
                     json.loads(checks_json) if checks_json else {}, solve_s, iterations, worker, code_hash,
                     config_hash)
