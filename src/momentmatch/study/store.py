"""The study's results store: one SQLite database per output folder.

Only the client process writes, in one transaction per finished task, so a study
that is killed keeps every finished result and never records one twice. The
database holds the configuration and its hash, the package and dependency
versions, one :class:`~.records.TaskRecord` per (benchmark, method, run), and
the test-window outputs that the time-history figure needs.
"""

from __future__ import annotations

import json
import os
import platform
import sqlite3
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Iterable, Optional

import numpy as np

from ..errors import StudyNotFound, ValidationError
from .records import COLUMNS, STATUSES, TaskRecord, column_sql, create_table_sql, from_sql, to_sql

DB_NAME = "study.sqlite"

#: Version of the database layout. 1: before the record had one definition (no
#: ``schema_version`` in ``meta``); 2: the ``runs`` table derives from TaskRecord; 3: adds
#: the ``tuner`` column; 4: adds ``outside_share``; 5: ``hyperparameters`` holds the estimator's
#: ``best_params_``, so M1's ``degree`` is the one the fit chose. Before 5 it was the degree asked
#: for, and the chosen one cannot be recovered: migration sets it to null (unknown); 6: adds
#: ``floquet_radius`` and ``designed_floquet_radius``; 7: ``band_coverage``, ``band_reliability`` and
#: ``std_per_error`` (null in the records of an older store).
SCHEMA_VERSION = 7

_DEPENDENCIES = ("momentmatch", "numpy", "scipy", "jax", "jaxlib", "optax", "matplotlib", "rich", "dask", "distributed")

_TABLES = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
{create_table_sql("runs")};
CREATE TABLE IF NOT EXISTS outputs (
    benchmark TEXT NOT NULL, method TEXT NOT NULL, run INTEGER NOT NULL, y_hat BLOB NOT NULL,
    PRIMARY KEY (benchmark, method, run)
);
CREATE TABLE IF NOT EXISTS truths (benchmark TEXT PRIMARY KEY, t BLOB NOT NULL, y BLOB NOT NULL);
"""

_KEY = "benchmark = ? AND method = ? AND run = ?"


def dependency_versions() -> dict[str, str]:
    out = {}
    for name in _DEPENDENCIES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def machine() -> dict[str, object]:
    """This machine, for a study's provenance: CPU model, cores, platform and Python."""
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), cpu)
    except OSError:  # not Linux
        pass
    return {"cpu": cpu or "unknown", "cores": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version()}


def _blob(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype="<f8").tobytes()


def _array(b: bytes) -> np.ndarray:
    return np.frombuffer(b, dtype="<f8")


class StudyMismatchError(ValidationError):
    """The folder holds a study with another configuration.

    Attributes
    ----------
    folder : Path
    stored_hash, new_hash : str
        The configuration hashes of the stored study and of the one asked for.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from momentmatch.study import StudyConfig, run_study
    >>> config = StudyConfig(name="tiny", runs=2, seed=0, benchmarks=("s2",), methods={"m1": {}})
    >>> folder = tempfile.TemporaryDirectory()
    >>> from momentmatch.study import StudyMismatchError
    >>> _ = run_study(config, Path(folder.name) / "tiny", workers=1)
    >>> other = StudyConfig(name="tiny", runs=3, seed=0, benchmarks=("s2",), methods={"m1": {}})
    >>> try:
    ...     run_study(other, Path(folder.name) / "tiny", workers=1)
    ... except StudyMismatchError as exc:
    ...     print(exc.loc, exc.stored_hash == config.hash, exc.new_hash == other.hash)
    ('out',) True True
    >>> folder.cleanup()
    """

    def __init__(self, folder: Path, stored_hash: str, new_hash: str, loc="folder",
                 advice: str = "; start_over(folder) moves it aside", settings=None):
        super().__init__(loc, f"{folder} holds a study with another configuration (hash {stored_hash[:12]}, "
                         f"this one {new_hash[:12]})", advice=advice, settings=settings)
        self.folder, self.stored_hash, self.new_hash = folder, stored_hash, new_hash


class ResultStore:
    """SQLite store of a study in ``folder/study.sqlite`` (WAL mode).

    A database of an older layout is migrated when that only adds columns;
    anything else (a newer layout, columns this version does not know) is refused.
    """

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)
        self.path = self.folder / DB_NAME
        if self.folder.exists() and not self.folder.is_dir():
            raise ValidationError("folder", f"{self.folder} is a file; expected a folder for the study")
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValidationError("folder", f"cannot create {self.folder}: {exc.strerror}") from exc
        self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        try:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._check_schema()
            self._db.executescript(_TABLES)
            self._set("schema_version", str(SCHEMA_VERSION))
        except BaseException:
            self._db.close()
            raise

    def _check_schema(self) -> None:
        """Migrate or refuse an existing database whose layout is not this version's."""
        tables = {row[0] for row in self._db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if "runs" not in tables:
            return
        stored = None
        if "meta" in tables:
            row = self._db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
            stored = int(row[0]) if row else 1
        columns = [row[1] for row in self._db.execute("PRAGMA table_info(runs)")]
        unknown = sorted(set(columns) - set(COLUMNS))
        if (stored or 1) > SCHEMA_VERSION or unknown:
            raise ValidationError(
                "folder", f"{self.path} was written by another momentmatch version (schema {stored or 1}"
                f"{', columns ' + ', '.join(unknown) if unknown else ''}); this version reads schema "
                f"{SCHEMA_VERSION}. Open it with the version that wrote it, or start the study in a new folder"
            )
        with self._db:
            self._db.execute("BEGIN IMMEDIATE")
            for name in COLUMNS:
                if name not in columns:
                    self._db.execute(f"ALTER TABLE runs ADD COLUMN {column_sql(name).replace(' NOT NULL', '')}")
            if (stored or 1) < 5:
                self._forget_requested_degrees()

    def _forget_requested_degrees(self) -> None:
        """Schema 5: an M1 record's ``degree`` before it was the requested degree, not the chosen one; mark it unknown."""
        rows = self._db.execute("SELECT benchmark, method, run, hyperparameters FROM runs WHERE method = 'm1' "
                                "AND hyperparameters IS NOT NULL").fetchall()
        for *key, text in rows:
            learned = json.loads(text)
            if isinstance(learned, dict) and learned.get("degree") is not None:
                learned["degree"] = None
                self._db.execute(f"UPDATE runs SET hyperparameters = ? WHERE {_KEY}",
                                 (json.dumps(learned, sort_keys=True), *key))

    @classmethod
    def open_existing(cls, folder: str | os.PathLike) -> "ResultStore":
        """Open the store of a folder that must already hold one.

        Raises
        ------
        StudyNotFound
            If the folder holds no store.
        """
        if not (Path(folder) / DB_NAME).exists():
            raise StudyNotFound(f"{folder} holds no study ({DB_NAME} not found)", folder=os.fspath(folder))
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
        """Record the study (or check it is the stored one) and add its planned rows.

        Raises
        ------
        StudyMismatchError
            If the folder holds a study with another configuration.
        """
        stored = self.meta("config_hash")
        if stored is not None and stored != config_hash:
            raise StudyMismatchError(self.folder, stored, config_hash)
        with self._db:
            self._db.execute("BEGIN IMMEDIATE")
            if stored is None:
                self._set("config", json.dumps(config, sort_keys=True))
                self._set("config_hash", config_hash)
                self._set("created_at", repr(time.time()))
            self._set("versions", json.dumps(dependency_versions(), sort_keys=True))
            # Every machine and set of versions that ran part of the study, in the order they came.
            here = {**machine(), "versions": dependency_versions()}
            machines = json.loads(self.meta("machines") or "[]")
            if not machines or machines[-1] != here:
                self._set("machines", json.dumps(machines + [here], sort_keys=True))
            self._db.executemany(
                "INSERT OR IGNORE INTO runs (benchmark, method, run, seed, status) VALUES (?, ?, ?, ?, 'planned')",
                list(plan),
            )

    def _set(self, key: str, value: str) -> None:
        self._db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, value))

    def set_meta(self, key: str, value: str) -> None:
        with self._db:
            self._set(key, value)

    # --- records ------------------------------------------------------------------
    def pending(self) -> list[tuple[str, str, int, int]]:
        """Rows still to run: planned, failed (retried), and running ones a killed study left."""
        return self._db.execute(
            "SELECT benchmark, method, run, seed FROM runs WHERE status != 'done' ORDER BY benchmark, method, run"
        ).fetchall()

    def mark_running(self, keys: Iterable[tuple[str, str, int]]) -> None:
        with self._db:
            self._db.executemany(f"UPDATE runs SET status = 'running', attempts = attempts + 1 WHERE {_KEY}",
                                 list(keys))

    def release(self, keys: Iterable[tuple[str, str, int]]) -> None:
        """Put tasks marked running back to planned: a session that stops early leaves none behind."""
        with self._db:
            self._db.executemany(f"UPDATE runs SET status = 'planned' WHERE status = 'running' AND {_KEY}",
                                 list(keys))

    def record(self, record: TaskRecord, y_hat: Optional[np.ndarray] = None, t_test: Optional[np.ndarray] = None,
               y_test: Optional[np.ndarray] = None, restarts: int = 0) -> None:
        """Store one finished task in a single transaction.

        Its attempts count stays the store's (one a session that ran it), plus
        ``restarts``: the times a worker started it again in this session.
        """
        if record.status not in STATUSES:
            raise ValidationError("status", f"expected one of {', '.join(STATUSES)}, got {record.status!r}")
        with self._db:
            # The connection autocommits (isolation_level=None): BEGIN makes the task one transaction.
            self._db.execute("BEGIN IMMEDIATE")
            self._update(record, keep_attempts=True)
            if restarts:
                self._db.execute(f"UPDATE runs SET attempts = attempts + ? WHERE {_KEY}", (int(restarts), *record.key))
            self._insert_output(record.key, y_hat, t_test, y_test)

    def _insert_output(self, key, y_hat, t_test, y_test) -> None:
        if y_hat is not None:
            self._db.execute("INSERT OR REPLACE INTO outputs VALUES (?, ?, ?, ?)", (*key, _blob(y_hat[:, 0])))
        if y_test is not None:
            self._db.execute("INSERT OR IGNORE INTO truths VALUES (?, ?, ?)", (key[0], _blob(t_test), _blob(y_test[:, 0])))

    def _update(self, record: TaskRecord, keep_attempts: bool, unless_done: bool = False) -> None:
        values = dict(zip(COLUMNS, to_sql(record)))
        updated = [c for c in COLUMNS if c not in ("benchmark", "method", "run") and not (keep_attempts and c == "attempts")]
        guard = " AND status != 'done'" if unless_done else ""
        self._db.execute(f"UPDATE runs SET {', '.join(f'{c} = ?' for c in updated)} WHERE {_KEY}{guard}",
                         [values[c] for c in updated] + list(record.key))

    def import_records(self, records: Iterable[tuple[int, TaskRecord]], source: str) -> tuple[int, int]:
        """Take the finished records of another copy of this study (``fits.csv``) as its results.

        ``records`` are ``(line, record)`` pairs (:func:`~.records.read_fits_csv`). A
        done or failed record fills its task, in one transaction; a task this store
        already holds as done keeps its own record (a finished result is never
        replaced), and planned or running records, which are no results, are
        passed over. The imported tasks have no stored outputs.

        Returns
        -------
        (int, int)
            The records taken, and those passed over because the store had the task done.

        Raises
        ------
        ValidationError
            On ``records`` (nothing taken) if a record is of a task that is not in
            this study or there twice, has another seed, is done without a Fit or
            failed with one, has a Fit above 1, or a negative count of attempts.
        """
        records = list(records)
        with self._db:
            self._db.execute("BEGIN IMMEDIATE")  # the statuses read are those the updates see
            tasks = {tuple(row[:3]): (row[3], row[4])
                     for row in self._db.execute("SELECT benchmark, method, run, seed, status FROM runs")}
            take, kept = self._checked_imports(records, tasks, source)
            for r in take:
                self._update(r, keep_attempts=False, unless_done=True)
        return len(take), kept

    @staticmethod
    def _checked_imports(records, tasks: dict, source: str) -> tuple[list[TaskRecord], int]:
        """The records to take, and how many are passed over as done here; raise on one that cannot be this study's."""
        take, kept, seen = [], 0, {}
        for line, r in records:
            where = f"{source}, line {line}: {r.benchmark} {r.method} run {r.run}"
            if r.key in seen:
                raise ValidationError("records", f"{where} is there twice, on lines {seen[r.key]} and {line}; expected "
                                      "one record per task")
            seen[r.key] = line
            if r.status not in ("done", "failed"):
                continue
            if r.key not in tasks:
                raise ValidationError("records", f"{where} is not a task of this study")
            seed, status = tasks[r.key]
            if r.seed != seed:
                raise ValidationError("records", f"{where} has seed {r.seed}, but this study's is {seed}: another "
                                      "study's record")
            if r.status == "done" and r.fit is None:
                raise ValidationError("records", f"{where} is done but has no Fit; expected a Fit, or the status "
                                      "failed")
            if r.status == "failed" and r.fit is not None:
                raise ValidationError("records", f"{where} failed but has a Fit ({r.fit!r}); expected none")
            if r.fit is not None and r.fit > 1.0:
                raise ValidationError("records", f"{where} has Fit {r.fit!r}; expected at most 1, as (17) is")
            if r.attempts < 0:
                raise ValidationError("records", f"{where} has {r.attempts} attempts; expected a count >= 0")
            if status == "done":
                kept += 1
            else:
                take.append(r)
        return take, kept

    def add_recomputed(self, key: tuple[str, str, int], verdict: dict, y_hat: Optional[np.ndarray] = None,
                       t_test: Optional[np.ndarray] = None, y_test: Optional[np.ndarray] = None) -> None:
        """Keep what computing a finished task again gave: ``verdict`` (JSON-ready) and its output, if it ran.

        The verdicts stay in the store (:meth:`recomputed`), so a later report still
        says whether each recomputed Fit equalled its record.
        """
        with self._db:
            self._db.execute("BEGIN IMMEDIATE")
            self._insert_output(key, y_hat, t_test, y_test)
            verdicts = json.loads(self.meta("recomputed") or "{}")
            verdicts["|".join(map(str, key))] = verdict
            self._set("recomputed", json.dumps(verdicts, sort_keys=True))

    def recomputed(self) -> dict[tuple[str, str, int], dict]:
        """The verdicts of :meth:`add_recomputed`, by task."""
        out = {}
        for name, verdict in json.loads(self.meta("recomputed") or "{}").items():
            benchmark, method, run = name.rsplit("|", 2)
            out[benchmark, method, int(run)] = verdict
        return out

    def rows(self) -> list[TaskRecord]:
        cur = self._db.execute(f"SELECT {', '.join(COLUMNS)} FROM runs ORDER BY benchmark, method, run")
        return [from_sql(values) for values in cur.fetchall()]

    def counts(self) -> dict[str, int]:
        counts = dict.fromkeys(STATUSES, 0)
        for status, n in self._db.execute("SELECT status, COUNT(*) FROM runs GROUP BY status"):
            counts[status] = n
        return {"total": sum(counts.values()), "done": counts["done"], "failed": counts["failed"],
                "running": counts["running"], "pending": counts["planned"]}

    def output(self, benchmark: str, method: str, run: int) -> Optional[np.ndarray]:
        row = self._db.execute(f"SELECT y_hat FROM outputs WHERE {_KEY}", (benchmark, method, run)).fetchone()
        return None if row is None else _array(row[0])

    def truth(self, benchmark: str) -> Optional[tuple[np.ndarray, np.ndarray]]:
        row = self._db.execute("SELECT t, y FROM truths WHERE benchmark = ?", (benchmark,)).fetchone()
        return None if row is None else (_array(row[0]), _array(row[1]))


def start_over(folder: str | os.PathLike) -> Optional[Path]:
    """Move an existing database aside; returns the backup's path, if any."""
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
