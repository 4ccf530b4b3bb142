"""Pages for a person to read: the one matplotlib set-up and HTML skeleton, its check, and the fit report.

The study's report (``momentmatch reproduce`` / ``report``) and the fit report of a
user's own plant (``momentmatch fit``) draw their figures and write their pages
with :mod:`.skeleton`, so both look alike and neither needs a display.
"""

from .fit_report import REPORT_FILES, write_fit_report
from .skeleton import (IMAGES_LOADED_JS, NO_CHROMIUM, chromium, figure_section, images_loaded, pyplot,
                       rendered_dom, write_page)

__all__ = ["IMAGES_LOADED_JS", "NO_CHROMIUM", "REPORT_FILES", "chromium", "figure_section", "images_loaded",
           "pyplot", "rendered_dom", "write_fit_report", "write_page"]
