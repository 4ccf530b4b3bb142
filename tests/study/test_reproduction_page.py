"""docs/reproduction.md against the committed study: its numbers are those of fits.csv, and rows recompute."""

import json
from pathlib import Path

import numpy as np
import pytest
from committed import ARCHITECTURES_SECTION, page_tables, prose_intervals, read_study

from momentmatch.study.records import read_fits_csv
from momentmatch.study.report import provenance_path
from momentmatch.study.runner import Task, run_task
from momentmatch.study.summary import format_fit, summarize

ROOT = Path(__file__).resolve().parents[2]
FITS = ROOT / "docs" / "reproduction" / "fits.csv"
PAGE = ROOT / "docs" / "reproduction.md"


@pytest.fixture(scope="module")
def study():
    return read_study(FITS)


def test_every_task_of_the_study_is_done_or_failed_with_its_error(study):
    config, rows = study
    assert len(rows) == config["runs"] * len(config["benchmarks"]) * len(config["methods"])
    assert all(r.status == "done" or (r.status == "failed" and r.error) for r in rows)


def test_the_page_shows_the_fit_table_and_the_claims_of_fits_csv(study):
    page = PAGE.read_text()
    assert all(table in page for table in page_tables(*study))


def test_the_readme_line_has_the_medians_of_s2_and_s1_periodic(study):
    config, rows = study
    methods = list(config["methods"])
    medians = {(s.benchmark, s.method): s for s in summarize(rows, config["benchmarks"], methods)}
    cells = ", ".join(f"{medians['s2', m].label} {format_fit(medians['s2', m].median)} / "
                      f"{format_fit(medians['s1-periodic', m].median)}" for m in methods)
    line = next(l for l in (ROOT / "README.md").read_text().splitlines() if "(docs/reproduction.md)" in l and "|" in l)
    assert f"| {cells} |" in line


def test_the_protocol_table_is_that_of_both_studies_records(study):
    _, rows = study
    protocol = [record for _, record in read_fits_csv(FITS.parent / "protocol" / "fits.csv")]
    mine = {(r.method, r.run): r for r in protocol}
    fast = {(r.method, r.run): r for r in rows if r.benchmark == "s2"}
    runs = sorted({r.run for r in protocol})
    assert all(mine[key].seed == fast[key].seed for key in mine)  # the same runs, the same data
    lines = [f"| {run} | {mine['m3', run].fit:.4f} | {fast['m3', run].fit:.4f} | {mine['m4', run].fit:.4f} | "
             f"{fast['m4', run].fit:.4f} | {fast['m2', run].fit:.4f} |" for run in runs]

    def median(source, method, field="fit"):
        return float(np.median([getattr(source[method, run], field) for run in runs]))

    lines.append(f"| median | {median(mine, 'm3'):.4f} | {median(fast, 'm3'):.4f} | {median(mine, 'm4'):.4f} | "
                 f"{median(fast, 'm4'):.4f} | {median(fast, 'm2'):.4f} |")
    lines.append(f"| median CPU s | {median(mine, 'm3', 'cpu_seconds'):.0f} | {median(fast, 'm3', 'cpu_seconds'):.1f} | "
                 f"{median(mine, 'm4', 'cpu_seconds'):.0f} | {median(fast, 'm4', 'cpu_seconds'):.1f} | "
                 f"{median(fast, 'm2', 'cpu_seconds'):.1f} |")
    assert "\n".join(lines) in PAGE.read_text()


def test_every_interval_the_prose_quotes_is_one_of_the_claims_tables(study):
    claims = page_tables(*study)[1]
    quoted = prose_intervals(PAGE.read_text().split(ARCHITECTURES_SECTION)[0])  # that section: its own studies'
    assert len(quoted) >= 6
    for interval in quoted:
        assert interval in claims, interval


@pytest.mark.parametrize("method", ["m1", "m1-printed"])
def test_a_row_recomputes_from_its_seed_to_its_recorded_fit(study, method):
    config, rows = study
    row = next(r for r in rows if r.benchmark == "s2" and r.method == method and r.status == "done")
    result = run_task(Task(row.benchmark, row.method, row.run, row.seed, config["methods"][method]))
    assert result.record.status == "done"
    # The same program on the same seed: equal but for the last bits a BLAS of another CPU may change.
    assert result.record.fit == pytest.approx(row.fit, rel=1e-12, abs=0)
