"""Timing helper shared by the benchmark scripts: medians of repeated runs."""

from __future__ import annotations

import statistics
import time
from typing import Callable


def median_seconds(func: Callable[[], object], repeats: int = 5) -> tuple[float, list[float]]:
    """Median wall time of ``repeats`` calls of ``func`` (and all the samples)."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples), samples


def show(label: str, median: float, samples: list[float]) -> None:
    spread = ", ".join(f"{s:.3f}" for s in samples)
    print(f"{label:<48s} median {median:8.3f} s   ({spread})")
