"""docs/reproduction.md's comparison of the architectures against its committed records (issue 36)."""

import re
from pathlib import Path

import pytest
from committed import ARCHITECTURES_SECTION, INTERVAL, bench_script, page_tables, prose_intervals, read_study

ROOT = Path(__file__).resolve().parents[2]
KEPT = ROOT / "docs" / "reproduction" / "architectures"


@pytest.fixture(scope="module")
def study():
    return bench_script("architecture_study")


@pytest.mark.parametrize("seed", [1, 2])
def test_the_page_shows_each_seeds_table_of_its_records(study, seed):
    table = study.report_markdown(seed, KEPT)
    assert "0 failed" in table.splitlines()[-1]
    assert table in (ROOT / "docs" / "reproduction.md").read_text()


def test_every_interval_the_section_quotes_is_one_of_its_tables_or_the_51_runs(study):
    page = (ROOT / "docs" / "reproduction.md").read_text()
    section = page[page.index(ARCHITECTURES_SECTION):]
    tables = [study.report_markdown(seed, KEPT) for seed in (1, 2)]
    tables.append(page_tables(*read_study(ROOT / "docs" / "reproduction" / "fits.csv"))[1])
    quoted = re.findall(INTERVAL, " ".join(line.strip() for line in section.splitlines()))  # the goals' table too
    assert len(prose_intervals(section)) >= 4 and len(quoted) >= 60
    for interval in quoted:
        assert any(interval in table for table in tables), interval


def test_every_study_of_a_seed_drew_the_same_data_for_a_run(study):
    for seed in (1, 2):
        rows = study.rows_of(seed, KEPT)
        seeds = {}
        for r in rows:
            assert seeds.setdefault((r.benchmark, r.run), r.seed) == r.seed
        assert {r.method for r in rows} >= {"m1", "m2", "mlp", "linear-plus"}
