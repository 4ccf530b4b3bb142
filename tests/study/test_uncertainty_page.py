"""docs/uncertainty.md against its committed records (issue 37)."""

import re
from pathlib import Path

import pytest
from committed import bench_script

from momentmatch.study.records import read_fits_csv

ROOT = Path(__file__).resolve().parents[2]
KEPT = ROOT / "docs" / "uncertainty"
PAGE = ROOT / "docs" / "uncertainty.md"


@pytest.fixture(scope="module")
def study():
    return bench_script("uncertainty_study")


def test_the_page_shows_the_table_of_its_records(study):
    table = study.report_markdown(read_fits_csv(KEPT / "fits.csv"))
    assert "0 failed" in table.splitlines()[-1]
    assert table in PAGE.read_text() and PAGE.read_text().count(table.splitlines()[-1]) == 1
    assert (KEPT / "reliability.png").stat().st_size > 10_000


def test_every_coverage_the_prose_quotes_is_in_the_table(study):
    table = study.report_markdown(read_fits_csv(KEPT / "fits.csv"))
    prose = " ".join(line.strip() for line in PAGE.read_text().splitlines() if not line.startswith("|"))
    quoted = re.findall(r"[01]\.\d{3} \[[01]\.\d{3}, [01]\.\d{3}\]", prose)
    assert quoted
    for interval in quoted:
        assert interval in table, interval
