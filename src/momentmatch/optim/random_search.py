"""Random search with GLIS-r's ask/tell interface: the baseline that isolates a sampler."""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from .box import SearchBox, check_budget, latin_hypercube


class RandomSearch:
    """A Latin hypercube of ``n_initial`` points, then uniform draws, ``budget`` in all.

    Parameters
    ----------
    lower, upper, log_scale
        The :class:`~momentmatch.optim.box.SearchBox`.
    budget, n_initial : int
        Total evaluations, and how many of them form the initial design.
    seed : int
        Seed of the design and the draws.
    """

    def __init__(self, lower, upper, log_scale: Optional[Sequence[bool]] = None, budget: int = 100,
                 n_initial: int = 50, seed: int = 0):
        self.box = SearchBox(lower, upper, log_scale)
        self.budget, self.n_initial = check_budget(budget, n_initial)
        self._rng = np.random.default_rng(seed)
        self._asked = 0
        self._design = latin_hypercube(self.box.dimension, self.n_initial, self._rng)

    @property
    def done(self) -> bool:
        return self._asked >= self.budget

    def ask(self, n: Optional[int] = None) -> np.ndarray:
        """The rest of the design (at most ``n``), then ``n`` (default 1) uniform draws."""
        if self._asked < len(self._design):
            k = min(len(self._design) - self._asked, n or len(self._design))
            unit = self._design[self._asked:self._asked + k]
        else:
            k = min(n or 1, self.budget - self._asked)
            unit = self._rng.uniform(-1, 1, (k, self.box.dimension))
        self._asked += k
        return self.box.from_unit(unit)

    def tell(self, x, f) -> None:
        """Random search learns nothing from the values."""
