"""docs/reproduction.md's comparison of the architectures against its committed records (issue 36)."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
KEPT = ROOT / "docs" / "reproduction" / "architectures"


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("architecture_study", ROOT / "bench" / "architecture_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("seed", [1, 2])
def test_the_page_shows_each_seeds_table_of_its_records(study, seed):
    table = study.report_markdown(seed, KEPT)
    assert "0 failed" in table.splitlines()[-1]
    assert table in (ROOT / "docs" / "reproduction.md").read_text()


def test_every_study_of_a_seed_drew_the_same_data_for_a_run(study):
    for seed in (1, 2):
        rows = study.rows_of(seed, KEPT)
        seeds = {}
        for r in rows:
            assert seeds.setdefault((r.benchmark, r.run), r.seed) == r.seed
        assert {r.method for r in rows} >= {"m1", "m2", "mlp", "linear-plus"}
