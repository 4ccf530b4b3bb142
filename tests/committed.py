"""The committed studies behind the docs: a fits.csv with its provenance, read as the pages' tests need it."""

import importlib.util
import json
import re
from pathlib import Path

from momentmatch.study.claims import claims_markdown
from momentmatch.study.records import read_fits_csv
from momentmatch.study.report import fit_table_markdown, provenance_path
from momentmatch.study.summary import summarize

ROOT = Path(__file__).resolve().parents[1]
#: The heading of docs/reproduction.md's section on the architectures, from which on its figures are its own studies'.
ARCHITECTURES_SECTION = "\n## What the paper's future work finds"
#: An interval as the pages quote one: +0.0012 [-0.0003, +0.0041].
INTERVAL = r"[+-]\d\.\d{4} \[[+-]\d\.\d{4}, [+-]\d\.\d{4}\]"


def bench_script(name: str):
    """The performance script ``bench/NAME.py`` as a module, for the pages that show its tables."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def prose_intervals(text: str) -> list[str]:
    """Every interval that ``text`` quotes outside its tables."""
    prose = " ".join(line.strip() for line in text.splitlines() if not line.startswith("|"))
    return re.findall(INTERVAL, prose)  # lines joined: an interval may be wrapped


def read_study(fits: Path) -> tuple[dict, list]:
    """The study's configuration (from the provenance beside ``fits``) and its records."""
    return json.loads(provenance_path(fits).read_text())["config"], [record for _, record in read_fits_csv(fits)]


def page_tables(config: dict, rows: list) -> tuple[str, str]:
    """The Fit table and the claims' tables of a study, as its page must show them."""
    benchmarks, methods = config["benchmarks"], list(config["methods"])
    return fit_table_markdown(summarize(rows, benchmarks, methods)), claims_markdown(rows, benchmarks, methods)
