"""``python -m momentmatch``: the command line, as the ``momentmatch`` script runs it."""

import sys

from .cli import main

sys.exit(main())
