"""CSV files of numbers: the header and its units, the cells as numbers, and writing a file whole.

The grammar is the standard ``csv`` module's (quotes, a byte-order mark, any
one-character delimiter) and Python's ``float``; a decimal comma is read too,
which neither ``np.loadtxt`` nor ``csv`` does. The numbers of a well-formed file
are parsed by ``np.loadtxt`` (numpy's C parser). Only where it refuses a file is
the file read again cell by cell, to say on which line and in which column it
is wrong, which ``np.loadtxt`` tells only in the text of its message.
"""

from __future__ import annotations

import csv
import io
import os
import re
import warnings
from functools import cached_property
from pathlib import Path
from typing import Iterable, Optional, Sequence

import numpy as np

from .errors import ValidationError

#: A header cell: a name, and optionally its unit in brackets or parentheses (``t [s]``, ``y (V)``).
_HEADER_CELL = re.compile(r"\s*(?P<name>[^\[\](){}]*?)\s*(?:\[(?P<bracket>[^\]]*)\]|\((?P<paren>[^)]*)\))?\s*")

#: A number written with a decimal comma, for the hint that ``decimal=","`` reads it.
_DECIMAL_COMMA_NUMBER = re.compile(r"\s*[-+]?\d+,\d*([eE][-+]?\d+)?\s*")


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
        raise ValidationError(field, f"the folder {target.parent} of {target} does not exist; create it or name "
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
        raise ValidationError("delimiter", f"expected one character such as ',' or ';', got {delimiter!r}")
    if decimal not in (".", ","):
        raise ValidationError("decimal", f"expected '.' or ',', got {decimal!r}")
    if decimal == delimiter:
        raise ValidationError("decimal", f"the decimal mark {decimal!r} is also the delimiter; expected another one "
                              "(decimal commas come with delimiter=';')")


def check_delimited(path, header: list[str], example: str) -> None:
    """Raise, naming ``delimiter`` and ``decimal``, when a header of one cell looks ';'- or tab-delimited."""
    if len(header) == 1 and (";" in header[0] or "\t" in header[0]):
        mark = ";" if ";" in header[0] else "\t"
        raise ValidationError(f"the header {header[0]!r} looks {mark!r}-delimited; expected commas, as in {example}",
                              source=str(path), settings={"delimiter": mark, "decimal": ","},
                              advice=", or read it with {delimiter} (and {decimal} if its numbers have decimal commas)")


def header_units(header: list[str]) -> tuple[list[str], dict[str, str]]:
    """The header's names without their units, and the units of the cells that have one."""
    names, units = [], {}
    for cell in header:
        match = _HEADER_CELL.fullmatch(cell)
        if match is None or not match["name"]:
            names.append(cell)
            continue
        names.append(match["name"])
        unit = match["bracket"] if match["bracket"] is not None else match["paren"]
        if unit is not None and unit.strip():
            units[match["name"]] = unit.strip()
    return names, units


class CsvTable:
    """A UTF-8 CSV file (a byte-order mark is accepted) with a header row, read once.

    Parameters
    ----------
    path : path-like
    expected : str
        The header the caller expects, for the message on an empty file.
    delimiter : str
        One character, checked by :func:`check_csv_format`.

    Attributes
    ----------
    header : list of str
        The header's cells, stripped.

    Raises
    ------
    ValidationError
        When the file is empty. ``FileNotFoundError``, other ``OSError`` and
        ``UnicodeDecodeError`` pass through, for the caller to name the field.
    """

    def __init__(self, path: str | os.PathLike, expected: str, delimiter: str = ","):
        self.path, self.delimiter = path, delimiter
        with open(path, newline="", encoding="utf-8-sig") as fh:
            text = fh.read()
        lines = io.StringIO(text, newline="")  # as the file was opened: a lone CR ends a line too
        reader = csv.reader(lines, delimiter=delimiter)
        header = next(reader, None)
        if header is None:
            raise ValidationError(f"{path}: expected {expected}, the file is empty")
        self.header = [name.strip() for name in header]
        self._header_lines = reader.line_num  # a quoted cell may span lines
        self._body = text[lines.tell():]

    @cached_property
    def _rows(self) -> list[tuple[int, list[str]]]:
        """The non-empty rows after the header, each with the line it starts on: the slow path's cells."""
        reader = csv.reader(io.StringIO(self._body, newline=""), delimiter=self.delimiter)
        rows, start = [], self._header_lines + 1
        for row in reader:
            if row:
                rows.append((start, row))
            start = self._header_lines + reader.line_num + 1  # the next row starts after this one's last line
        return rows

    @cached_property
    def n_rows(self) -> int:
        """Rows after the header, blank lines not counted."""
        return len(self._rows)

    def line(self, row: int) -> int:
        """The line of the file on which row ``row`` (0 is the first after the header) starts."""
        return self._rows[row][0]

    def read(self, numbers: Sequence[int], integers: Sequence[int] = (),
             decimal: str = ".") -> tuple[np.ndarray, np.ndarray]:
        """The cells of the columns ``numbers`` as finite floats, and of ``integers`` as integers.

        Parameters
        ----------
        numbers, integers : sequence of int
            Positions in :attr:`header`, in the order of the result's columns.
        decimal : {".", ","}
            The decimal mark; ``","`` for a European export's decimal commas.

        Returns
        -------
        floats : ndarray, shape (n_rows, len(numbers))
        ints : ndarray of int64, shape (n_rows, len(integers))

        Raises
        ------
        ValidationError
            Naming the file, the line and the column: a row whose length is not
            the header's, a cell that is not a finite number (with advice where a
            decimal mark looks wrong: the error's ``settings`` name ``decimal``), or
            an integer column's cell that is not an integer.
        """
        numbers, integers = list(numbers), list(integers)
        fast = self._parsed(numbers, integers, decimal)
        return fast if fast is not None else self._cell_by_cell(numbers, integers, decimal)

    def _parsed(self, numbers: list[int], integers: list[int],
                decimal: str) -> Optional[tuple[np.ndarray, np.ndarray]]:
        """The values as ``np.loadtxt`` parses them, or None where it refuses the file or a number is not finite.

        ``np.loadtxt`` accepts no number that Python's ``float`` (or ``int``)
        refuses, so what it reads is what the cell-by-cell path would read.
        """
        body = self._body
        if decimal == ",":
            if "." in body:  # with decimal commas a point is no decimal mark: the slow path says where
                return None
            body = body.replace(",", ".")
        if not body.strip():  # no rows, or lines of blanks only, which the slow path names
            return None
        kinds = [np.int64 if j in integers else np.float64 for j in range(len(self.header))]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # a warning means a file it half read: the slow path says why
                table = np.loadtxt(io.StringIO(body, newline=None), delimiter=self.delimiter, quotechar='"', comments=None,
                                   dtype=[(f"c{j}", kind) for j, kind in enumerate(kinds)], ndmin=1)
        except (ValueError, Warning):
            return None
        floats = np.empty((table.size, len(numbers)))
        for i, j in enumerate(numbers):
            floats[:, i] = table[f"c{j}"]
        if not np.isfinite(floats).all():
            return None
        ints = np.empty((table.size, len(integers)), dtype=np.int64)
        for i, j in enumerate(integers):
            ints[:, i] = table[f"c{j}"]
        return floats, ints

    def _cell_by_cell(self, numbers: list[int], integers: list[int], decimal: str) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`read` by ``csv`` and ``float``, one cell at a time: the path that can say where a file is wrong."""
        header, path = self.header, self.path
        floats = np.empty((len(self._rows), len(numbers)))
        ints = np.empty((len(self._rows), len(integers)), dtype=np.int64)
        for k, (line, row) in enumerate(self._rows):
            if len(row) != len(header):
                raise ValidationError(f"{path}, line {line}: expected {len(header)} cells, got {len(row)}")
            for i, j in enumerate(numbers):
                floats[k, i] = cell_number(path, line, header[j], row[j], decimal)
            for i, j in enumerate(integers):
                try:
                    ints[k, i] = int(row[j].strip())
                except (ValueError, OverflowError):
                    raise ValidationError(f"{path}, line {line}, column {header[j]}: expected an integer, got "
                                          f"{row[j].strip()!r}") from None
        return floats, ints


def cell_number(path, line: int, column: str, cell: str, decimal: str) -> float:
    """One cell as a finite float, or the error that names its file, line and column."""
    try:
        # With decimal commas a point can only be a thousands separator, which float would misread.
        value = float(cell if decimal == "." else cell.replace(decimal, ".")) \
            if decimal == "." or "." not in cell else np.nan
    except ValueError:
        value = np.nan
    if np.isfinite(value):
        return value
    advice = ("; if the file's numbers have decimal commas, read it with {decimal}"
              if decimal == "." and _DECIMAL_COMMA_NUMBER.fullmatch(cell) else
              "; with {decimal} a point is no decimal mark (a thousands separator?), and is not read"
              if decimal == "," and "." in cell else None)
    raise ValidationError(f"expected a finite number, got {cell.strip()!r}", source=f"{path}, line {line}, column {column}",
                          advice=advice, settings={"decimal": ","} if advice else None)


def read_csv_rows(path: str | os.PathLike, expected: str,
                  delimiter: str = ",") -> tuple[list[str], list[tuple[int, list[str]]]]:
    """The stripped header and the non-empty rows, each with the line it starts on, as text cells.

    For a file of text cells (a study's ``fits.csv``); :class:`CsvTable` reads
    numbers. ``expected`` describes the header in the message for an empty file.
    """
    table = CsvTable(path, expected, delimiter)
    return table.header, table._rows


#: The layout of measured data (:meth:`Dataset.to_csv`): ``t``, ``omega_1..omega_d``, ``z_1..z_m``, ``experiment``.
_MEASURED_COLUMN = re.compile(r"(omega|z)_([1-9][0-9]*)")

#: The measured outputs may be called y (one output) or y_1..y_m, as a lab names them, for z_1..z_m.
_OUTPUT_ALIAS = re.compile(r"y(?:_([1-9][0-9]*))?")


def output_names(names: list[str]) -> list[str]:
    """``y`` (alone) or ``y_1..y_m`` as ``z_1..z_m``, where the header has no ``z_*`` column."""
    if any(_MEASURED_COLUMN.fullmatch(n) and n.startswith("z_") for n in names):
        return names
    aliases = [_OUTPUT_ALIAS.fullmatch(n) for n in names]
    if sum(1 for m in aliases if m and m[1] is None) == 1 and not any(m and m[1] for m in aliases):
        return ["z_1" if m else n for n, m in zip(names, aliases)]
    return [f"z_{m[1]}" if m and m[1] else n for n, m in zip(names, aliases)]


def measured_columns(path, header: list[str]) -> tuple[int, list[int], list[int], Optional[int]]:
    """Positions of ``t``, ``omega_1..omega_d``, ``z_1..z_m`` and ``experiment`` (or None) in a CSV header, checked.

    ``header`` holds the names without their units, ``y`` already read as ``z_1``
    (:func:`output_names`).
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
        match = _MEASURED_COLUMN.fullmatch(name)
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
