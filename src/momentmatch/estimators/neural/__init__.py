"""M3/M4: the bias-free network (network.py), its batched JAX trainer (trainer.py), the
Gamma search (search.py) and the estimator that ties them together (estimator.py)."""

from .estimator import NeuralMoment
from .search import SearchSpace
from .tuning import FastSearch, Fixed, GLISrSearch

__all__ = ["FastSearch", "Fixed", "GLISrSearch", "NeuralMoment", "SearchSpace"]
