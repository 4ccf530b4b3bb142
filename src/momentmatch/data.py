"""Steady-state data (9): the Dataset, its collection by simulation, and CSV I/O."""

from __future__ import annotations

import csv
import os
import re
import sys
from pathlib import Path
from typing import Iterable, Optional, Sequence

import numpy as np

from ._checks import (as_float_array, as_rng, check_memory, nonnegative_float, number_pair, positive_int,
                      strictly_increasing)
from .errors import SimulationError, ValidationError
from .simulation import Trajectory, simulate
from .systems import NonlinearSystem, SignalGenerator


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
        Sample times, strictly increasing.
    omega : array_like, shape (n, d_omega)
        Generator states at ``t``.
    z : array_like, shape (n,) or (n, d_y)
        Measured (noisy) outputs.
    generator : SignalGenerator, optional
        The generator that produced ``omega``; required when not strictly proper.
    strictly_proper : bool
        Whether the measured system's output ignores ``u`` (selects ``q``).

    Raises
    ------
    ValidationError
        On non-finite values, inconsistent lengths, times that do not strictly
        increase, or an ``omega`` whose width differs from the generator's.
    """

    def __init__(self, t, omega, z, generator: Optional[SignalGenerator] = None, strictly_proper: bool = True):
        t = as_float_array("t", t, 1)
        omega = as_float_array("omega", omega, (1, 2))
        z = as_float_array("z", z, (1, 2))
        if t.size == 0:
            raise ValidationError("t: expected at least one sample, got none")
        strictly_increasing("t", t)
        if omega.ndim == 1:
            omega = omega[:, None]
        if z.ndim == 1:
            z = z[:, None]
        for name, arr in (("omega", omega), ("z", z)):
            if arr.shape[0] != t.size:
                raise ValidationError(f"{name}: expected {t.size} rows (one per entry of t), got {arr.shape[0]}")
        if generator is not None:
            if not isinstance(generator, SignalGenerator):
                raise ValidationError(f"generator: expected a SignalGenerator, got {type(generator).__name__}")
            if omega.shape[1] != generator.d_omega:
                raise ValidationError(
                    f"omega: expected {generator.d_omega} columns (the generator's d_omega), got {omega.shape[1]}"
                )
        for arr in (t, omega, z):
            arr.setflags(write=False)
        self.t, self.omega, self.z = t, omega, z
        if not isinstance(strictly_proper, (bool, np.bool_)):
            raise ValidationError(f"strictly_proper: expected True or False, got {strictly_proper!r}")
        self.generator = generator
        self.strictly_proper = bool(strictly_proper)
        q = moment_input(omega, generator, self.strictly_proper)
        q.setflags(write=False)
        self.q = q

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
            f"t=[{self.t[0]:.6g}, {self.t[-1]:.6g}], strictly_proper={self.strictly_proper})"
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
        """Write columns ``t, omega_1..omega_d, z_1..z_m`` with a header row (numbers read back bit for bit)."""
        header = ["t"] + [f"omega_{i + 1}" for i in range(self.d_omega)] + [f"z_{i + 1}" for i in range(self.n_outputs)]
        write_csv(path, header, np.column_stack((self.t, self.omega, self.z)))

    @classmethod
    def from_csv(
        cls, path: str | os.PathLike, generator: Optional[SignalGenerator] = None, strictly_proper: bool = True
    ) -> "Dataset":
        """Read measured data written by :meth:`to_csv` (or by hand, same header).

        Columns are found by their names, in any order: ``t``, ``omega_1`` to
        ``omega_d`` and ``z_1`` to ``z_m``, each exactly once and numbered without
        gaps. A UTF-8 byte-order mark (as Excel writes) is accepted.

        Raises
        ------
        ValidationError
            Naming the file, and the line and column where there is one: a missing,
            duplicate or unknown column, a cell that is not a finite number, a row
            of the wrong length, times that do not strictly increase, or data that
            fail the other :class:`Dataset` checks. A ``;``-delimited file gets a hint.
        """
        header, body = read_csv_rows(path, "a header row 't,omega_1,...,z_1,...'")
        t_col, omega_cols, z_cols = _csv_columns(path, header)
        values = csv_numbers(path, header, body, range(len(header)))
        for k in range(1, len(body)):
            if values[k, t_col] <= values[k - 1, t_col]:
                raise ValidationError(
                    f"{path}, line {body[k][0]}: expected strictly increasing times, but t = {values[k, t_col]:.17g} "
                    f"does not exceed t = {values[k - 1, t_col]:.17g} on line {body[k - 1][0]}"
                )
        try:
            return cls(values[:, t_col], values[:, omega_cols], values[:, z_cols], generator=generator,
                       strictly_proper=strictly_proper)
        except ValidationError as exc:
            raise ValidationError(f"{path}: {exc}") from None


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


def read_csv_rows(path: str | os.PathLike, expected: str) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """The stripped header and the non-empty rows, with their line numbers, of a UTF-8 CSV (a BOM is accepted).

    ``expected`` describes the header in the message for an empty file.
    """
    with open(path, newline="", encoding="utf-8-sig") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValidationError(f"{path}: expected {expected}, the file is empty")
    return [name.strip() for name in rows[0]], [(line, row) for line, row in enumerate(rows[1:], start=2) if row]


def csv_numbers(path, header: list[str], body: list[tuple[int, list[str]]], columns) -> np.ndarray:
    """The cells of ``columns`` (positions in ``header``) as finite floats; errors give the file, line and column."""
    columns = list(columns)
    values = np.empty((len(body), len(columns)))
    for k, (line, row) in enumerate(body):
        if len(row) != len(header):
            raise ValidationError(f"{path}, line {line}: expected {len(header)} cells, got {len(row)}")
        for i, j in enumerate(columns):
            try:
                values[k, i] = float(row[j])
            except ValueError:
                values[k, i] = np.nan
            if not np.isfinite(values[k, i]):
                raise ValidationError(
                    f"{path}, line {line}, column {header[j]}: expected a finite number, got {row[j].strip()!r}"
                )
    return values


_CSV_COLUMN = re.compile(r"(omega|z)_([1-9][0-9]*)")


def _csv_columns(path, header: list[str]) -> tuple[int, list[int], list[int]]:
    """Positions of ``t``, ``omega_1..omega_d`` and ``z_1..z_m`` in a CSV header, checked."""
    if len(header) == 1 and ";" in header[0]:
        raise ValidationError(
            f"{path}: the header {header[0]!r} looks ';'-delimited; expected commas, as in "
            "'t,omega_1,omega_2,z_1' (re-save the file as comma-separated CSV)"
        )
    position: dict[str, int] = {}
    for i, name in enumerate(header):
        if name in position:
            raise ValidationError(f"{path}: column {name!r} appears twice (columns {position[name] + 1} and {i + 1})")
        position[name] = i
    if "t" not in position:
        raise ValidationError(f"{path}: header has no 't' column (got {', '.join(header)}); expected t, "
                              "omega_1..omega_d, z_1..z_m")
    numbered: dict[str, dict[int, int]] = {"omega": {}, "z": {}}
    for name, i in position.items():
        match = _CSV_COLUMN.fullmatch(name)
        if name != "t" and match is None:
            raise ValidationError(f"{path}: unknown column {name!r}; expected only t, omega_1..omega_d, z_1..z_m")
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
            [numbered["z"][k] for k in sorted(numbered["z"])])


#: :func:`collect_data` refuses a generator whose ``|w(t)|`` grows past this many times
#: ``|w(0)|``: the moment is defined on a neutrally stable orbit (assumption of (2)),
#: and S2's Lotka-Volterra orbit stays within 1.08 times its ``|w(0)|``.
GENERATOR_GROWTH_BOUND = 10.0


def _check_neutral_stability(generator: SignalGenerator, trajectory: Trajectory) -> None:
    norms = np.linalg.norm(trajectory.omega, axis=1)
    start = float(np.linalg.norm(generator.omega0))
    if norms.size and norms.max() > GENERATOR_GROWTH_BOUND * start:
        k = int(np.argmax(norms > GENERATOR_GROWTH_BOUND * start))
        raise SimulationError(
            f"generator: |w(t)| = {norms[k]:.3g} at t={trajectory.t[k]:.6g}, over {GENERATOR_GROWTH_BOUND:g} times "
            f"|w(0)| = {start:.3g}; expected a neutrally stable generator, whose orbit neither grows nor decays",
            float(trajectory.t[k]),
        )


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
        (the message gives the GiB needed and the largest ``N`` that fits).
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
    _check_neutral_stability(generator, trajectory)
    return Dataset.from_trajectory(trajectory, noise_variance, rng, generator, system.strictly_proper)
