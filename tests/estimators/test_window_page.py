"""docs/design.md's convergence table against its committed records (issue 38)."""

import contextlib
import io
from pathlib import Path
from types import SimpleNamespace

from committed import bench_script

ROOT = Path(__file__).resolve().parents[2]
RECORDS = ROOT / "docs" / "online" / "converge.jsonl"


def test_design_shows_the_convergence_table_of_its_records():
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        bench_script("online_estimation").table(SimpleNamespace(out=RECORDS))
    page = (ROOT / "docs" / "design.md").read_text()
    tables = printed.getvalue().strip().split("\n\n")
    assert len(tables) == 2 and all(table in page for table in tables)
