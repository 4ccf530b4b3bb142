"""The baselines of bench/tuner_quality.py: the tuners' schedules with random sampling.

Not part of the library: they only show what the library's samplers add. Each runs
one of NeuralMoment's schedules with another optimizer, through the hooks the
library gives for it (:func:`momentmatch.estimators.neural.search.gamma_search`'s
``make_tuner`` and :func:`momentmatch.estimators.neural.multifidelity.fast_search`'s
``make_sampler``, which NeuralMoment takes from its ``_make_tuner`` and
``_make_sampler`` class attributes):

  random       the paper's schedule, one search per (L, n1) pair, with RandomSearch for GLIS-r;
  fast-random  the fast tuner's schedule and iterations with Optuna's random sampler.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

import momentmatch as mm
from momentmatch.optim import SearchBox, check_budget, latin_hypercube


class RandomSearch:
    """A Latin hypercube of ``n_initial`` points, then uniform draws, ``budget`` in all.

    GLIS-r's ask/tell interface (``ask``, ``tell``, ``done``), so that it runs
    the paper's schedule in GLIS-r's place.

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


def random_sampler(seed: int):
    """Optuna's random sampler, in TPE's place in the fast tuner's schedule."""
    import optuna

    return optuna.samplers.RandomSampler(seed=seed)


class PairRandomMoment(mm.NeuralMoment):
    """NeuralMoment with ``tuner="glisr"``'s schedule, one RandomSearch per (L, n1) pair."""

    _make_tuner = RandomSearch


class FastRandomMoment(mm.NeuralMoment):
    """NeuralMoment with ``tuner="fast"``'s schedule and Optuna's random sampler."""

    _make_sampler = staticmethod(random_sampler)


def random_estimator(**params) -> PairRandomMoment:
    """The "random" baseline: ``params`` as NeuralMoment's, the tuner the paper's schedule."""
    return PairRandomMoment(tuner="glisr", **params)


def fast_random_estimator(**params) -> FastRandomMoment:
    """The "fast-random" baseline: ``params`` as NeuralMoment's, the tuner the fast schedule."""
    return FastRandomMoment(tuner="fast", **params)
