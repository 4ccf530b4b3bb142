"""The paper's hyperparameter search over Gamma (Section 5.2, footnote 5).

GLIS-r handles real variables only, so one GLIS-r run searches (rho, lambda, eps)
for each (L, n1) pair, lambda and eps on a log scale, and the best training of
all pairs is kept. The initial designs of all pairs go to the batched trainer
together; after them each pair's run goes on as soon as its last training is
done, on as many threads as the trainer has, with the results of lockstep rounds.
"""

from __future__ import annotations

import math
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import zip_longest
from typing import Sequence

import numpy as np

from ..._checks import number_pair
from ...errors import ValidationError
from ...optim import GLISr
from ...seeds import derive_seed
from .architectures import PAPER_ARCHITECTURE, architecture
from .training import TrainingConfig, TrainingResult

#: The paper's protocol: 100 trainings per (L, n1) pair, 50 of them a Latin hypercube.
PAPER_BUDGET, PAPER_N_INITIAL = 100, 50

#: rho linear; lambda and eps on a log scale.
LOG_SCALE = (False, True, True)


def _check_levels(name: str, values, minimum: int) -> tuple[int, ...]:
    try:
        levels = tuple(values)
    except TypeError:
        levels = ()
    if not levels or any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < minimum for v in levels):
        raise ValidationError(name, f"expected a non-empty tuple of integers >= {minimum}, got {values!r}")
    return tuple(int(v) for v in levels)


def _check_interval(name: str, bounds, upper_limit: float = math.inf) -> tuple[float, float]:
    lo, hi = number_pair(name, bounds, "(low, high)")
    if not (0.0 < lo < hi <= upper_limit):
        limit = f"0 < low < high <= {upper_limit:g}" if math.isfinite(upper_limit) else "0 < low < high"
        raise ValidationError(name, f"expected {limit}, got {bounds!r}")
    return lo, hi


@dataclass(frozen=True)
class SearchSpace:
    """Gamma = L x N x P x A x E of (16b); construction checks every field.

    Examples
    --------
    >>> import momentmatch as mm
    >>> space = mm.SearchSpace(layers=(2, 3), widths=(20, 40))
    >>> space.pairs                                   # the (L, n1) pairs GLIS-r searches one by one
    [(2, 20), (2, 40), (3, 20), (3, 40)]
    """

    layers: tuple[int, ...] = (2, 3, 4, 5)
    widths: tuple[int, ...] = (20, 30, 40)
    rho_bounds: tuple[float, float] = (0.1, 1.0)
    lambda_bounds: tuple[float, float] = (1e-6, 1e-1)
    lr_bounds: tuple[float, float] = (1e-5, 1e-1)

    def __post_init__(self) -> None:
        object.__setattr__(self, "layers", _check_levels("layers", self.layers, 2))
        object.__setattr__(self, "widths", _check_levels("widths", self.widths, 1))
        object.__setattr__(self, "rho_bounds", _check_interval("rho_bounds", self.rho_bounds, 1.0))
        object.__setattr__(self, "lambda_bounds", _check_interval("lambda_bounds", self.lambda_bounds))
        object.__setattr__(self, "lr_bounds", _check_interval("lr_bounds", self.lr_bounds))

    @property
    def pairs(self) -> list[tuple[int, int]]:
        return [(L, n1) for L in self.layers for n1 in self.widths]

    @property
    def lower(self) -> np.ndarray:
        return np.array([self.rho_bounds[0], self.lambda_bounds[0], self.lr_bounds[0]])

    @property
    def upper(self) -> np.ndarray:
        return np.array([self.rho_bounds[1], self.lambda_bounds[1], self.lr_bounds[1]])


def training_seed(seed: int, pair: int, trial: int) -> int:
    """Seed of one training (initial weights and shuffling), independent of batching."""
    return derive_seed(seed, pair, trial)


def objective(val_mse: float) -> float:
    """What the tuner minimizes: log10 J'' (16c); same minimizer, J'' spans decades."""
    return math.log10(val_mse) if 0 < val_mse < math.inf else math.inf


def search_runs(space: SearchSpace, architectures: Sequence[str] = (PAPER_ARCHITECTURE,)) -> list[tuple[str, int, int]]:
    """The (architecture, L, n1) of each GLIS-r run: every pair of ``space`` for each architecture, in turn.

    An architecture of one hidden layer whatever L (the features) has one run per n1.
    """
    return list(dict.fromkeys((name, 2 if architecture(name).one_layer else L, n1)
                              for name in architectures for L, n1 in space.pairs))


def gamma_search(trainer, space: SearchSpace, budget: int, n_initial: int, seed: int, *,
                 make_tuner=GLISr, architectures: Sequence[str] = (PAPER_ARCHITECTURE,)) -> list[TrainingResult]:
    """Run one tuner per (architecture, L, n1) of :func:`search_runs`; return every training, in the order of lockstep rounds.

    The first round, every tuner's initial design, goes to ``trainer.train`` in one
    call. After it the pairs are independent chains: a tuner proposes its next
    points only once told the last ones. ``trainer.n_threads`` threads (one if the
    trainer has no such attribute) each take the ready pair with the fewest rounds
    run, ask its tuner, train the points and tell the results. So no round waits
    for its slowest training, and one thread's acquisition runs while another
    trains (docs/design.md, "Scheduling the 12 searches"). Each tuner is asked and told in the
    order that rounds in lockstep would ask and tell it, so the search and its
    results are those of lockstep rounds, whatever the threads' timing.

    ``trainer`` is a :class:`~.trainer.BatchedTrainer`, or anything whose
    ``train(configs)`` returns one :class:`TrainingResult` per configuration, and
    is safe to call from several threads when it has ``n_threads`` above one.

    ``make_tuner(lower, upper, log_scale, budget, n_initial, seed)`` builds each
    pair's ask/tell optimizer over (rho, lambda, eps): :class:`~momentmatch.optim.GLISr`,
    the paper's, by default. Another optimizer with GLIS-r's ``ask()``, ``tell(x, f)``
    and ``done`` runs the same schedule (bench/tuner_quality.py's random baseline).
    With several ``architectures`` (:mod:`.architectures`), each has its own tuners,
    those of the first architecture first, so that the first architecture's runs
    are those of a search of it alone.
    """
    runs = search_runs(space, architectures)
    tuners = [make_tuner(space.lower, space.upper, LOG_SCALE, budget, n_initial, derive_seed(seed, k))
              for k in range(len(runs))]
    counts = [0] * len(tuners)
    rounds: list[list[list[TrainingResult]]] = [[] for _ in tuners]  # per run, per round

    def configs_of(k: int, points: np.ndarray) -> list[TrainingConfig]:
        architecture, L, n1 = runs[k]
        configs = []
        for x in points:
            configs.append(TrainingConfig(L, n1, float(x[0]), float(x[1]), float(x[2]), training_seed(seed, k, counts[k]),
                                          architecture))
            counts[k] += 1
        return configs

    def tell(k: int, points: np.ndarray, trained: list[TrainingResult]) -> None:
        for x, result in zip(points, trained):
            tuners[k].tell(x[None, :], [objective(result.val_mse)])
        rounds[k].append(trained)

    designs = [t.ask() for t in tuners]
    batch = [configs_of(k, x) for k, x in enumerate(designs)]
    trained = iter(trainer.train([c for configs in batch for c in configs]))
    for k, (points, configs) in enumerate(zip(designs, batch)):
        tell(k, points, [next(trained) for _ in configs])

    ready = [k for k, t in enumerate(tuners) if not t.done]
    lock = threading.Lock()
    stop = threading.Event()

    def take() -> int | None:
        with lock:
            if stop.is_set() or not ready:
                return None  # every pair left is in another thread's hands
            k = min(ready, key=lambda k: (len(rounds[k]), k))
            ready.remove(k)
            return k

    def work() -> None:
        try:
            while (k := take()) is not None:
                points = tuners[k].ask()
                tell(k, points, trainer.train(configs_of(k, points)))
                if not tuners[k].done:
                    with lock:
                        ready.append(k)
        except BaseException:
            stop.set()  # the other threads take no further pair
            raise

    n_threads = getattr(trainer, "n_threads", 1)
    with ThreadPoolExecutor(n_threads) as pool:
        futures = [pool.submit(work) for _ in range(n_threads)]
        try:
            for future in futures:
                future.result()
        finally:
            stop.set()  # on an interrupt, too, the threads finish their trainings and stop
    # The lockstep order: round by round, each round pair by pair.
    return [result for per_round in zip_longest(*rounds, fillvalue=[]) for trained in per_round for result in trained]
