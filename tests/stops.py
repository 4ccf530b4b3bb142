"""A stop that a library rewords: what the handlers of momentmatch.interrupts must see through."""

import os
import time


def reworded_stop(signum: int) -> None:
    """Send ``signum`` here and reword its exception, as numpy does when a comparison of structured arrays fails."""
    try:
        os.kill(os.getpid(), signum)
        time.sleep(5.0)  # the handler raises here
    except KeyboardInterrupt as stop:
        raise TypeError("Cannot compare structured arrays unless they have a common dtype.") from stop
