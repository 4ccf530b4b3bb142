"""The documentation site's sources: an API page for every public name, and a gallery of titled examples."""

import ast
import re
from pathlib import Path

import momentmatch as mm
from momentmatch import study

ROOT = Path(__file__).resolve().parents[1]


def _autosummary_entries() -> set[str]:
    """Fully qualified names that docs/api/index.rst gives an API page."""
    entries, module = set(), None
    for line in (ROOT / "docs" / "api" / "index.rst").read_text().splitlines():
        if line.startswith(".. currentmodule::"):
            module = line.split("::")[1].strip()
        elif re.fullmatch(r"   [A-Za-z_][\w.]*", line) and module:
            entries.add(f"{module}.{line.strip()}")
    return entries


def test_every_public_name_has_an_api_page():
    pages = _autosummary_entries()
    wanted = {f"momentmatch.{n}" for n in mm.__all__} | {f"momentmatch.study.{n}" for n in study.__all__}
    assert wanted - pages == set()


def test_the_gallery_has_at_least_eight_titled_examples():
    examples = sorted((ROOT / "examples").glob("plot_*.py"))
    assert len(examples) >= 8
    for path in examples:
        doc = ast.get_docstring(ast.parse(path.read_text()))
        title, underline = doc.splitlines()[:2]
        assert title and set(underline) == {"="} and len(underline) >= len(title), path.name
        assert "plt." in path.read_text() or "matplotlib" in path.read_text(), f"{path.name} draws no figure"
