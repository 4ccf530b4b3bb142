"""The one matplotlib (Agg) set-up, the one HTML page skeleton, and the check that a page renders.

The tests and ``make docs`` open pages in headless Chromium with
:func:`rendered_dom`, to check that they render.
"""

from __future__ import annotations

import html
import re
import shutil
import subprocess
from pathlib import Path
from typing import Optional

#: The pages' style sheet: readable tables, figures no wider than the page.
STYLE = ("body{font-family:sans-serif;margin:2em;max-width:1400px}table{border-collapse:collapse}"
         "td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}"
         "td:first-child,td:nth-child(2){text-align:left}img{max-width:100%;border:1px solid #eee}")

#: Marks the page once every image has loaded, so a headless browser can check it.
IMAGES_LOADED_JS = """window.addEventListener("load", function () {
  var imgs = Array.from(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute("data-images-loaded", ok + "/" + imgs.length);
});"""
IMAGES_LOADED_SCRIPT = f"<script>\n{IMAGES_LOADED_JS}\n</script>"

#: Why a browser check does not run where Chromium is missing.
NO_CHROMIUM = "Chromium is not installed (Debian package 'chromium'; .ci/run installs it)"

#: Headless Chromium for a local file: no network, no first-run or background work.
_CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                   "--disable-background-networking", "--disable-component-update", "--disable-sync",
                   "--allow-file-access-from-files", "--virtual-time-budget=10000", "--dump-dom")


def chromium() -> Optional[str]:
    """The Chromium executable on ``PATH``, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def rendered_dom(page: Path, profile: Path, timeout: float = 120.0) -> str:
    """The DOM of the HTML file ``page`` once headless Chromium has loaded it (``profile``: a scratch folder)."""
    browser = chromium()
    if browser is None:
        raise FileNotFoundError(NO_CHROMIUM)
    return subprocess.run([browser, *_CHROMIUM_FLAGS, f"--user-data-dir={profile}", Path(page).resolve().as_uri()],
                          capture_output=True, text=True, timeout=timeout, check=False).stdout


def images_loaded(dom: str) -> Optional[tuple[int, int]]:
    """``(loaded, total)`` images of a page rendered with :data:`IMAGES_LOADED_JS`, or None if it never ran."""
    found = re.search(r'data-images-loaded="(\d+)/(\d+)"', dom)
    return None if found is None else (int(found.group(1)), int(found.group(2)))


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend: files only, no display needed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_section(file_name: str, title: str) -> str:
    """A heading and the image ``file_name`` (a file next to the page), HTML-escaped."""
    return f'<h2>{html.escape(title)}</h2><img src="{html.escape(file_name)}" alt="{html.escape(title)}">'


def write_page(path: Path, title: str, body: str) -> Path:
    """Write an HTML page: ``title`` (plain text, escaped here) and ``body`` (HTML, escaped by the caller)."""
    path.write_text(f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>{STYLE}</style></head>
<body>
{body}
{IMAGES_LOADED_SCRIPT}
</body></html>
""")
    return path
