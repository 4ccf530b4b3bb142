"""Steady-state data (9): the Dataset, its collection by simulation, and CSV I/O."""

from __future__ import annotations

import csv
import os
import re
import sys
from pathlib import Path
from typing import Iterable, Mapping, Optional, Sequence

import numpy as np

from ._checks import (as_float_array, as_rng, check_memory, nonnegative_float, number_pair, positive_float,
                      positive_int)
from .errors import TrajectoryMismatch, ValidationError
from .simulation import Trajectory, simulate
from .trajectory_check import TRAJECTORY_RTOL, check_trajectory
from .systems import NonlinearSystem, SignalGenerator, check_neutrally_stable


def moment_input(omega: np.ndarray, generator: Optional[SignalGenerator], strictly_proper: bool) -> np.ndarray:
    """The regressor ``q(w)`` of (10): ``w`` if strictly proper, else ``(w, l(w))``.

    Parameters
    ----------
    omega : ndarray, shape (n, d_omega)
    generator : SignalGenerator or None
        Needed only when ``strictly_proper`` is False.
    strictly_proper : bool

    Returns
    -------
    ndarray, shape (n, d_q)

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> omega = np.array([[1.0, 0.0], [0.0, 1.0]])
    >>> mm.moment_input(omega, gen, strictly_proper=True)      # q = w
    array([[1., 0.],
           [0., 1.]])
    >>> mm.moment_input(omega, gen, strictly_proper=False)     # q = (w, l(w))
    array([[1., 0., 1.],
           [0., 1., 0.]])
    """
    if not isinstance(strictly_proper, (bool, np.bool_)):
        raise ValidationError(f"strictly_proper: expected True or False, got {strictly_proper!r}")
    omega = as_float_array("omega", omega, (1, 2))
    omega = omega if omega.ndim == 2 else omega[None, :]
    if strictly_proper:
        return omega
    if not isinstance(generator, SignalGenerator):
        raise ValidationError("generator: a SignalGenerator is needed to build q(w) = (w, l(w)) for a system that "
                              f"is not strictly proper, got {type(generator).__name__}")
    if omega.shape[1] != generator.d_omega:
        raise ValidationError(f"omega: expected {generator.d_omega} columns (the generator's d_omega), "
                              f"got shape {omega.shape}")
    return checked_moment_input(omega, generator, strictly_proper)


def checked_moment_input(omega: np.ndarray, generator: Optional[SignalGenerator], strictly_proper: bool) -> np.ndarray:
    """:func:`moment_input` for arguments checked by the caller: no check repeated.

    ``omega`` must be a finite float array of shape ``(n, d_omega)`` and, unless
    ``strictly_proper``, ``generator`` the :class:`SignalGenerator` it belongs to.
    An estimator's ``predict`` checks its states once and then calls this, so that
    a prediction validates ``omega`` once rather than once per layer.
    """
    if strictly_proper:
        return omega
    return np.hstack((omega, generator.input_rows(omega)))


class Dataset:
    """The dataset ``D = {(t_i, w_i, z_i)}`` of (9), with ``q_i = q(w_i)`` of (10).

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, strictly increasing within each experiment.
    omega : array_like, shape (n, d_omega)
        Generator states at ``t``.
    z : array_like, shape (n,) or (n, d_y)
        Measured (noisy) outputs.
    generator : SignalGenerator, optional
        The generator that produced ``omega``; required when not strictly proper.
        Given one, ``omega`` is checked to follow ``d omega/dt = s(omega)`` within
        each experiment (``trajectory_rtol``).
    strictly_proper : bool
        Whether the measured system's output ignores ``u`` (selects ``q``).
    experiment : array_like of int, shape (n,), optional
        The experiment each sample belongs to; each experiment's samples are
        contiguous. Several experiments (other amplitudes, other initial states)
        cover more of the generator's state space. Default: one experiment.
    trajectory_rtol : float or None
        How far a sample may miss the generator's flow from the sample before it,
        as a share of the step's length (default ``TRAJECTORY_RTOL``). None
        turns the check off, for an omega that is measured with noise.
    units : mapping, optional
        The unit of a column, by its name: ``{"t": "s", "z_1": "V"}``. Only shown:
        the fit report's axes, and :meth:`to_csv`'s header (``t [s]``).

    Raises
    ------
    ValidationError
        On non-finite values, inconsistent lengths, times that do not strictly
        increase within an experiment, a bad ``experiment``, an ``omega`` whose
        width differs from the generator's, or an ``omega`` that does not follow
        the generator (the message gives the mismatch and its likely cause).

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> t = np.linspace(20.0, 40.0, 200)
    >>> omega = np.column_stack((np.cos(t), -np.sin(t)))      # the generator's state at t
    >>> z = mm.simulate(plant, gen, t).y[:, 0]                 # measured outputs
    >>> data = mm.Dataset(t, omega, z, generator=gen)
    >>> data.n_samples, data.q.shape
    (200, (200, 2))
    >>> try:
    ...     mm.Dataset(t, omega * [1.0, -1.0], z, generator=gen)  # omega_2 with the wrong sign
    ... except mm.ValidationError as exc:
    ...     print(exc)
    omega: does not follow the generator (d omega/dt = s(omega)): ... has the opposite sign ...
    """

    def __init__(self, t, omega, z, generator: Optional[SignalGenerator] = None, strictly_proper: bool = True,
                 experiment=None, trajectory_rtol: Optional[float] = TRAJECTORY_RTOL, units=None):
        t = as_float_array("t", t, 1)
        omega = as_float_array("omega", omega, (1, 2))
        z = as_float_array("z", z, (1, 2))
        if t.size == 0:
            raise ValidationError("t: expected at least one sample, got none")
        if omega.ndim == 1:
            omega = omega[:, None]
        if z.ndim == 1:
            z = z[:, None]
        _check_rows(t, omega, z)
        experiment = _experiment_labels(experiment, t.size)
        _check_times(t, experiment)
        if trajectory_rtol is not None:
            trajectory_rtol = positive_float("trajectory_rtol", trajectory_rtol)
        if generator is not None:
            if not isinstance(generator, SignalGenerator):
                raise ValidationError(f"generator: expected a SignalGenerator, got {type(generator).__name__}")
            if omega.shape[1] != generator.d_omega:
                raise ValidationError(
                    f"omega: expected {generator.d_omega} columns (the generator's d_omega), got {omega.shape[1]}"
                )
            if trajectory_rtol is not None:
                check_trajectory(generator, t, omega, experiment, trajectory_rtol)
        for arr in (t, omega, z, experiment):
            arr.setflags(write=False)
        self.t, self.omega, self.z, self.experiment = t, omega, z, experiment
        if not isinstance(strictly_proper, (bool, np.bool_)):
            raise ValidationError(f"strictly_proper: expected True or False, got {strictly_proper!r}")
        self.generator = generator
        self.strictly_proper = bool(strictly_proper)
        q = moment_input(omega, generator, self.strictly_proper)
        q.setflags(write=False)
        self.q = q
        self.units = _checked_units(units, self.columns)

    @property
    def columns(self) -> list[str]:
        """The names of the columns: ``t``, ``omega_1..omega_d``, ``z_1..z_m``."""
        return ["t"] + [f"omega_{i + 1}" for i in range(self.d_omega)] + [f"z_{i + 1}" for i in range(self.n_outputs)]

    def label(self, column: str) -> str:
        """A column's name with its unit, as an axis shows it: ``"t [s]"``, or ``"z_1"`` without one."""
        return f"{column} [{self.units[column]}]" if column in self.units else column

    @classmethod
    def concatenate(cls, datasets: Sequence["Dataset"], generator: Optional[SignalGenerator] = None,
                    trajectory_rtol: Optional[float] = TRAJECTORY_RTOL) -> "Dataset":
        """One Dataset of several experiments: each dataset's experiments, numbered in order.

        Parameters
        ----------
        datasets : sequence of Dataset
            They share one generator: ``generator``, else the first one's. Their
            ``omega0`` may differ (other amplitudes); each experiment's omega is
            checked against that generator.
        generator : SignalGenerator, optional
        trajectory_rtol : float or None
            As for :class:`Dataset`.

        Raises
        ------
        ValidationError
            If ``datasets`` is empty or not all Datasets, or they differ in
            ``d_omega``, the number of outputs, ``strictly_proper`` or the unit of
            a column (named).
        """
        if isinstance(datasets, Dataset) or not isinstance(datasets, Sequence) or not datasets \
                or not all(isinstance(d, Dataset) for d in datasets):
            raise ValidationError(f"datasets: expected a non-empty list of momentmatch.Dataset, got {datasets!r}")
        first = datasets[0]
        for k, other in enumerate(datasets[1:], start=1):
            for name in ("d_omega", "n_outputs", "strictly_proper"):
                if getattr(other, name) != getattr(first, name):
                    raise ValidationError(f"datasets: datasets[{k}] has {name} = {getattr(other, name)}, but "
                                          f"datasets[0] has {getattr(first, name)}; expected the same in every one")
        units: dict[str, str] = {}
        for k, d in enumerate(datasets):
            for name, unit in d.units.items():
                if units.setdefault(name, unit) != unit:
                    raise ValidationError(f"datasets: datasets[{k}] has {name} in {unit!r}, but an earlier one in "
                                          f"{units[name]!r}; expected the same unit in every one")
        labels, offset = [], 0
        for d in datasets:
            runs = np.cumsum(np.r_[True, d.experiment[1:] != d.experiment[:-1]]) - 1  # contiguous: 0, 1, ...
            labels.append(offset + runs)
            offset += int(runs[-1]) + 1
        return cls(np.concatenate([d.t for d in datasets]), np.concatenate([d.omega for d in datasets]),
                   np.concatenate([d.z for d in datasets]),
                   generator=first.generator if generator is None else generator,
                   strictly_proper=first.strictly_proper, experiment=np.concatenate(labels),
                   trajectory_rtol=trajectory_rtol, units=units)

    @property
    def n_experiments(self) -> int:
        """Number of experiments."""
        return int(np.unique(self.experiment).size)

    @property
    def n_samples(self) -> int:
        return int(self.t.size)

    @property
    def d_omega(self) -> int:
        return int(self.omega.shape[1])

    @property
    def n_outputs(self) -> int:
        return int(self.z.shape[1])

    def __len__(self) -> int:
        return self.n_samples

    def __repr__(self) -> str:
        return (
            f"Dataset(n_samples={self.n_samples}, d_omega={self.d_omega}, n_outputs={self.n_outputs}, "
            f"t=[{self.t[0]:.6g}, {self.t[-1]:.6g}], strictly_proper={self.strictly_proper}"
            + (f", n_experiments={self.n_experiments})" if self.n_experiments > 1 else ")")
        )

    @classmethod
    def from_trajectory(
        cls,
        trajectory: Trajectory,
        noise_variance: float = 0.0,
        rng=None,
        generator: Optional[SignalGenerator] = None,
        strictly_proper: bool = True,
    ) -> "Dataset":
        """Measure a trajectory: ``z = y + e`` with ``e ~ N(0, noise_variance I)``.

        ``rng`` (a Generator or seed) is required when ``noise_variance > 0``.
        """
        if not isinstance(trajectory, Trajectory):
            raise ValidationError(f"trajectory: expected a momentmatch.Trajectory, got {type(trajectory).__name__}")
        noise_variance = nonnegative_float("noise_variance", noise_variance)
        z = trajectory.y
        if noise_variance > 0:
            if rng is None:
                raise ValidationError("rng: noise_variance > 0 needs an explicit seed or numpy.random.Generator")
            z = z + np.sqrt(noise_variance) * as_rng("rng", rng).standard_normal(z.shape)
        return cls(trajectory.t, trajectory.omega, z, generator=generator, strictly_proper=strictly_proper)

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write columns ``t, omega_1..omega_d, z_1..z_m`` with a header row (numbers read back bit for bit).

        A dataset of several experiments gets an ``experiment`` column first; a
        column with a unit is headed ``name [unit]``.
        """
        header = [self.label(name) for name in self.columns]
        table = np.column_stack((self.t, self.omega, self.z))
        if self.n_experiments > 1:
            write_csv(path, ["experiment", *header], ([int(e), *row] for e, row in zip(self.experiment, table)))
        else:
            write_csv(path, header, table)

    @classmethod
    def from_csv(
        cls, path: str | os.PathLike, generator: Optional[SignalGenerator] = None, strictly_proper: bool = True,
        trajectory_rtol: Optional[float] = TRAJECTORY_RTOL, delimiter: str = ",", decimal: str = ".",
    ) -> "Dataset":
        """Read measured data written by :meth:`to_csv` (or by hand, same header).

        Columns are found by their names, in any order: ``t``, ``omega_1`` to
        ``omega_d`` and ``z_1`` to ``z_m`` (or ``y``, or ``y_1`` to ``y_m``), each
        exactly once and numbered without gaps, and optionally ``experiment`` (an
        integer per row; each experiment's rows together). A name may carry its
        unit, ``t [s]`` or ``y (V)``: it is kept in ``units``, for the fit
        report's axes. A UTF-8 byte-order mark (as Excel writes) is accepted.
        ``generator`` and ``trajectory_rtol`` are as for :class:`Dataset`.

        Parameters
        ----------
        delimiter : str
            The cells' separator: ``","``, or ``";"`` as a European export writes.
        decimal : {".", ","}
            The decimal mark; ``","`` for decimal commas (with ``delimiter=";"``).

        Raises
        ------
        ValidationError
            Naming the file, and the line and column where there is one: a missing,
            duplicate or unknown column, a cell that is not a finite number (or, in
            ``experiment``, not an integer), a row of the wrong length, times that
            do not strictly increase within an experiment, or data that fail the
            other :class:`Dataset` checks. A ``;``-delimited file read with commas
            names ``delimiter`` and ``decimal``; a number with a decimal comma
            names ``decimal``.
        """
        check_csv_format(delimiter, decimal)
        raw, body = read_csv_rows(path, "a header row 't,omega_1,...,z_1,...'", delimiter)
        names, units = header_units(raw)
        header = _output_names(names)
        units = {canonical: units[name] for name, canonical in zip(names, header)
                 if name in units and canonical != "experiment"}  # labels have no unit
        t_col, omega_cols, z_cols, experiment_col = _csv_columns(path, header)
        number_cols = [j for j in range(len(header)) if j != experiment_col]
        values = np.empty((len(body), len(header)))
        values[:, number_cols] = csv_numbers(path, raw, body, number_cols, decimal)
        experiment = None if experiment_col is None else _csv_integers(path, raw, body, experiment_col)
        lines = [line for line, _ in body]
        if experiment is not None:
            split = _restarted_experiment(experiment)
            if split is not None:
                label, first, again = split
                raise ValidationError(f"{path}, line {lines[again]}: experiment {label} starts again (it ran from line "
                                      f"{lines[first]}); expected each experiment's rows together")
        labels = np.zeros(len(body), dtype=np.int64) if experiment is None else experiment
        k = _first_time_not_increasing(values[:, t_col], labels)
        if k is not None:
            restart = ("; if a second experiment starts here, add an 'experiment' column (an integer per row), "
                       "or pass each experiment's file to momentmatch fit" if experiment is None else "")
            raise ValidationError(
                f"{path}, line {lines[k]}: expected strictly increasing times within an experiment, but "
                f"t = {float(values[k, t_col])!r} does not exceed t = {float(values[k - 1, t_col])!r} on line "
                f"{lines[k - 1]}{restart}"
            )
        try:
            return cls(values[:, t_col], values[:, omega_cols], values[:, z_cols], generator=generator,
                       strictly_proper=strictly_proper, experiment=experiment, trajectory_rtol=trajectory_rtol,
                       units=units)
        except TrajectoryMismatch as exc:
            raise TrajectoryMismatch(exc.diagnosis, prefix=f"{path}: ") from None
        except ValidationError as exc:
            raise ValidationError(f"{path}: {exc}", field=exc.field) from None


def _checked_units(units, columns: list[str]) -> dict[str, str]:
    """``units`` as a dict of column name to a non-empty unit, every name one of ``columns``."""
    if units is None:
        return {}
    if not isinstance(units, Mapping):
        raise ValidationError(f"units: expected a mapping of column name to unit, such as {{'t': 's'}}, got {units!r}")
    for name, unit in units.items():
        if name not in columns:
            raise ValidationError(f"units: unknown column {name!r}; expected one of {', '.join(columns)}")
        if not isinstance(unit, str) or not unit.strip():
            raise ValidationError(f"units: the unit of {name} must be a non-empty string, got {unit!r}")
    return {name: units[name].strip() for name in columns if name in units}


def _check_rows(t: np.ndarray, omega: np.ndarray, z: np.ndarray) -> None:
    """Raise unless t, omega and z have one row per sample, blaming the one that differs from the other two."""
    counts = {"t": t.size, "omega": omega.shape[0], "z": z.shape[0]}
    if len(set(counts.values())) == 1:
        return
    for name, n in counts.items():
        others = [m for key, m in counts.items() if key != name]
        if others[0] == others[1]:
            what = "entries" if name == "t" else "rows"
            rest = " and ".join(key for key in counts if key != name)
            raise ValidationError(f"{name}: expected {others[0]} {what} (one per row of {rest}), got {n}")
    raise ValidationError(f"t, omega, z: expected one row per sample in each, got {counts['t']}, {counts['omega']} "
                          f"and {counts['z']}")


def _experiment_labels(experiment, n: int) -> np.ndarray:
    """The experiment of each sample as an int array (zeros by default), each experiment contiguous."""
    if experiment is None:
        return np.zeros(n, dtype=np.int64)
    labels = np.array(experiment)
    if labels.dtype.kind not in "iu":
        raise ValidationError(f"experiment: expected integers, one per sample, got an array of {labels.dtype}")
    if labels.shape != (n,):
        raise ValidationError(f"experiment: expected shape ({n},), one label per sample, got shape {labels.shape}")
    split = _restarted_experiment(labels)
    if split is not None:
        label, _, again = split
        raise ValidationError(f"experiment: experiment {label} is split in two (its samples start again at row "
                              f"{again} after other experiments); expected each experiment's samples together")
    return labels.astype(np.int64)


def _restarted_experiment(labels: np.ndarray) -> Optional[tuple[int, int, int]]:
    """The first experiment whose samples are not together: (its label, its first row, the row it starts again)."""
    starts = np.flatnonzero(np.r_[True, labels[1:] != labels[:-1]])
    runs = labels[starts]
    for k in range(1, runs.size):
        earlier = np.flatnonzero(runs[:k] == runs[k])
        if earlier.size:
            return int(runs[k]), int(starts[earlier[0]]), int(starts[k])
    return None


def _first_time_not_increasing(t: np.ndarray, experiment: np.ndarray) -> Optional[int]:
    """The first row whose time does not exceed the one before it in the same experiment, or None."""
    bad = np.flatnonzero((np.diff(t) <= 0) & (experiment[1:] == experiment[:-1]))
    return int(bad[0]) + 1 if bad.size else None


def _check_times(t: np.ndarray, experiment: np.ndarray) -> None:
    """Raise unless t increases strictly within each experiment; a restart says how to give two."""
    k = _first_time_not_increasing(t, experiment)
    if k is not None:
        hint = ""
        if t[k] < t[k - 1] and np.unique(experiment).size == 1:
            hint = ("; if a second experiment starts there, give each its own label: Dataset(..., experiment=...), "
                    "an 'experiment' column in the CSV file, or Dataset.concatenate([first, second])")
        raise ValidationError(f"t: expected strictly increasing times within an experiment, but t[{k}]={float(t[k])!r} "
                              f"does not exceed t[{k - 1}]={float(t[k - 1])!r}{hint}")


def write_csv(path: str | os.PathLike, header: Sequence[str], rows: Iterable[Sequence], field: str = "path") -> None:
    """Write a CSV file with a header row: floats by ``repr`` (they read back bit for bit), the rest by ``str``.

    The file appears whole or not at all (written beside it, then renamed), so a
    reader never sees half of it.

    Raises
    ------
    ValidationError
        On ``field`` when the file's folder does not exist.
    """
    target = Path(os.fspath(path))
    if not target.parent.is_dir():
        raise ValidationError(f"{field}: the folder {target.parent} of {target} does not exist; create it or name "
                              "another file")
    tmp = target.with_name(f"{target.name}.tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows([repr(float(v)) if isinstance(v, (float, np.floating)) else str(v) for v in row]
                         for row in rows)
    os.replace(tmp, target)


def check_csv_format(delimiter: str, decimal: str) -> None:
    """Raise unless ``delimiter`` is one character and ``decimal`` is ``"."`` or ``","``, the two different."""
    if not isinstance(delimiter, str) or len(delimiter) != 1 or delimiter in "\r\n\"":
        raise ValidationError(f"delimiter: expected one character such as ',' or ';', got {delimiter!r}")
    if decimal not in (".", ","):
        raise ValidationError(f"decimal: expected '.' or ',', got {decimal!r}")
    if decimal == delimiter:
        raise ValidationError(f"decimal: the decimal mark {decimal!r} is also the delimiter; expected another one "
                              "(decimal commas come with delimiter=';')")


def check_delimited(path, header: list[str], example: str) -> None:
    """Raise, naming ``delimiter`` and ``decimal``, when a header of one cell looks ';'- or tab-delimited."""
    if len(header) == 1 and (";" in header[0] or "\t" in header[0]):
        mark = ";" if ";" in header[0] else "\t"
        raise ValidationError(
            f"{path}: the header {header[0]!r} looks {mark!r}-delimited; expected commas, as in {example}, or read "
            f"it with delimiter={mark!r} (and decimal={','!r} if its numbers have decimal commas)", field="delimiter"
        )


def read_csv_rows(path: str | os.PathLike, expected: str,
                  delimiter: str = ",") -> tuple[list[str], list[tuple[int, list[str]]]]:
    """The stripped header and the non-empty rows, with the line each starts on, of a UTF-8 CSV (a BOM is accepted).

    ``expected`` describes the header in the message for an empty file.
    """
    rows = []
    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh, delimiter=delimiter)
        start = 1
        for row in reader:
            rows.append((start, row))
            start = reader.line_num + 1  # a quoted cell may span lines: the next row starts after this one's last
    if not rows:
        raise ValidationError(f"{path}: expected {expected}, the file is empty")
    return [name.strip() for name in rows[0][1]], [(line, row) for line, row in rows[1:] if row]


def csv_numbers(path, header: list[str], body: list[tuple[int, list[str]]], columns, decimal: str = ".") -> np.ndarray:
    """The cells of ``columns`` (positions in ``header``) as finite floats; errors give the file, line and column.

    ``decimal``: the decimal mark, ``"."`` or ``","`` (a European export's).
    """
    columns = list(columns)
    values = np.empty((len(body), len(columns)))
    for k, (line, row) in enumerate(body):
        if len(row) != len(header):
            raise ValidationError(f"{path}, line {line}: expected {len(header)} cells, got {len(row)}")
        for i, j in enumerate(columns):
            cell = row[j] if decimal == "." else row[j].replace(decimal, ".")
            try:
                # With decimal commas a point can only be a thousands separator, which float would misread.
                values[k, i] = float(cell) if decimal == "." or "." not in row[j] else np.nan
            except ValueError:
                values[k, i] = np.nan
            if not np.isfinite(values[k, i]):
                comma = (f"; if the file's numbers have decimal commas, read it with decimal={','!r}"
                         if decimal == "." and re.fullmatch(r"\s*[-+]?\d+,\d*([eE][-+]?\d+)?\s*", row[j]) else
                         f"; with decimal={','!r} a point is no decimal mark (a thousands separator?), and is not read"
                         if decimal == "," and "." in row[j] else "")
                raise ValidationError(
                    f"{path}, line {line}, column {header[j]}: expected a finite number, got {row[j].strip()!r}{comma}",
                    field="decimal" if comma else None,
                )
    return values


def _csv_integers(path, header: list[str], body: list[tuple[int, list[str]]], column: int) -> np.ndarray:
    """The cells of one column as integers; errors give the file, line and column."""
    out = np.empty(len(body), dtype=np.int64)
    for k, (line, row) in enumerate(body):
        if len(row) != len(header):
            raise ValidationError(f"{path}, line {line}: expected {len(header)} cells, got {len(row)}")
        try:
            out[k] = int(row[column].strip())
        except ValueError:
            raise ValidationError(f"{path}, line {line}, column {header[column]}: expected an integer, got "
                                  f"{row[column].strip()!r}") from None
    return out


_CSV_COLUMN = re.compile(r"(omega|z)_([1-9][0-9]*)")

#: A header cell: a name, and optionally its unit in brackets or parentheses (``t [s]``, ``y (V)``).
_CSV_HEADER = re.compile(r"\s*(?P<name>[^\[\](){}]*?)\s*(?:\[(?P<bracket>[^\]]*)\]|\((?P<paren>[^)]*)\))?\s*")

#: The measured outputs may be called y (one output) or y_1..y_m, as a lab names them, for z_1..z_m.
_OUTPUT_ALIAS = re.compile(r"y(?:_([1-9][0-9]*))?")


def header_units(header: list[str]) -> tuple[list[str], dict[str, str]]:
    """The header's names without their units, and the units of the cells that have one."""
    names, units = [], {}
    for cell in header:
        match = _CSV_HEADER.fullmatch(cell)
        if match is None or not match["name"]:
            names.append(cell)
            continue
        names.append(match["name"])
        unit = match["bracket"] if match["bracket"] is not None else match["paren"]
        if unit is not None and unit.strip():
            units[match["name"]] = unit.strip()
    return names, units


def _output_names(names: list[str]) -> list[str]:
    """``y`` (alone) or ``y_1..y_m`` as ``z_1..z_m``, where the header has no ``z_*`` column."""
    if any(_CSV_COLUMN.fullmatch(n) and n.startswith("z_") for n in names):
        return names
    aliases = [_OUTPUT_ALIAS.fullmatch(n) for n in names]
    if sum(1 for m in aliases if m and m[1] is None) == 1 and not any(m and m[1] for m in aliases):
        return ["z_1" if m else n for n, m in zip(names, aliases)]
    return [f"z_{m[1]}" if m and m[1] else n for n, m in zip(names, aliases)]


def _csv_columns(path, header: list[str]) -> tuple[int, list[int], list[int], Optional[int]]:
    """Positions of ``t``, ``omega_1..omega_d``, ``z_1..z_m`` and ``experiment`` (or None) in a CSV header, checked.

    ``header`` holds the names without their units, ``y`` already read as ``z_1``
    (:func:`_output_names`).
    """
    check_delimited(path, header, "'t,omega_1,omega_2,z_1'")
    position: dict[str, int] = {}
    for i, name in enumerate(header):
        if name in position:
            raise ValidationError(f"{path}: column {name!r} appears twice (columns {position[name] + 1} and {i + 1})")
        position[name] = i
    if "t" not in position:
        raise ValidationError(f"{path}: header has no 't' column (got {', '.join(header)}); expected t, "
                              "omega_1..omega_d, z_1..z_m (or y), each with a unit if you like, as in 't [s]'")
    numbered: dict[str, dict[int, int]] = {"omega": {}, "z": {}}
    for name, i in position.items():
        match = _CSV_COLUMN.fullmatch(name)
        if name not in ("t", "experiment") and match is None:
            raise ValidationError(f"{path}: unknown column {name!r}; expected only t, omega_1..omega_d, z_1..z_m "
                                  "(or y) and optionally experiment")
        if match:
            numbered[match[1]][int(match[2])] = i
    for prefix, columns in numbered.items():
        if not columns:
            raise ValidationError(f"{path}: header has no {prefix}_1 column (got {', '.join(header)})")
        missing = [k for k in range(1, max(columns) + 1) if k not in columns]
        if missing:
            raise ValidationError(f"{path}: column {prefix}_{missing[0]} is missing (the header has "
                                  f"{prefix}_{max(columns)}); expected {prefix}_1..{prefix}_{max(columns)}")
    return (position["t"], [numbered["omega"][k] for k in sorted(numbered["omega"])],
            [numbered["z"][k] for k in sorted(numbered["z"])], position.get("experiment"))


#: Bytes of a value built one sample at a time (the outputs ``h(x, u)``, the inputs
#: ``l(w)``): an empty ndarray object and its list entry; its numbers come on top.
_PER_SAMPLE_OBJECT_BYTES = sys.getsizeof(np.empty(0)) + 8


def _collected_bytes(n: int, system: NonlinearSystem, generator: SignalGenerator) -> int:
    """Bytes that :func:`collect_data` holds for ``n`` samples, counted as if all were alive at once.

    The path: the sample times (``linspace``, the checked copy, the solver's
    ``t_eval`` and ``sol.t``); the solver's ``(w, x)`` twice (its pieces and
    ``sol.y``); the inputs (a checked copy of ``w``, a list of per-sample arrays,
    the array ``u``); the outputs (a list of per-sample arrays, the array ``y``); the
    :class:`Dataset` (copies of ``t`` and ``w``; the noise, ``z = y + e`` and its
    checked copy). Float64 throughout.
    """
    d, n_x, m, p = generator.d_omega, system.n_states, system.n_inputs, system.n_outputs
    floats = 4 + 2 * (d + n_x) + (d + 2 * m) + 2 * p + (1 + d + 3 * p)
    return n * (8 * floats + 2 * _PER_SAMPLE_OBJECT_BYTES)


def collect_data(
    system: NonlinearSystem,
    generator: SignalGenerator,
    window: tuple[float, float],
    n_samples: int = 1500,
    noise_variance: float = 0.0,
    x0=None,
    rng=None,
    **solver_options,
) -> Dataset:
    """Simulate (3) and sample ``n_samples`` uniform noisy measurements in ``window``.

    Parameters
    ----------
    system, generator
        The interconnection (3).
    window : (float, float)
        Time window ``[t0, t1]``, ``0 <= t0 < t1``.
    n_samples : int
        Number N of samples, at least 2.
    noise_variance : float
        Variance of the additive noise ``e`` (``z = y + e``).
    x0 : array_like, optional
        Initial system state; zero by default.
    rng : numpy.random.Generator or int, optional
        Source of the noise; required when ``noise_variance > 0``.
    **solver_options
        Passed to :func:`momentmatch.simulate` (``method``, ``rtol``, ``atol``).

    Returns
    -------
    Dataset

    Raises
    ------
    ValidationError
        On a malformed argument; on ``n_samples`` too, before anything is simulated,
        when the trajectory of ``N`` samples would not fit in the memory available
        (the message gives the GiB needed and the largest ``N`` that fits); on
        ``generator`` when ``|w(t)|`` leaves ``[|w0| / 10, 10 |w0|]`` over the
        simulated span (``systems.check_neutrally_stable``).
    SimulationError
        When the simulation fails (``momentmatch.simulate``).

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> data = mm.collect_data(plant, gen, (20.0, 40.0), 200, noise_variance=1e-4, rng=0)
    >>> data.n_samples, data.d_omega, data.n_outputs
    (200, 2, 1)
    >>> float(data.t[0]), float(data.t[-1])
    (20.0, 40.0)
    """
    t0, t1 = number_pair("window", window, "(t0, t1)")
    if not (np.isfinite(t0) and np.isfinite(t1) and 0 <= t0 < t1):
        raise ValidationError(f"window: expected finite 0 <= t0 < t1, got ({t0}, {t1})")
    n_samples = positive_int("n_samples", n_samples, minimum=2)
    noise_variance = nonnegative_float("noise_variance", noise_variance)
    if noise_variance > 0 and rng is None:
        raise ValidationError("rng: noise_variance > 0 needs an explicit seed or numpy.random.Generator")
    if isinstance(system, NonlinearSystem) and isinstance(generator, SignalGenerator):  # else simulate says so
        check_memory("n_samples", n_samples, lambda n: _collected_bytes(n, system, generator),
                     "the trajectory of w, x and y")
    trajectory = simulate(system, generator, np.linspace(t0, t1, n_samples), x0, **solver_options)
    check_neutrally_stable(generator, trajectory.t, trajectory.omega)
    return Dataset.from_trajectory(trajectory, noise_variance, rng, generator, system.strictly_proper)
