"""What ``momentmatch fit`` and ``predict`` run: measured CSV files in, a saved model and its report out.

``momentmatch fit`` reads a :meth:`Dataset.to_csv` file, fits one method, saves
the estimator (and, given ``delta``, the reduced model (8)) with
:mod:`momentmatch.persist`, and writes ``fit_report.html`` with its figures.
``momentmatch predict`` evaluates a saved model on states read from a CSV file.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from . import interrupts, persist
from .csv_io import CsvTable, check_csv_format, check_delimited, header_units, write_csv
from .data import Dataset
from .delta import design_delta
from .errors import ValidationError
from .estimators import MomentEstimator
from .extras import require_extra
from .methods import get_method
from .pages import REPORT_FILES, write_fit_report
from .references import resolve_reference
from .rom import ReducedModel
from .systems import SignalGenerator
from .trajectory_check import TRAJECTORY_RTOL

#: Subfolder of the output folder that holds the reduced model, when ``delta`` is given.
REDUCED_MODEL_DIR = "reduced_model"

@dataclass
class FitOutcome:
    """What ``fit_csv`` made: the estimator, the reduced model (or None), and the files written."""

    estimator: MomentEstimator
    reduced_model: Optional[ReducedModel]
    report: Path


def load_fit_config(path: str | os.PathLike, method: str) -> dict[str, Any]:
    """The ``[methods.<method>]`` table of a FIT.toml (as in a study file), its keys and values checked.

    Raises
    ------
    ValidationError
        On ``config`` for a file that is missing, not TOML, or has no table for
        ``method`` (the message names the tables it has: a file written for another
        method is not silently ignored); a key or value at fault is named by its
        path, ``methods.m2.n_folds``, which is the error's ``loc``.
    """
    try:
        with open(path, "rb") as fh:
            table = tomllib.load(fh)
    except FileNotFoundError:
        raise ValidationError("config", f"no such file {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValidationError("config", f"{path} is not valid TOML: {exc}") from None
    unknown = set(table) - {"methods"}
    if unknown:
        raise ValidationError("config", f"{path} has unknown key(s) {sorted(unknown)}; expected [methods.{method}]")
    methods = table.get("methods", {})
    if not isinstance(methods, Mapping):
        raise ValidationError("config", f"methods in {path} must be a table of [methods.<name>] tables")
    if method not in methods:
        has = ", ".join(f"[methods.{name}]" for name in methods)
        raise ValidationError("config", f"{path} has no [methods.{method}] table; "
                              f"{f'it has {has}' if has else 'it has no [methods.*] table'}; add [methods.{method}] "
                              "(an empty table keeps the defaults)")
    params = methods[method]
    if not isinstance(params, Mapping):
        raise ValidationError("config", f"methods.{method} in {path} must be a table of parameters")
    try:
        get_method(method).validate(params)
    except ValidationError as exc:  # the file, then the key's path, which stays the error's location
        raise exc.within(str(path)) from exc
    return dict(params)


def resolve_generator(spec: str) -> SignalGenerator:
    """The :class:`SignalGenerator` that ``module:attribute`` names (``momentmatch.references``), checked."""
    generator = resolve_reference(spec, "generator")
    if not isinstance(generator, SignalGenerator):
        raise ValidationError("generator", f"{spec!r} is a {type(generator).__name__}, expected a SignalGenerator")
    return generator


def parse_delta(text: str, generator: SignalGenerator) -> tuple[Any, Optional[str]]:
    """``delta`` from the command line: comma-separated numbers, a ``module:attribute`` reference, or ``design``.

    ``design`` is :func:`~momentmatch.design_delta` of ``generator``: a constant
    delta that makes the reduced model (8) attractive along the generator's orbit.
    """
    if text == "design":
        return design_delta(generator), None
    if ":" in text:
        value = resolve_reference(text, "delta")
        if not callable(value) and not isinstance(value, (list, tuple, np.ndarray)):
            raise ValidationError("delta", f"{text!r} is a {type(value).__name__}, expected a function or an array")
        return value, text if callable(value) else None
    try:
        return np.array([float(v) for v in text.split(",")]), None
    except ValueError:
        raise ValidationError("delta", f"expected comma-separated numbers, module:attribute or design, got {text!r}") \
            from None


def fit_csv(data_path: str | os.PathLike | Sequence[str | os.PathLike], generator: str, method: str,
            out: str | os.PathLike,
            delta: Optional[str] = None, strictly_proper: bool = True, config: Optional[str | os.PathLike] = None,
            seed: int = 0, overwrite: bool = False, trajectory_rtol: Optional[float] = TRAJECTORY_RTOL,
            delimiter: str = ",", decimal: str = ".") -> FitOutcome:
    """Fit ``method`` to a CSV of measured data and save the model in the folder ``out``.

    Parameters
    ----------
    data_path : path-like or sequence of path-like
        A file in the format of :meth:`Dataset.to_csv` (with an ``experiment``
        column for several experiments), or several files, one experiment or
        more each (:meth:`Dataset.concatenate`).
    generator : str
        ``module:attribute`` of the :class:`SignalGenerator` that drove the data.
    method : {"m1", "m1-printed", "m2", "m3", "m4", "m5"}
    out : path-like
        The folder: the estimator, ``fit_report.html`` and its PNG figures, and with
        ``delta`` the reduced model in ``out/reduced_model``.
    delta : str, optional
        Comma-separated numbers (a constant delta), ``module:attribute``, or
        ``"design"``: :func:`~momentmatch.design_delta` of the generator.
    config : path-like, optional
        A TOML file with a ``[methods.<method>]`` table, as in a study file.
    overwrite : bool
        Write into an ``out`` that holds files already. Only this function's own
        files are replaced: the model's, the report's (:data:`REPORT_FILES`), and
        ``reduced_model/``, whose model files are deleted when this fit has no
        ``delta`` (the folder too, if that empties it), so that no reduced model of
        an earlier fit is left beside an estimator it was not made of. No other file
        is deleted. The files are written in a hidden folder (in ``out``, or beside a
        new one) and moved in at the end, so that a fit stopped by Ctrl-C or SIGTERM
        leaves ``out`` as it was.
    trajectory_rtol : float or None
        As for :class:`Dataset`: how far omega may miss the generator's flow; None
        skips the check, for an omega measured with noise.
    delimiter, decimal : str
        As for :meth:`Dataset.from_csv`: ``";"`` and ``","`` read a European export.

    Raises
    ------
    ValidationError
        On a malformed argument or file; a
        :class:`~momentmatch.errors.FolderNotEmpty` on ``out`` before anything is
        fitted when it holds files and ``overwrite`` is False.
    MissingExtraError
        Before the data are read, for a method whose extra is not installed (M3, M4
        without ``momentmatch[neural]``).
    """
    require_extra(get_method(method).estimator.install_extra, "methods")  # before the data are read
    folder = Path(os.fspath(out))
    if folder.exists() and not folder.is_dir():
        raise ValidationError("out", f"{folder} is a file; expected a folder for the model")
    if not isinstance(overwrite, bool):
        raise ValidationError("overwrite", f"expected True or False, got {overwrite!r}")
    if not overwrite:
        persist.check_empty(folder, "out")
    params = load_fit_config(config, method) if config else {}
    gen = resolve_generator(generator)
    gain, delta_ref = parse_delta(delta, gen) if delta is not None else (None, None)
    paths = [data_path] if isinstance(data_path, (str, os.PathLike)) else list(data_path)
    parts = [Dataset.from_csv(path, generator=gen, strictly_proper=strictly_proper, trajectory_rtol=trajectory_rtol,
                              delimiter=delimiter, decimal=decimal) for path in paths]
    # Each file was checked against the generator; their union needs no second check.
    data = parts[0] if len(parts) == 1 else Dataset.concatenate(parts, trajectory_rtol=None)
    staging = _staging_folder(folder)  # before the fit: a folder that cannot be written is said at once
    try:
        estimator = get_method(method).build(params, seed=seed, from_table=config is not None).fit(data)
        rom = None if gain is None else ReducedModel(gen, estimator, gain)
        estimator.save(staging, references={"generator": generator})
        if rom is not None:
            references = {"generator": generator} | ({"delta": delta_ref} if delta_ref else {})
            rom.save(staging / REDUCED_MODEL_DIR, references=references)
        write_fit_report(staging, estimator, data, method, get_method(method).label,
                         ", ".join(Path(p).name for p in paths), shown_as=folder)
        with interrupts.stops_deferred():
            _move_into_place(staging, folder)
    finally:
        shutil.rmtree(staging, ignore_errors=True)  # this fit's own folder; gone once moved
    return FitOutcome(estimator, rom, folder / REPORT_FILES[0])


def _staging_folder(folder: Path) -> Path:
    """A new hidden folder for a fit's files: inside ``folder`` if it exists, else beside it (same filesystem).

    Everything is written there first and moved in at the end, with Ctrl-C and
    SIGTERM held back while it moves: a stopped fit leaves no half-written folder.
    Its permissions are the user's umask's, as ``mkdir`` gives, not ``mkdtemp``'s
    0700: a new ``folder`` is this folder renamed.
    """
    if not folder.exists():
        folder.parent.mkdir(parents=True, exist_ok=True)
    inside = folder.exists()
    staging = Path(tempfile.mkdtemp(prefix=".fit.", suffix=".partial", dir=folder if inside else folder.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(staging, 0o777 & ~umask)
    return staging


def _move_into_place(staging: Path, folder: Path) -> None:
    """Move a fit's files from ``staging`` into ``folder``: one rename for a new folder, else file by file.

    Into an existing folder (empty, or ``overwrite``), the report's files and the
    reduced model of an earlier fit go first, so that none of them is left beside
    an estimator it was not made of; no other file is touched.
    """
    if staging.parent != folder:  # a new folder: one rename
        os.rename(staging, folder)
        return
    for name in REPORT_FILES:
        (folder / name).unlink(missing_ok=True)
    persist.remove_model(folder / REDUCED_MODEL_DIR)
    for entry in staging.iterdir():
        if entry.is_dir():  # the reduced model
            (folder / entry.name).mkdir(exist_ok=True)
            for item in entry.iterdir():
                os.replace(item, folder / entry.name / item.name)
        else:
            os.replace(entry, folder / entry.name)


def predict_csv(model: str | os.PathLike, omega_path: str | os.PathLike, out_path: str | os.PathLike,
                generator: Optional[str] = None, allow_imports: bool = False, delimiter: str = ",",
                decimal: str = ".", *, return_std: bool = False) -> int:
    """Evaluate a saved model on the ``omega_1..omega_d`` columns of a CSV; write them back with ``y_hat_*``.

    Returns the number of rows written. Numbers are written with ``repr``, so they
    read back bit for bit. ``delimiter`` and ``decimal`` are as for
    :meth:`Dataset.from_csv`; the file written has commas and decimal points.
    ``return_std`` adds a ``y_std_k`` column after each ``y_hat_k``: the standard
    deviation of ``predict(omega, return_std=True)``.
    """
    loaded = persist.load(model, generator=resolve_generator(generator) if generator else None, allow_imports=allow_imports)
    reduced = isinstance(loaded, ReducedModel)
    d = loaded.generator.d_omega if reduced else loaded.d_omega_
    omega = _read_omega(omega_path, d, delimiter, decimal)
    evaluate = loaded.steady_state_output if reduced else loaded.predict
    y_hat, y_std = evaluate(omega, return_std=True) if return_std else (evaluate(omega), None)
    y_hat = y_hat.reshape(len(omega), -1)
    names = [f"omega_{i + 1}" for i in range(d)]
    columns = [omega]
    for k in range(y_hat.shape[1]):
        names.append(f"y_hat_{k + 1}")
        columns.append(y_hat[:, k:k + 1])
        if return_std:
            names.append(f"y_std_{k + 1}")
            columns.append(y_std.reshape(len(omega), -1)[:, k:k + 1])
    write_csv(out_path, names, np.hstack(columns), field="out")
    return len(omega)


#: A column of generator states in a CSV header: ``omega_1``, ``omega_2``, ...
_OMEGA_COLUMN = re.compile(r"omega_[0-9]+")


def _read_omega(path: str | os.PathLike, d: int, delimiter: str = ",", decimal: str = ".") -> np.ndarray:
    """The model's ``omega_1..omega_d`` columns of a CSV.

    An ``omega_k`` column the model does not have (``omega_3`` for two states) is
    refused: its values would be ignored, and the rows mean other states than the
    file says. Other columns (``t``, ``z_1`` of a :meth:`Dataset.to_csv` file) are
    ignored.
    """
    wanted = [f"omega_{i + 1}" for i in range(d)]
    check_csv_format(delimiter, decimal)
    try:
        table = CsvTable(path, f"a header row {','.join(wanted)}", delimiter)
    except FileNotFoundError:
        raise ValidationError("omega", f"no such file {path}") from None
    check_delimited(path, table.header, f"'{','.join(wanted)}'")
    header, _ = header_units(table.header)  # "omega_1 [-]" is omega_1
    missing = [name for name in wanted if name not in header]
    if missing:
        raise ValidationError(f"{path}: header lacks {', '.join(missing)}; expected columns {', '.join(wanted)}")
    extra = [name for name in header if _OMEGA_COLUMN.fullmatch(name) and name not in wanted]
    if extra:
        raise ValidationError(f"{path}: column{'s' if len(extra) > 1 else ''} {', '.join(extra)} of a state the "
                              f"model does not have; expected the model's {', '.join(wanted)} (d_omega = {d}); "
                              "columns other than omega_* are ignored")
    omega, _ = table.read([header.index(name) for name in wanted], decimal=decimal)
    if not len(omega):
        raise ValidationError(f"{path}: has a header but no rows")
    return omega
