"""Pages for a person to read: the one matplotlib set-up and the one HTML page skeleton.

The study's report (``momentmatch reproduce`` / ``report``) and the fit report of a
user's own plant (``momentmatch fit``) draw their figures and write their pages here,
so both look alike and neither needs a display.
"""

from __future__ import annotations

import html
from pathlib import Path

#: The pages' style sheet: readable tables, figures no wider than the page.
STYLE = ("body{font-family:sans-serif;margin:2em;max-width:1400px}table{border-collapse:collapse}"
         "td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}"
         "td:first-child,td:nth-child(2){text-align:left}img{max-width:100%;border:1px solid #eee}")

#: Marks the page once every image has loaded, so a headless browser can check it.
IMAGES_LOADED_SCRIPT = """<script>
window.addEventListener("load", function () {
  var imgs = Array.from(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute("data-images-loaded", ok + "/" + imgs.length);
});
</script>"""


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
