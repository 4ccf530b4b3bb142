"""docs/suite.md against the committed suite study: its tables are those of suite/fits.csv, and a run recomputes."""

import json
import re
from pathlib import Path

import pytest
from committed import page_tables, read_study

from momentmatch.study.records import read_fits_csv
from momentmatch.study.report import provenance_path
from momentmatch.study.runner import Task, run_task
from momentmatch.study.summary import format_fit, summarize

ROOT = Path(__file__).resolve().parents[2]
FITS = ROOT / "docs" / "suite" / "fits.csv"
PAGE = ROOT / "docs" / "suite.md"


@pytest.fixture(scope="module")
def study():
    return read_study(FITS)


def test_the_records_are_the_suite_presets(study):
    from momentmatch.study import load_preset

    config, rows = study
    assert json.loads(provenance_path(FITS).read_text())["config_hash"] == load_preset("suite").hash
    assert all(r.status == "done" or (r.status == "failed" and r.error) for r in rows)


def test_the_page_shows_the_fit_table_and_the_claims_of_fits_csv(study):
    page = PAGE.read_text()
    assert all(table in page for table in page_tables(*study))


def test_every_interval_the_prose_quotes_is_one_of_the_claims_tables(study):
    claims = page_tables(*study)[1]
    prose = "\n".join(line for line in PAGE.read_text().splitlines() if not line.startswith("|"))
    quoted = re.findall(r"[+-]\d\.\d{4} \[[+-]\d\.\d{4}, [+-]\d\.\d{4}\]", prose)
    assert len(quoted) >= 2
    assert all(interval in claims for interval in quoted), quoted


def test_a_run_on_record_recomputes_to_the_bit(study):
    """M1 on the 1000-state ladder, run 0: the same seed gives the same data, fit and score."""
    config, rows = study
    record = next(r for r in rows if (r.benchmark, r.method, r.run) == ("rl-ladder-1000", "m1", 0))
    again = run_task(Task("rl-ladder-1000", "m1", 0, record.seed, config["methods"]["m1"])).record
    assert again.status == "done" and again.fit == record.fit


def test_the_readme_line_has_the_medians_of_the_largest_plant_and_generator(study):
    config, rows = study
    methods = list(config["methods"])
    medians = {(s.benchmark, s.method): s for s in summarize(rows, config["benchmarks"], methods)}
    cells = ", ".join(f"{medians['rl-ladder-1000', m].label} {format_fit(medians['rl-ladder-1000', m].median)} / "
                      f"{format_fit(medians['ladder-five-tone', m].median)}" for m in methods)
    line = next(l for l in (ROOT / "README.md").read_text().splitlines() if "(docs/suite.md)" in l and "|" in l)
    assert f"| {cells} |" in line
