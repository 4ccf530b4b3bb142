"""What ``momentmatch follow`` runs: a CSV file that an experiment appends to, its moment estimated on-line.

The file is read as a data-acquisition program writes it, at its own pace: each
poll reads the lines completed since the last one, and never a half-written last
line. The samples go to a moving window's ``partial_fit`` (``estimators.window``),
and the run ends when the estimate has converged (``converged_``), on Ctrl-C or
SIGTERM, or after ``idle_timeout`` seconds without a new row; each writes the model
that the window holds. The file's format is :meth:`Dataset.from_csv`'s, units in the
header, delimiter and decimal mark included; one experiment only.
"""

from __future__ import annotations

import csv
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from . import interrupts, persist
from .csv_io import cell_number, check_csv_format, header_units, measured_columns, output_names
from .data import Dataset
from .errors import ValidationError
from .estimators import MomentEstimator
from .fit_predict import load_fit_config, resolve_generator
from .methods import get_method
from .trajectory_check import TRAJECTORY_RTOL, check_trajectory

#: The methods with a moving window.
FOLLOW_METHODS = ("m1", "m2")

#: Seconds between two reads of the file.
POLL_SECONDS = 0.2

#: Default ``idle_timeout``: seconds without a new row after which the run ends.
IDLE_TIMEOUT = 60.0

#: What ends a line of the file, as the csv module reads one (str.splitlines knows more, such as form feeds).
_LINE_END = re.compile(r"\r\n|\r|\n")


class GrowingCsv:
    """A CSV file read as it grows: its header once, then the rows completed since the last read.

    A last line without its line end is kept back until the writer completes it,
    so that a row is never read half-written.
    """

    def __init__(self, path: str | os.PathLike, delimiter: str = ",", decimal: str = "."):
        check_csv_format(delimiter, decimal)
        self.path, self.delimiter, self.decimal = Path(os.fspath(path)), delimiter, decimal
        if not self.path.is_file():
            raise ValidationError("data", f"no such file {self.path}")
        self._offset = 0
        self._rest = b""  # the bytes after the last line end
        self._line = 0  # lines read so far
        self.header: Optional[list[str]] = None
        self.units: dict[str, str] = {}
        self._columns: Optional[tuple[int, list[int], list[int]]] = None

    def read(self) -> Optional[np.ndarray]:
        """The rows completed since the last call, shape ``(n, columns)``; None until the header is complete."""
        try:
            size = self.path.stat().st_size
            if size < self._offset:
                raise ValidationError("data", f"{self.path} became shorter ({size} bytes, {self._offset} read): it "
                                      "was replaced or truncated; expected a file that is only appended to")
            with open(self.path, "rb") as handle:
                handle.seek(self._offset)
                new = handle.read(size - self._offset)
        except OSError as exc:  # removed, or no longer readable, while followed
            raise ValidationError("data", f"{self.path}: {exc.strerror or exc}") from None
        self._offset += len(new)
        text = self._rest + new
        # A line ends at LF, CRLF or CR. A CR at the very end may be the first half of a CRLF: it waits.
        end = max(text.rfind(b"\n"), text.rfind(b"\r", 0, len(text) - 1)) + 1
        complete, self._rest = text[:end], text[end:]
        try:
            lines = _LINE_END.split(complete.decode("utf-8"))[:-1]  # the text after the last line end is ""
        except UnicodeDecodeError as exc:
            raise ValidationError("data", f"{self.path}: not UTF-8 text ({exc})") from None
        if self.header is None:
            if not lines:
                return None
            self._read_header(lines[0])
            lines = lines[1:]
        return self._rows(lines)

    def _read_header(self, line: str) -> None:
        self._line += 1
        cells = [cell.strip() for cell in next(csv.reader([line.lstrip("\ufeff")], delimiter=self.delimiter))]
        names, units = header_units(cells)
        header = output_names(names)
        t_col, omega_cols, z_cols, experiment_col = measured_columns(self.path, header)
        if experiment_col is not None:
            raise ValidationError("data", f"{self.path}: has an experiment column; momentmatch follow reads one "
                                  "running experiment, expected t, omega_1..omega_d and z_1..z_m only")
        self.header, self.units = header, units
        self._columns = (t_col, omega_cols, z_cols)

    def _rows(self, lines: list[str]) -> np.ndarray:
        values = []
        for line in lines:
            self._line += 1
            if not line.strip():
                continue
            row = next(csv.reader([line], delimiter=self.delimiter))
            if len(row) != len(self.header):
                raise ValidationError(f"{self.path}, line {self._line}: expected {len(self.header)} cells, "
                                      f"got {len(row)}")
            values.append([cell_number(self.path, self._line, name, cell, self.decimal)
                           for name, cell in zip(self.header, row)])
        return np.array(values, dtype=float).reshape(-1, len(self.header))

    def split(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t, omega, z)`` of rows that :meth:`read` gave."""
        t_col, omega_cols, z_cols = self._columns
        return rows[:, t_col], rows[:, omega_cols], rows[:, z_cols]


@dataclass
class FollowOutcome:
    """How a run of :func:`follow_csv` ended.

    ``reason`` is ``"converged"``, ``"idle"`` (no new row for ``idle_timeout``
    seconds), ``"interrupted"`` (Ctrl-C) or ``"terminated"`` (SIGTERM); ``written``
    says whether a model was written (none before the window's first estimate).
    """

    estimator: MomentEstimator
    reason: str
    samples: int
    written: bool


def follow_csv(data_path: str | os.PathLike, generator: str, method: str, window: int, out: str | os.PathLike, *,
               config: Optional[str | os.PathLike] = None, period: Optional[float] = None,
               idle_timeout: float = IDLE_TIMEOUT, poll: float = POLL_SECONDS, strictly_proper: bool = True,
               trajectory_rtol: Optional[float] = TRAJECTORY_RTOL, overwrite: bool = False, delimiter: str = ",",
               decimal: str = ".", on_rows: Optional[Callable[[MomentEstimator, int], None]] = None) -> FollowOutcome:
    """Follow a growing CSV of measured data with a moving window; write its model to ``out`` when it ends.

    Parameters
    ----------
    data_path : path-like
        A file in :meth:`Dataset.to_csv`'s format (without ``experiment``) that an
        experiment appends rows to.
    generator : str
        ``module:attribute`` of the :class:`SignalGenerator` that drives the experiment.
    method : {"m1", "m2"}
        M1 keeps its terms (``[methods.m1] terms``, or every monomial up to
        ``degree`` independent on the first full window); M2 keeps ``sigma`` and
        ``gamma`` (single-value grids in ``config``, or the cross-validation of the
        first full window).
    window : int
        The samples of the moving window.
    out : path-like
        The folder of the model: new or empty, unless ``overwrite``.
    config : path-like, optional
        A TOML file with a ``[methods.<method>]`` table, as for ``momentmatch fit``.
    period : float, optional
        The period at which the change is measured; default ``generator.period()``.
    idle_timeout, poll : float
        Seconds without a new row after which the run ends, and between reads.
    on_rows : callable, optional
        Called as ``on_rows(estimator, samples)`` once the file is open, and after
        each read that brought rows.

    Returns
    -------
    FollowOutcome

    Raises
    ------
    ValidationError
        On a malformed argument or file (named by field, or by file, line and
        column), a generator without a period and no ``period``, or rows that the
        window refuses, such as an omega that misses the generator's flow (named by
        the file and the rows; the estimate before them is written first).
    """
    if method not in FOLLOW_METHODS:
        raise ValidationError("method", f"expected one of {', '.join(FOLLOW_METHODS)} (the methods with a moving "
                              f"window), got {method!r}")
    folder = Path(os.fspath(out))
    if folder.exists() and not folder.is_dir():
        raise ValidationError("out", f"{folder} is a file; expected a folder for the model")
    if not overwrite:
        persist.check_empty(folder, "out")
    for name, value in (("idle_timeout", idle_timeout), ("poll", poll)):
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not np.isfinite(value) or value <= 0:
            raise ValidationError(name, f"expected a positive number of seconds, got {value!r}")
    gen = resolve_generator(generator)
    if period is None:
        try:
            period = gen.period()
        except ValidationError as exc:
            raise ValidationError("period", f"the generator {generator} has no period ({exc}); pass the period at "
                                  "which to measure the estimate's change") from None
    params = load_fit_config(config, method) if config else {}
    estimator = get_method(method).build(params, seed=0, from_table=config is not None)
    estimator.set_params(window=window, period=period)
    estimator.check_params()
    reader = GrowingCsv(data_path, delimiter, decimal)
    samples, last = 0, None  # the rows read, and the last one, which the next rows' omega must follow
    quiet_since = time.monotonic()
    reason = "idle"
    try:
        if on_rows is not None:
            on_rows(estimator, 0)  # following from now on
        while True:
            try:
                rows = reader.read()
                if rows is not None and len(rows):
                    t, omega, z = reader.split(rows)
                    try:
                        if trajectory_rtol is not None:  # each new row against the flow from the row before it
                            joined_t, joined_omega = ((t, omega) if last is None else
                                                      (np.concatenate([last[0], t]), np.concatenate([last[1], omega])))
                            check_trajectory(gen, joined_t, joined_omega, np.zeros(joined_t.size, dtype=int),
                                             trajectory_rtol)
                        estimator.partial_fit(Dataset(t, omega, z, generator=gen, strictly_proper=strictly_proper,
                                                      trajectory_rtol=None))
                    except ValidationError as exc:  # these rows are at fault
                        raise exc.within(f"{reader.path}, rows {samples + 1} to {samples + len(rows)}") from None
            except ValidationError as exc:  # the estimate before the fault is kept, and said so
                if _write(estimator, folder, generator, overwrite):
                    kept = f"; the window's estimate before this was written to {folder}".replace("{", "{{")
                    raise exc._replaced(advice=(exc.advice or "") + kept.replace("}", "}}")) from None
                raise
            if rows is not None and len(rows):
                last = (t[-1:], omega[-1:])
                samples += len(rows)
                quiet_since = time.monotonic()
                if on_rows is not None:
                    on_rows(estimator, samples)
                if estimator.converged_:
                    reason = "converged"
                    break
            elif time.monotonic() - quiet_since >= idle_timeout:
                break
            else:
                time.sleep(poll)
    except KeyboardInterrupt as stop:
        reason = interrupts.stop_name(stop)
    written = _write(estimator, folder, generator, overwrite)
    return FollowOutcome(estimator, reason, samples, written)


def _write(estimator: MomentEstimator, folder: Path, generator: str, overwrite: bool) -> bool:
    """Save the window's estimate, with Ctrl-C and SIGTERM held back; False before the first estimate."""
    if not estimator.__sklearn_is_fitted__():
        return False
    with interrupts.stops_deferred():
        estimator.save(folder, references={"generator": generator}, overwrite=overwrite)
    return True
