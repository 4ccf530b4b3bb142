"""Generic black-box optimizers over a box: GLIS-r and random search (no estimator here)."""

from .box import SearchBox, check_budget, latin_hypercube
from .glisr import GLISr
from .random_search import RandomSearch

__all__ = ["GLISr", "RandomSearch", "SearchBox", "check_budget", "latin_hypercube"]
