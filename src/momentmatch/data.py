"""Steady-state data (9): the Dataset and its checks, and the regressor q(w) of (10)."""

from __future__ import annotations

import os
from typing import Mapping, Optional, Sequence

import numpy as np

from ._checks import as_float_array, as_rng, nonnegative_float, positive_float
from .csv_io import CsvTable, check_csv_format, header_units, measured_columns, output_names, write_csv
from .errors import ValidationError
from .simulation import Trajectory
from .systems import SignalGenerator
from .trajectory_check import TRAJECTORY_RTOL, check_trajectory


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
        raise ValidationError("strictly_proper", f"expected True or False, got {strictly_proper!r}")
    omega = as_float_array("omega", omega, (1, 2))
    omega = omega if omega.ndim == 2 else omega[None, :]
    if strictly_proper:
        return omega
    if not isinstance(generator, SignalGenerator):
        raise ValidationError("generator", "a SignalGenerator is needed to build q(w) = (w, l(w)) for a system that "
                              f"is not strictly proper, got {type(generator).__name__}")
    if omega.shape[1] != generator.d_omega:
        raise ValidationError("omega", f"expected {generator.d_omega} columns (the generator's d_omega), "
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
            raise ValidationError("t", "expected at least one sample, got none")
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
                raise ValidationError("generator", f"expected a SignalGenerator, got {type(generator).__name__}")
            if omega.shape[1] != generator.d_omega:
                raise ValidationError(
                    "omega", f"expected {generator.d_omega} columns (the generator's d_omega), got {omega.shape[1]}"
                )
            if trajectory_rtol is not None:
                check_trajectory(generator, t, omega, experiment, trajectory_rtol)
        for arr in (t, omega, z, experiment):
            arr.setflags(write=False)
        self.t, self.omega, self.z, self.experiment = t, omega, z, experiment
        if not isinstance(strictly_proper, (bool, np.bool_)):
            raise ValidationError("strictly_proper", f"expected True or False, got {strictly_proper!r}")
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
            raise ValidationError("datasets", f"expected a non-empty list of momentmatch.Dataset, got {datasets!r}")
        first = datasets[0]
        for k, other in enumerate(datasets[1:], start=1):
            for name in ("d_omega", "n_outputs", "strictly_proper"):
                if getattr(other, name) != getattr(first, name):
                    raise ValidationError("datasets", f"datasets[{k}] has {name} = {getattr(other, name)}, but "
                                          f"datasets[0] has {getattr(first, name)}; expected the same in every one")
        units: dict[str, str] = {}
        for k, d in enumerate(datasets):
            for name, unit in d.units.items():
                if units.setdefault(name, unit) != unit:
                    raise ValidationError("datasets", f"datasets[{k}] has {name} in {unit!r}, but an earlier one in "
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
            raise ValidationError("trajectory", f"expected a momentmatch.Trajectory, got {type(trajectory).__name__}")
        noise_variance = nonnegative_float("noise_variance", noise_variance)
        z = trajectory.y
        if noise_variance > 0:
            if rng is None:
                raise ValidationError("rng", "noise_variance > 0 needs an explicit seed or numpy.random.Generator")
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
        table = CsvTable(path, "a header row 't,omega_1,...,z_1,...'", delimiter)
        names, units = header_units(table.header)
        header = output_names(names)
        units = {canonical: units[name] for name, canonical in zip(names, header)
                 if name in units and canonical != "experiment"}  # labels have no unit
        t_col, omega_cols, z_cols, experiment_col = measured_columns(path, header)
        number_cols = [j for j in range(len(header)) if j != experiment_col]
        numbers, labels = table.read(number_cols, [] if experiment_col is None else [experiment_col], decimal)
        values = np.empty((numbers.shape[0], len(header)))
        values[:, number_cols] = numbers
        experiment = None if experiment_col is None else labels[:, 0]
        if experiment is not None:
            split = _restarted_experiment(experiment)
            if split is not None:
                label, first, again = split
                raise ValidationError(f"{path}, line {table.line(again)}: experiment {label} starts again (it ran "
                                      f"from line {table.line(first)}); expected each experiment's rows together")
        k = _first_time_not_increasing(values[:, t_col], np.zeros(len(values), dtype=np.int64)
                                       if experiment is None else experiment)
        if k is not None:
            restart = ("; if a second experiment starts here, add an 'experiment' column (an integer per row), "
                       "or pass each experiment's file to momentmatch fit" if experiment is None else "")
            raise ValidationError(
                f"{path}, line {table.line(k)}: expected strictly increasing times within an experiment, but "
                f"t = {float(values[k, t_col])!r} does not exceed t = {float(values[k - 1, t_col])!r} on line "
                f"{table.line(k - 1)}{restart}"
            )
        try:
            return cls(values[:, t_col], values[:, omega_cols], values[:, z_cols], generator=generator,
                       strictly_proper=strictly_proper, experiment=experiment, trajectory_rtol=trajectory_rtol,
                       units=units)
        except ValidationError as exc:
            raise exc.within(str(path)) from None


def _checked_units(units, columns: list[str]) -> dict[str, str]:
    """``units`` as a dict of column name to a non-empty unit, every name one of ``columns``."""
    if units is None:
        return {}
    if not isinstance(units, Mapping):
        raise ValidationError("units", f"expected a mapping of column name to unit, such as {{'t': 's'}}, got {units!r}")
    for name, unit in units.items():
        if name not in columns:
            raise ValidationError("units", f"unknown column {name!r}; expected one of {', '.join(columns)}")
        if not isinstance(unit, str) or not unit.strip():
            raise ValidationError("units", f"the unit of {name} must be a non-empty string, got {unit!r}")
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
            raise ValidationError(name, f"expected {others[0]} {what} (one per row of {rest}), got {n}")
    raise ValidationError(f"t, omega, z: expected one row per sample in each, got {counts['t']}, {counts['omega']} "
                          f"and {counts['z']}")


def _experiment_labels(experiment, n: int) -> np.ndarray:
    """The experiment of each sample as an int array (zeros by default), each experiment contiguous."""
    if experiment is None:
        return np.zeros(n, dtype=np.int64)
    labels = np.array(experiment)
    if labels.dtype.kind not in "iu":
        raise ValidationError("experiment", f"expected integers, one per sample, got an array of {labels.dtype}")
    if labels.shape != (n,):
        raise ValidationError("experiment", f"expected shape ({n},), one label per sample, got shape {labels.shape}")
    split = _restarted_experiment(labels)
    if split is not None:
        label, _, again = split
        raise ValidationError("experiment", f"experiment {label} is split in two (its samples start again at row "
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
        raise ValidationError("t", f"expected strictly increasing times within an experiment, but t[{k}]={float(t[k])!r} "
                              f"does not exceed t[{k - 1}]={float(t[k - 1])!r}{hint}")
