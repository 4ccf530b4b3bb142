"""The tables of docs/suite.md from a finished (or partly finished) suite study.

    python bench/suite_tables.py STUDY_FOLDER

Prints, in Markdown: the Fit table (median, min, max per benchmark and method), the
paper's claim tables (runs above 0.9, each method's median minus M2's with its
paired bootstrap interval, median CPU seconds, Floquet radii), and, for the two
harmonic ladders, Doebeli et al.'s metric from the stored test-window outputs:
the RMS output error over the test window, the second half [t_max / 2, t_max] of
each run, divided by half the peak-to-peak output (median over runs, and max).
"""

from __future__ import annotations

import argparse

import numpy as np

from momentmatch.study.claims import claims_markdown
from momentmatch.study.report import fit_table_markdown
from momentmatch.study.store import ResultStore
from momentmatch.study.summary import method_label, summarize, tuner_of

LADDERS = ("rl-ladder-100", "rl-ladder-1000")


def doebeli_error(y: np.ndarray, y_hat: np.ndarray) -> float:
    """RMS of ``y - y_hat`` divided by half the peak-to-peak of ``y``."""
    return float(np.sqrt(np.mean((y - y_hat) ** 2)) / (np.ptp(y) / 2.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder")
    args = parser.parse_args()
    with ResultStore.open_existing(args.folder) as store:
        config, rows = store.config(), store.rows()
        benchmarks, methods = config["benchmarks"], list(config["methods"])
        print(fit_table_markdown(summarize(rows, benchmarks, methods)))
        print(claims_markdown(rows, benchmarks, methods))
        labels = [method_label(m, tuner_of(rows, benchmarks[0], m)) for m in methods]
        print("\n### Doebeli et al.'s relative RMS output error over the test window, median (max) over runs\n")
        print("| benchmark | " + " | ".join(labels) + " |\n|---|" + "---|" * len(methods))
        for bench in LADDERS:
            truth = store.truth(bench)
            cells = []
            for method in methods:
                errors = [doebeli_error(truth[1], y_hat) for r in rows
                          if r.benchmark == bench and r.method == method and r.status == "done"
                          and (y_hat := store.output(bench, method, r.run)) is not None]
                cells.append(f"{np.median(errors):.2e} ({np.max(errors):.2e})" if errors else "-")
            print(f"| {bench} | " + " | ".join(cells) + " |")
        done = sum(r.status == "done" for r in rows)
        print(f"\n{done} of {len(rows)} tasks done, {sum(r.status == 'failed' for r in rows)} failed")


if __name__ == "__main__":
    main()
