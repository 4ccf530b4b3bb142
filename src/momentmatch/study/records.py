"""The one definition of a study's record: one (benchmark, method, run).

A task returns a :class:`TaskRecord`, the store keeps it in the ``runs`` table,
and ``fits.csv`` has one column per field. The table's schema and the CSV
columns derive from the dataclass fields below, so a field added here reaches
all three.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, fields
from typing import Any, Optional

from ..csv_io import read_csv_rows
from ..errors import ValidationError

#: Life cycle of a record: planned -> running -> done or failed (a failed one is retried).
STATUSES = ("planned", "running", "done", "failed")


def _column(sql: str, kind: str, **options) -> Any:
    """A record field stored as SQL type ``sql``; ``kind`` says how it converts (text, int, real, bool, json)."""
    return field(metadata={"sql": sql, "kind": kind}, **options)


@dataclass
class TaskRecord:
    """The outcome of one (benchmark, method, run) of a study.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from momentmatch.study import StudyConfig, run_study
    >>> config = StudyConfig(name="tiny", runs=2, seed=0, benchmarks=("s2",), methods={"m1": {}})
    >>> folder = tempfile.TemporaryDirectory()
    >>> record = run_study(config, Path(folder.name) / "tiny", workers=1).records[0]
    >>> record.benchmark, record.method, record.run, record.status, record.attempts
    ('s2', 'm1', 0, 'done', 1)
    >>> bool(record.fit > 0.9), "degree" in record.hyperparameters
    (True, True)
    >>> folder.cleanup()
    """

    benchmark: str = _column("TEXT NOT NULL", "text")
    method: str = _column("TEXT NOT NULL", "text")
    run: int = _column("INTEGER NOT NULL", "int")
    seed: int = _column("INTEGER NOT NULL", "int")
    status: str = _column(f"TEXT NOT NULL CHECK (status IN {STATUSES})", "text", default="planned")
    fit: Optional[float] = _column("REAL", "real", default=None)
    rom_attractive: Optional[bool] = _column("INTEGER", "bool", default=None)
    #: The fitted estimator's ``best_params_``: what the fit chose (M1's degree and terms, M2's sigma and
    #: gamma, M3/M4's hyperparameters, tuner, ensemble size and splits).
    hyperparameters: dict = _column("TEXT", "json", default_factory=dict)
    wall_seconds: Optional[float] = _column("REAL", "real", default=None)
    cpu_seconds: Optional[float] = _column("REAL", "real", default=None)
    worker: str = _column("TEXT", "text", default="")
    attempts: int = _column("INTEGER NOT NULL DEFAULT 0", "int", default=0)
    warnings: str = _column("TEXT", "text", default="")
    error: str = _column("TEXT", "text", default="")
    finished_at: Optional[float] = _column("REAL", "real", default=None)
    #: The neural methods' tuner ("glisr", "fast", ...); empty for M1 and M2.
    tuner: str = _column("TEXT", "text", default="")
    #: Share of the test window's states that lie outside the data region (estimator.coverage).
    outside_share: Optional[float] = _column("REAL", "real", default=None)
    #: Floquet radius of the reduced model's error dynamics with the benchmark's delta (below 1:
    #: attractive), computed along the generator's orbit, not simulated; None where it has no period.
    floquet_radius: Optional[float] = _column("REAL", "real", default=None)
    #: The same with design_delta's delta, for comparison (the Fit always uses the benchmark's delta).
    designed_floquet_radius: Optional[float] = _column("REAL", "real", default=None)
    #: Share of the test states where the noise-free W lies in the nominal 95% band W_hat +- 1.96 std
    #: (estimator.predict(..., return_std=True)); None where the estimator gives no std.
    band_coverage: Optional[float] = _column("REAL", "real", default=None)
    #: The observed coverage at each nominal level of BAND_LEVELS, {"0.5": share, ...}: a reliability diagram.
    band_reliability: dict = _column("TEXT", "json", default_factory=dict)
    #: Median over the test states of std / abs(W - W_hat): above 1/1.96 where more than half the errors
    #: lie inside the 95% band.
    std_per_error: Optional[float] = _column("REAL", "real", default=None)

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.benchmark, self.method, self.run)


#: Field names in order: the store's columns and the header of fits.csv.
COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(TaskRecord))

#: The last column of a fits.csv of schema 6: a file that ends there is read, the later fields at their defaults.
SCHEMA_6_LAST = "designed_floquet_radius"

#: The nominal levels of a record's ``band_reliability``.
BAND_LEVELS = (0.5, 0.68, 0.8, 0.9, 0.95, 0.99)

#: The primary key of the runs table.
KEY_COLUMNS = ("benchmark", "method", "run")

_FIELDS = {f.name: f for f in fields(TaskRecord)}
_KINDS = {name: f.metadata["kind"] for name, f in _FIELDS.items()}


def create_table_sql(table: str = "runs") -> str:
    """``CREATE TABLE`` statement of the store's table of records."""
    columns = ", ".join(f"{f.name} {f.metadata['sql']}" for f in fields(TaskRecord))
    return f"CREATE TABLE IF NOT EXISTS {table} ({columns}, PRIMARY KEY ({', '.join(KEY_COLUMNS)}))"


def column_sql(name: str) -> str:
    """The SQL declaration of one column, for ``ALTER TABLE ... ADD COLUMN``."""
    return next(f"{f.name} {f.metadata['sql']}" for f in fields(TaskRecord) if f.name == name)


def to_sql(record: TaskRecord) -> tuple:
    """The record's values in :data:`COLUMNS` order, as SQLite stores them."""
    out = []
    for name in COLUMNS:
        value, kind = getattr(record, name), _KINDS[name]
        if kind == "json":
            value = json.dumps(value, sort_keys=True)
        elif kind == "bool":
            value = None if value is None else int(value)
        elif kind == "text":
            value = value or None
        out.append(value)
    return tuple(out)


def from_sql(values) -> TaskRecord:
    """A record from a row of :data:`COLUMNS` values read back from SQLite."""
    kwargs = {}
    for name, value in zip(COLUMNS, values):
        kind = _KINDS[name]
        if kind == "json":
            value = json.loads(value) if value else {}
        elif kind == "bool":
            value = None if value is None else bool(value)
        elif kind == "text":
            value = value or ""
        kwargs[name] = value
    return TaskRecord(**kwargs)


def to_csv(record: TaskRecord) -> dict[str, str]:
    """The record as one row of fits.csv: empty cells for missing values, never NaN."""
    row = {}
    for name in COLUMNS:
        value, kind = getattr(record, name), _KINDS[name]
        if value is None:
            row[name] = ""
        elif kind == "json":
            row[name] = json.dumps(value, sort_keys=True)
        elif kind == "bool":
            row[name] = str(value).lower()
        elif kind == "real":
            row[name] = repr(float(value))
        else:
            row[name] = str(value)
    return row


def _from_cell(name: str, text: str) -> Any:
    """One fits.csv cell as its field's value, the inverse of :func:`to_csv`; ValueError if it is not one."""
    kind = _KINDS[name]
    if kind == "text":
        return text
    if text == "":
        if kind == "json":
            return {}
        if _FIELDS[name].default is not None or kind == "int":
            raise ValueError("expected a value, the cell is empty")
        return None
    if kind == "int":
        return int(text)
    if kind == "real":
        value = float(text)
        if not math.isfinite(value):
            raise ValueError(f"expected a finite number, got {text!r}")
        return value
    if kind == "bool":
        if text not in ("true", "false"):
            raise ValueError(f"expected true or false, got {text!r}")
        return text == "true"
    value = json.loads(text)
    if not isinstance(value, dict):
        raise ValueError(f"expected a JSON object, got {text!r}")
    return value


def read_fits_csv(path: str | os.PathLike) -> list[tuple[int, TaskRecord]]:
    """The records of a fits.csv that :func:`to_csv` wrote, each with its line number.

    Raises
    ------
    ValidationError
        On ``records``, naming the file, line and column, if the header is not
        the records' columns or a cell is not its field's value.
    """
    try:
        header, body = read_csv_rows(path, "the header " + ",".join(COLUMNS))
    except OSError as exc:
        raise ValidationError("records", f"cannot read {path}: {exc.strerror}") from exc
    except UnicodeDecodeError:
        raise ValidationError("records", f"{path} is not UTF-8 text; expected a fits.csv") from None
    except ValidationError as exc:
        raise exc.at("records") from exc
    older = tuple(header) == COLUMNS[:COLUMNS.index(SCHEMA_6_LAST) + 1]
    if tuple(header) != COLUMNS and not older:
        missing, unknown = [c for c in COLUMNS if c not in header], [c for c in header if c not in COLUMNS]
        raise ValidationError("records", f"{path} is not a fits.csv of this version: expected the columns "
                              f"{', '.join(COLUMNS)} (or those up to {SCHEMA_6_LAST}, schema 6's); missing {', '.join(missing) or 'none'}, unknown "
                              f"{', '.join(unknown) or 'none'}")
    out = []
    for line, row in body:
        if len(row) != len(header):
            raise ValidationError("records", f"{path}, line {line}: expected {len(header)} cells, got {len(row)}")
        values = {}
        for name, text in zip(header, row):
            try:
                values[name] = _from_cell(name, text)
            except ValueError as exc:
                raise ValidationError("records", f"{path}, line {line}, column {name}: {exc}") from None
        if values["status"] not in STATUSES:
            raise ValidationError("records", f"{path}, line {line}, column status: expected one of "
                                  f"{', '.join(STATUSES)}, got {values['status']!r}")
        out.append((line, TaskRecord(**values)))
    return out
