"""The JSON-lines stores of the performance scripts: one record a line, appended as each finishes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def read_records(store: Path) -> list[dict]:
    """Every record of ``store``, in the order written (none when the file does not exist)."""
    if not store.exists():
        return []
    return [json.loads(line) for line in store.read_text().splitlines() if line.strip()]


def append_record(store: Path, record: dict) -> None:
    """Append ``record`` as one line, so that a stopped script loses no finished measurement."""
    store.parent.mkdir(parents=True, exist_ok=True)
    with open(store, "a") as fh:
        fh.write(json.dumps(record, sort_keys=True) + "\n")


def median_iqr(values, spec: str = ".4f") -> str:
    """``"median [q1, q3]"`` of ``values`` in the format ``spec``; ``"-"`` when there are none."""
    if len(values) == 0:
        return "-"
    q1, q2, q3 = np.percentile(values, [25, 50, 75])
    return f"{q2:{spec}} [{q1:{spec}}, {q3:{spec}}]"
