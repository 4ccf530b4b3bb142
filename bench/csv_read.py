"""Reading a CSV of measured data: ``Dataset.from_csv`` against ``np.loadtxt`` on the same file.

The file has ``--rows`` rows of ``t, omega_1, omega_2, z_1``, written by
``Dataset.to_csv`` (floats by ``repr``). Each reader runs ``--repeats`` times; the
table gives medians, and each one's ratio to ``np.loadtxt`` in the same run. The
decimal-comma file is the same data, ``;``-delimited; ``np.loadtxt`` cannot read
it, so its ratio is to the plain file's ``np.loadtxt``. The cell-by-cell row is the
path that names a bad cell, which a well-formed file never takes.

    python bench/csv_read.py [--rows 1000000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from _timing import median_seconds

import momentmatch as mm
from momentmatch.csv_io import CsvTable


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 100.0, args.rows)
    data = mm.Dataset(t, np.column_stack((np.cos(t), -np.sin(t))), np.cos(t) + 0.01 * rng.standard_normal(t.size))
    with tempfile.TemporaryDirectory() as tmp:
        plain, european = Path(tmp) / "plain.csv", Path(tmp) / "european.csv"
        data.to_csv(plain)
        european.write_text(plain.read_text().replace(",", ";").replace(".", ","))
        readers = {
            "np.loadtxt": lambda: np.loadtxt(plain, delimiter=",", skiprows=1),
            "Dataset.from_csv": lambda: mm.Dataset.from_csv(plain),
            "Dataset.from_csv, ';' and decimal ','": lambda: mm.Dataset.from_csv(european, delimiter=";",
                                                                                 decimal=","),
        }
        if args.rows <= 200_000:  # minutes at 10^6 rows
            readers["cell by cell (the error path)"] = lambda: CsvTable(plain, "")._cell_by_cell([0, 1, 2, 3], [], ".")
        medians = {}
        for name, read in readers.items():
            medians[name], _ = median_seconds(read, args.repeats)
        base = medians["np.loadtxt"]
        print(f"{args.rows} rows, {plain.stat().st_size / 2**20:.0f} MiB, medians of {args.repeats}")
        print("| reader | median s | vs np.loadtxt |")
        print("| --- | ---: | ---: |")
        for name, seconds in medians.items():
            print(f"| {name} | {seconds:.3f} | {seconds / base:.2f} |")


if __name__ == "__main__":
    main()
