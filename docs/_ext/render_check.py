"""After the HTML build, open the index and the NeuralMoment page in headless Chromium.

Each must render: its title, the class's signature, and every image loaded (each
page has at least one: the index its figure, the API page its example's
thumbnail). A page that fails stops the build with the reason. Without Chromium
the check is skipped, and the build log says why.
"""

import tempfile
from pathlib import Path

from sphinx.errors import ExtensionError
from sphinx.util import logging

from momentmatch.pages import IMAGES_LOADED_JS, NO_CHROMIUM, chromium, images_loaded, rendered_dom

logger = logging.getLogger(__name__)

#: The pages checked, with text that each rendered DOM must contain.
PAGES = {
    "index.html": ["<title>momentmatch", "<h1>momentmatch"],
    "api/generated/momentmatch.NeuralMoment.html": [
        "<title>NeuralMoment", 'id="momentmatch.NeuralMoment"', '<span class="sig-name descname">',
        '<span class="pre">activation</span>', '<span class="pre">hyperparameters</span>',
    ],
}


def problems(dom: str, expected: list[str]) -> list[str]:
    """What is wrong with one rendered page: missing text, images that did not load."""
    found = [f"missing {text!r}" for text in expected if text not in dom]
    loaded = images_loaded(dom)
    if loaded is None:
        found.append("the page's load script never ran")
    elif loaded[1] == 0 or loaded[0] != loaded[1]:
        found.append(f"{loaded[0]} of {loaded[1]} images loaded")
    return found


def check_rendered(app, exception) -> None:
    if exception is not None or app.builder.name != "html":
        return
    if chromium() is None:
        logger.info(f"render check skipped: {NO_CHROMIUM}")
        return
    out = Path(app.outdir)
    with tempfile.TemporaryDirectory() as profile:
        for page, expected in PAGES.items():
            wrong = problems(rendered_dom(out / page, Path(profile)), expected)
            if wrong:
                raise ExtensionError(f"render check: {page} in headless Chromium: {'; '.join(wrong)}")
            logger.info(f"render check: {page} renders in headless Chromium")


def setup(app):
    app.add_js_file(None, body=IMAGES_LOADED_JS)
    app.connect("build-finished", check_rendered)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
