"""The README: a landing page whose quickstart runs as written and whose figures are the committed studies'."""

import json
import re
import tomllib
from pathlib import Path

from momentmatch.study.records import read_fits_csv
from momentmatch.study.report import provenance_path
from momentmatch.study.summary import format_fit, summarize

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
QUICK = ROOT / "docs" / "reproduction" / "quick" / "fits.csv"


def test_quickstart_runs(capsys):
    text = README.read_text()
    code = re.findall(r"```python\n(.*?)```", text[text.index("<!-- quickstart: start -->"):], re.S)[0]
    exec(compile(code, str(README), "exec"), {})
    out = capsys.readouterr().out
    fit = float(re.search(r"Fit \(17\): ([-\d.]+)", out).group(1))
    assert 0.93 < fit <= 1.0
    assert "W_hat(0) = [[0.]]" in out and "ROM attractive: True" in out
    assert "Floquet radius 0.0064, paper's 2.51" in out


def test_the_readme_is_a_landing_page_of_at_most_200_lines():
    text = README.read_text()
    assert len(text.splitlines()) <= 200
    assert text.index("<!-- quickstart: start -->") < text.index("<!-- quickstart: end -->")  # getting-started.md includes it


def test_the_headline_table_is_the_committed_quick_study():
    config = json.loads(provenance_path(QUICK).read_text())["config"]
    assert (config["name"], config["runs"], config["seed"]) == ("quick", 5, 0)
    rows = [record for _, record in read_fits_csv(QUICK)]
    summary = {(s.benchmark, s.method): s for s in summarize(rows, config["benchmarks"], list(config["methods"]))}
    methods = list(config["methods"])
    lines = [f"| {b}{' (as printed)' if b == 's1' else ''} | " + " | ".join(
        f"{format_fit(summary[b, m].median)} [{format_fit(summary[b, m].minimum)}, {format_fit(summary[b, m].maximum)}]"
        for m in methods) + " |" for b in config["benchmarks"]]
    text = README.read_text()
    table = text[text.index("<!-- headline: start -->"):text.index("<!-- headline: end -->")]
    assert table.splitlines()[3:] == lines


def test_the_citation_file_has_the_package_version():
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert re.search(rf"^version: {re.escape(version)}$", (ROOT / "CITATION.cff").read_text(), re.M)
