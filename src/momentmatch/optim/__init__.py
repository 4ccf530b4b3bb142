"""Generic black-box optimizers over a box: GLIS-r and its parts (no estimator here)."""

from .box import SearchBox, check_budget, latin_hypercube
from .glisr import GLISr

__all__ = ["GLISr", "SearchBox", "check_budget", "latin_hypercube"]
