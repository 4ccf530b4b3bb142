"""Compare two studies' fits.csv: is every Fit the same to the bit?

    python bench/compare_fits.py BEFORE/fits.csv AFTER/fits.csv [--columns fit,rom_attractive,outside_share]

Prints one line per compared column (how many rows agree exactly, as the CSV's
repr() text, which reads back bit for bit) and every row that differs; exits 1 when
a compared column differs. The hyperparameters column is shown, not compared: what
it records changes on purpose between versions (issue 20: M1's chosen degree).
"""

from __future__ import annotations

import argparse
import csv
import sys

KEY = ("benchmark", "method", "run")


def read(path: str) -> dict[tuple, dict]:
    with open(path, newline="") as fh:
        return {tuple(row[k] for k in KEY): row for row in csv.DictReader(fh)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before")
    parser.add_argument("after")
    parser.add_argument("--columns", default="seed,status,fit,rom_attractive,outside_share")
    args = parser.parse_args()
    before, after = read(args.before), read(args.after)
    if set(before) != set(after):
        print(f"rows differ: only before {sorted(set(before) - set(after))}, only after {sorted(set(after) - set(before))}")
        return 1
    keys = sorted(before, key=lambda k: (k[0], k[1], int(k[2])))
    failed = False
    for column in args.columns.split(","):
        differ = [k for k in keys if before[k][column] != after[k][column]]
        print(f"{column}: {len(keys) - len(differ)}/{len(keys)} rows identical")
        for k in differ:
            print(f"  {'/'.join(k)}: {before[k][column]!r} -> {after[k][column]!r}")
        failed |= bool(differ)
    changed = [k for k in keys if before[k]["hyperparameters"] != after[k]["hyperparameters"]]
    print(f"hyperparameters (not compared): {len(changed)}/{len(keys)} rows changed, e.g.")
    for method in dict.fromkeys(k[1] for k in changed):
        k = next(k for k in changed if k[1] == method)
        print(f"  {'/'.join(k)}: {before[k]['hyperparameters']} -> {after[k]['hyperparameters']}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
