"""The study's results store: one SQLite database per output folder.

Only the client process writes, in one transaction per finished task, so a study
that is killed keeps every finished result and never records one twice. The
database holds the configuration and its hash, the package and dependency
versions, one row per (benchmark, method, run), and the test-window outputs that
the time-history figure needs.
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Iterable, Optional

import numpy as np

from ..errors import ValidationError

DB_NAME = "study.sqlite"
STATUSES = ("planned", "running", "done", "failed")
_DEPENDENCIES = ("momentmatch", "numpy", "scipy", "jax", "jaxlib", "optax", "matplotlib", "rich", "dask", "distributed")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    benchmark TEXT NOT NULL, method TEXT NOT NULL, run INTEGER NOT NULL, seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('planned', 'running', 'done', 'failed')),
    fit REAL, rom_attractive INTEGER, hyperparameters TEXT, wall_seconds REAL, cpu_seconds REAL,
    worker TEXT, error TEXT, warnings TEXT, attempts INTEGER NOT NULL DEFAULT 0, finished_at REAL,
    PRIMARY KEY (benchmark, method, run)
);
CREATE TABLE IF NOT EXISTS outputs (
    benchmark TEXT NOT NULL, method TEXT NOT NULL, run INTEGER NOT NULL, y_hat BLOB NOT NULL,
    PRIMARY KEY (benchmark, method, run)
);
CREATE TABLE IF NOT EXISTS truths (benchmark TEXT PRIMARY KEY, t BLOB NOT NULL, y BLOB NOT NULL);
"""


def dependency_versions() -> dict[str, str]:
    out = {}
    for name in _DEPENDENCIES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def _blob(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype="<f8").tobytes()


def _array(b: bytes, columns: int = 1) -> np.ndarray:
    return np.frombuffer(b, dtype="<f8").reshape(-1, columns) if columns > 1 else np.frombuffer(b, dtype="<f8")


@dataclass
class Row:
    """One (benchmark, method, run) as stored."""

    benchmark: str
    method: str
    run: int
    seed: int
    status: str
    fit: Optional[float]
    rom_attractive: Optional[bool]
    hyperparameters: dict
    wall_seconds: Optional[float]
    cpu_seconds: Optional[float]
    worker: Optional[str]
    error: Optional[str]
    warnings: Optional[str]
    attempts: int


class ResultStore:
    """SQLite store of a study in ``folder/study.sqlite`` (WAL mode)."""

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)
        self.path = self.folder / DB_NAME
        self.folder.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(_SCHEMA)

    @classmethod
    def open_existing(cls, folder: str | os.PathLike) -> "ResultStore":
        """Open the store of a folder that must already hold one."""
        if not (Path(folder) / DB_NAME).exists():
            raise ValidationError(f"DIR: {folder} holds no study ({DB_NAME} not found); run `momentmatch reproduce` first")
        return cls(folder)

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- configuration ------------------------------------------------------------
    def meta(self, key: str) -> Optional[str]:
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else row[0]

    def config(self) -> Optional[dict]:
        text = self.meta("config")
        return None if text is None else json.loads(text)

    def begin_study(self, config: dict, config_hash: str, plan: Iterable[tuple[str, str, int, int]]) -> None:
        """Record the study (or check it is the stored one) and add its planned rows."""
        stored = self.meta("config_hash")
        if stored is not None and stored != config_hash:
            raise ValidationError(
                f"{self.folder}: holds a study with another configuration (hash {stored[:12]}, this one "
                f"{config_hash[:12]}); pass --new to start over (the old database is kept as a backup)"
            )
        with self._db:
            self._db.execute("BEGIN IMMEDIATE")
            if stored is None:
                self._set("config", json.dumps(config, sort_keys=True))
                self._set("config_hash", config_hash)
                self._set("created_at", repr(time.time()))
            self._set("versions", json.dumps(dependency_versions(), sort_keys=True))
            self._db.executemany(
                "INSERT OR IGNORE INTO runs (benchmark, method, run, seed, status) VALUES (?, ?, ?, ?, 'planned')",
                list(plan),
            )

    def _set(self, key: str, value: str) -> None:
        self._db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, value))

    def set_meta(self, key: str, value: str) -> None:
        with self._db:
            self._set(key, value)

    # --- rows -----------------------------------------------------------------------
    def pending(self) -> list[tuple[str, str, int, int]]:
        """Rows still to run: planned, failed (retried), and running ones a killed study left."""
        return self._db.execute(
            "SELECT benchmark, method, run, seed FROM runs WHERE status != 'done' ORDER BY benchmark, method, run"
        ).fetchall()

    def mark_running(self, keys: Iterable[tuple[str, str, int]]) -> None:
        with self._db:
            self._db.executemany(
                "UPDATE runs SET status = 'running', attempts = attempts + 1 WHERE benchmark = ? AND method = ? AND run = ?",
                list(keys),
            )

    def record(self, result, t_test: Optional[np.ndarray], y_test: Optional[np.ndarray]) -> None:
        """Store one finished task (a MethodResult) in a single transaction."""
        with self._db:
            self._db.execute(
                "UPDATE runs SET status = ?, fit = ?, rom_attractive = ?, hyperparameters = ?, wall_seconds = ?, "
                "cpu_seconds = ?, worker = ?, error = ?, warnings = ?, finished_at = ? "
                "WHERE benchmark = ? AND method = ? AND run = ?",
                ("done" if result.status == "ok" else "failed", result.fit,
                 None if result.rom_attractive is None else int(result.rom_attractive),
                 json.dumps(result.hyperparameters, sort_keys=True), result.seconds, result.cpu_seconds,
                 result.worker, result.error or None, result.warnings or None, time.time(),
                 result.benchmark, result.method, result.run),
            )
            if result.y_hat is not None:
                self._db.execute("INSERT OR REPLACE INTO outputs VALUES (?, ?, ?, ?)",
                                 (result.benchmark, result.method, result.run, _blob(result.y_hat[:, 0])))
            if y_test is not None:
                self._db.execute("INSERT OR IGNORE INTO truths VALUES (?, ?, ?)",
                                 (result.benchmark, _blob(t_test), _blob(y_test[:, 0])))

    def rows(self) -> list[Row]:
        cur = self._db.execute(
            "SELECT benchmark, method, run, seed, status, fit, rom_attractive, hyperparameters, wall_seconds, "
            "cpu_seconds, worker, error, warnings, attempts FROM runs ORDER BY benchmark, method, run"
        )
        return [
            Row(b, m, r, s, st, fit, None if att is None else bool(att), json.loads(hp) if hp else {}, wall, cpu,
                worker, err, warn, attempts)
            for (b, m, r, s, st, fit, att, hp, wall, cpu, worker, err, warn, attempts) in cur.fetchall()
        ]

    def counts(self) -> dict[str, int]:
        counts = dict.fromkeys(STATUSES, 0)
        for status, n in self._db.execute("SELECT status, COUNT(*) FROM runs GROUP BY status"):
            counts[status] = n
        return {"planned": sum(counts.values()), "done": counts["done"], "failed": counts["failed"],
                "running": counts["running"], "pending": counts["planned"]}

    def output(self, benchmark: str, method: str, run: int) -> Optional[np.ndarray]:
        row = self._db.execute("SELECT y_hat FROM outputs WHERE benchmark = ? AND method = ? AND run = ?",
                               (benchmark, method, run)).fetchone()
        return None if row is None else _array(row[0])

    def truth(self, benchmark: str) -> Optional[tuple[np.ndarray, np.ndarray]]:
        row = self._db.execute("SELECT t, y FROM truths WHERE benchmark = ?", (benchmark,)).fetchone()
        return None if row is None else (_array(row[0]), _array(row[1]))


def start_over(folder: str | os.PathLike) -> Optional[Path]:
    """Move an existing database aside (``--new``); returns the backup's path, if any."""
    path = Path(folder) / DB_NAME
    if not path.exists():
        return None
    backup = path.with_name(f"{DB_NAME}.{time.strftime('%Y%m%d-%H%M%S')}.bak")
    con = sqlite3.connect(path)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")  # fold the WAL into the file before moving it
    con.close()
    path.rename(backup)
    for suffix in ("-wal", "-shm"):
        Path(f"{path}{suffix}").unlink(missing_ok=True)
    return backup
