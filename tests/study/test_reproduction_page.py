"""docs/reproduction.md against the committed study: its numbers are those of fits.csv, and rows recompute."""

import json
from pathlib import Path

import pytest

from momentmatch.study.claims import claims_markdown
from momentmatch.study.records import read_fits_csv
from momentmatch.study.report import fit_table_markdown, provenance_path
from momentmatch.study.runner import Task, run_task
from momentmatch.study.summary import format_fit, summarize

ROOT = Path(__file__).resolve().parents[2]
FITS = ROOT / "docs" / "reproduction" / "fits.csv"
PAGE = ROOT / "docs" / "reproduction.md"


@pytest.fixture(scope="module")
def study():
    config = json.loads(provenance_path(FITS).read_text())["config"]
    return config, [record for _, record in read_fits_csv(FITS)]


def test_every_task_of_the_study_is_done_or_failed_with_its_error(study):
    config, rows = study
    assert len(rows) == config["runs"] * len(config["benchmarks"]) * len(config["methods"])
    assert all(r.status == "done" or (r.status == "failed" and r.error) for r in rows)


def test_the_page_shows_the_fit_table_and_the_claims_of_fits_csv(study):
    config, rows = study
    benchmarks, methods = config["benchmarks"], list(config["methods"])
    page = PAGE.read_text()
    assert fit_table_markdown(summarize(rows, benchmarks, methods)) in page
    assert claims_markdown(rows, benchmarks, methods) in page


def test_the_readme_line_has_the_medians_of_s2_and_s1_periodic(study):
    config, rows = study
    summaries = summarize(rows, config["benchmarks"], list(config["methods"]))
    line = next(l for l in (ROOT / "README.md").read_text().splitlines() if "docs/reproduction.md" in l and "|" in l)
    for benchmark in ("s2", "s1-periodic"):
        for s in summaries:
            if s.benchmark == benchmark:
                assert format_fit(s.median) in line, (benchmark, s.method)


@pytest.mark.parametrize("method", ["m1", "m1-printed"])
def test_a_row_recomputes_from_its_seed_to_its_recorded_fit(study, method):
    config, rows = study
    row = next(r for r in rows if r.benchmark == "s2" and r.method == method and r.status == "done")
    result = run_task(Task(row.benchmark, row.method, row.run, row.seed, config["methods"][method]))
    assert result.record.status == "done"
    # The same program on the same seed: equal but for the last bits a BLAS of another CPU may change.
    assert result.record.fit == pytest.approx(row.fit, rel=1e-12, abs=0)
