"""The fast tuner (beyond the paper): one mixed-integer, multi-fidelity search over Gamma.

Footnote 5 of the paper: GLIS-r handles real variables only, so the paper runs one
GLIS-r per (L, n1) pair, 1200 full trainings in all, most of them on configurations
that are clearly poor after a fifth of their iterations. This tuner searches all
five hyperparameters of (16b) at once and stops poor trainings early:

- Optuna's TPE samples L and n1 as ordered integer levels of the ``layers`` and
  ``widths`` sets, rho on a linear scale, lambda and eps on a log scale;
- trainings start in waves of :data:`WAVE_SIZE`, in lockstep on the batched trainer;
- each wave is one synchronous successive-halving bracket: at each rung of
  :data:`RUNG_FRACTIONS` of K_max (1000, 2500 and 5000 of 5000 iterations) the best
  1/:data:`ETA` of the wave's trainings by validation MSE go on, the rest stop;
- a training that goes on resumes from its exact :class:`~.training.TrainingState`;
- the waves overlap, one rung apart, so that a call of the trainer always has work
  for every core.

Optuna's own pruners are asynchronous: whether a trial is stopped depends on the
order in which trials report. Our trainings run in lockstep, so the halving is
written around Optuna's ask/tell interface instead: a stopped trial is told
``PRUNED`` with its validation objective reported at the iterations it ran, which
TPE ranks below every trial that went further (Optuna's handling of pruned trials).

The search returns every training; the estimator ranks them by the lowest
validation MSE at whatever rung each stopped, as in the paper's selection
(15)-(16). Since a training's best validation MSE never rises and the best of
each rung goes on, the best is always a training of the last rung.
"""

from __future__ import annotations

import math
import warnings
from contextlib import contextmanager
from typing import Sequence

from ...seeds import derive_seed
from .architectures import PAPER_ARCHITECTURE, architecture
from .search import SearchSpace, objective, training_seed
from .training import TrainingConfig, TrainingResult

#: Trainings started together; also the default number drawn at random before TPE.
WAVE_SIZE = 27

#: Rungs as fractions of K_max: 1000, 2500 and 5000 iterations at K_max = 5000.
RUNG_FRACTIONS = (0.2, 0.5, 1.0)

#: The best 1/ETA of a rung go on to the next.
ETA = 3

#: Trainings started by default: a wave and two thirds. Measured by bench/tuner_curve.py on runs
#: that judge nothing else: a larger search lowers the validation MSE, not the test error.
DEFAULT_TRAININGS = 45


def rung_epochs(n_epochs: int) -> tuple[int, ...]:
    """The epochs at which a wave is ranked; the last is K_max's ``n_epochs``."""
    return tuple(sorted({max(1, math.ceil(f * n_epochs - 1e-9)) for f in RUNG_FRACTIONS}))


def survivors(n: int) -> int:
    """How many of ``n`` trainings at a rung go on to the next."""
    return max(1, math.ceil(n / ETA))


def wave_sizes(n_trainings: int) -> list[int]:
    """Full waves of :data:`WAVE_SIZE`, then the rest."""
    full, rest = divmod(n_trainings, WAVE_SIZE)
    return [WAVE_SIZE] * full + ([rest] if rest else [])


def planned_iterations(n_trainings: int, n_epochs: int, n_batches: int) -> int:
    """Iterations the schedule runs for ``n_trainings`` trainings, in whole epochs."""
    total = 0
    for size in wave_sizes(n_trainings):
        alive, done = size, 0
        for rung in rung_epochs(n_epochs):
            total += alive * (rung - done) * n_batches
            alive, done = survivors(alive), rung
    return total


@contextmanager
def _quiet(optuna):
    """Optuna logs every trial at INFO; keep the caller's verbosity otherwise."""
    level = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        yield
    finally:
        optuna.logging.set_verbosity(level)


def _suggest(trial, space: SearchSpace, seed: int, architectures: Sequence[str]) -> TrainingConfig:
    """A configuration from ``trial``: the dimensions of Gamma that its architecture uses, and those only.

    An architecture of constant width ignores rho, and the features ignore L as
    well; they are not suggested for it (so that the sampler does not model
    dimensions that change nothing), and the configuration takes rho = 1 (and L = 2). The paper's network
    and linear plus network use them all, in the order of the paper's search.
    """
    layers, widths = sorted(space.layers), sorted(space.widths)
    # Only a choice is suggested: one architecture leaves the sampler's draws as they were.
    name = (architectures[0] if len(architectures) == 1
            else trial.suggest_categorical("architecture", list(architectures)))
    of = architecture(name)
    L = 2 if of.one_layer else layers[trial.suggest_int("L_level", 0, len(layers) - 1)]
    n1 = widths[trial.suggest_int("n1_level", 0, len(widths) - 1)]
    rho = 1.0 if of.one_layer or of.constant_width else trial.suggest_float("rho", *space.rho_bounds)
    return TrainingConfig(
        L=L, n1=n1, rho=rho,
        lam=trial.suggest_float("lam", *space.lambda_bounds, log=True),
        # The Optuna parameter is the paper's "eps" (the public key); its name matters, since
        # multivariate TPE orders the search space by parameter name.
        learning_rate=trial.suggest_float("eps", *space.lr_bounds, log=True),
        seed=seed,
        architecture=name,
    )


class _Wave:
    """One successive-halving bracket: its trials, their states, the ones still going, the next rung."""

    def __init__(self, trials, states):
        self.trials, self.states = trials, states
        self.alive = list(range(len(trials)))
        self.rung = 0  # index of the next rung to reach


def fast_search(trainer, space: SearchSpace, n_trainings: int, n_random: int, seed: int, *,
                make_sampler=None, reporter=None,
                architectures: Sequence[str] = (PAPER_ARCHITECTURE,)) -> list[TrainingResult]:
    """Run the multi-fidelity search; return every training, in the order started.

    The waves are pipelined so that both cores stay busy: each step advances every
    wave in flight to its next rung in one call of the trainer, and a new wave is
    asked from the sampler once the previous one has passed its first rung. So at
    each step one wave runs its first rung (27 trainings), one its second (9) and one
    its last (3), and the sampler sees every rung reached so far.

    Parameters
    ----------
    trainer : BatchedTrainer
        Or anything with ``start``, ``advance``, ``result``, ``n_epochs`` and ``n_batches``.
    space : SearchSpace
    n_trainings : int
        Trainings started in all.
    n_random : int
        Trainings drawn at random before TPE models the results (its startup trials).
    seed : int
        Seed of the sampler, the initial weights and the shuffling.
    make_sampler : callable, optional
        ``make_sampler(sampler_seed)`` returns the Optuna sampler to use instead of
        TPE, for the same schedule (bench/tuner_quality.py's random baseline);
        ``sampler_seed`` is the one TPE would get. ``n_random`` is then unused.
    reporter : momentmatch.progress.Reporter, optional
        Told the trainings finished (stopped or at the last rung) after each step.
    architectures : sequence of str
        The architectures (:mod:`.architectures`) the sampler chooses among, one
        more categorical dimension; the paper's network alone by default.

    Returns
    -------
    list of TrainingResult
        Each with the iterations it ran; a stopped training's best-validation
        outcome is the one at its last rung.
    """
    import optuna  # slow to import: only the fast tuner needs it

    sampler_seed = derive_seed(seed)
    if make_sampler is None:
        # The constant liar keeps a wave's asks apart. On a known 5-D objective it
        # measured better than none (median best 0.175 against 0.259 over 6 seeds),
        # although it also counts the survivors in flight as poor.
        # Several architectures make the space conditional: group=True models each
        # architecture's dimensions jointly (multivariate TPE alone samples those
        # outside the common part one by one). One architecture keeps the paper's sampler.
        grouped = {"group": True} if len(architectures) > 1 else {}
        with warnings.catch_warnings():  # group is "experimental" in Optuna's terms since 2.8, and a plain flag
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            sampler = optuna.samplers.TPESampler(n_startup_trials=n_random, multivariate=True, constant_liar=True,
                                                 seed=sampler_seed, **grouped)
    else:
        sampler = make_sampler(sampler_seed)
    rungs = rung_epochs(trainer.n_epochs)
    sizes = wave_sizes(n_trainings)
    waves: list[_Wave] = []
    with _quiet(optuna):
        study = optuna.create_study(direction="minimize", sampler=sampler)
        while len(waves) < len(sizes) or any(w.alive and w.rung < len(rungs) for w in waves):
            if len(waves) < len(sizes) and all(w.rung > 0 for w in waves):
                trials = [study.ask() for _ in range(sizes[len(waves)])]
                waves.append(_Wave(trials, trainer.start(
                    [_suggest(t, space, training_seed(seed, 0, t.number), architectures) for t in trials])))
            flying = [w for w in waves if w.rung < len(rungs)]
            jobs = [(w, i) for w in flying for i in w.alive]
            advanced = trainer.advance([w.states[i] for w, i in jobs],
                                       [rungs[w.rung] - w.states[i].epoch for w, i in jobs])
            for (w, i), state in zip(jobs, advanced):
                w.states[i] = state
            for w in flying:
                _rank(study, w, rungs, trainer.n_batches, optuna.trial.TrialState.PRUNED)
            if reporter is not None:
                finished = sum(len(w.states) - (len(w.alive) if w.rung < len(rungs) else 0) for w in waves)
                reporter.update(finished, [s.best_val for w in waves for s in w.states])
    return [trainer.result(s) for w in waves for s in w.states]


def _rank(study, wave: _Wave, rungs: Sequence[int], n_batches: int, pruned) -> None:
    """Report a wave's rung to the sampler; stop all but the best 1/ETA, or complete the last rung."""
    rung = rungs[wave.rung]
    scores = {i: objective(wave.states[i].best_val) for i in wave.alive}
    for i in wave.alive:
        wave.trials[i].report(scores[i], step=rung * n_batches)
    wave.rung += 1
    if wave.rung == len(rungs):
        for i in wave.alive:
            study.tell(wave.trials[i], scores[i])
        return
    kept = _best(wave.alive, scores, survivors(len(wave.alive)))
    for i in sorted(set(wave.alive) - set(kept)):
        study.tell(wave.trials[i], state=pruned)
    wave.alive = kept


def _best(alive: Sequence[int], scores: dict, keep: int) -> list[int]:
    """The ``keep`` lowest scores; ties go to the training started first."""
    return sorted(sorted(alive, key=lambda i: (scores[i], i))[:keep])

