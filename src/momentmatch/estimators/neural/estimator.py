"""M3/M4: the bias-free feed-forward network of Section 4, tuned as in Section 5."""

from __future__ import annotations

import math
from typing import Any, Mapping, Optional

import numpy as np

from ..._checks import positive_int
from ...errors import MomentMatchError, MomentMatchWarning, ValidationError, warn
from ...extras import require_extra
from ...optim import GLISr, check_budget
from ...progress import Reporter, check_verbose
from ..base import MomentEstimator
from .bagging import screened_order, train_on_splits, twin_trained, validation_split
from .multifidelity import DEFAULT_TRAININGS, WAVE_SIZE, fast_search
from .network import check_activation, forward, layer_widths
from .search import PAPER_BUDGET, PAPER_N_INITIAL, SearchSpace, gamma_search, training_seed
from .training import TrainingConfig, check_ema_decay

_HYPERPARAMETER_KEYS = ("L", "n1", "rho", "lam", "eps")

#: ``tuner="fast"``'s defaults of ``ensemble`` and ``splits``: measured by bench/tuner_curve.py.
DEFAULT_ENSEMBLE, DEFAULT_SPLITS = 1, 9

#: ``tuner="fast"``'s defaults of ``candidates`` (for one finalist; ``ensemble + 2`` for more) and
#: ``screen_splits``: measured by bench/tuner_curve.py.
DEFAULT_CANDIDATES, DEFAULT_SCREEN_SPLITS = 3, 2

#: ``tuner="fast"``'s default ``ema_decay`` (the weights' moving average): measured by bench/tuner_curve.py.
DEFAULT_EMA_DECAY = 0.9

#: The tuners: GLIS-r per (L, n1) pair (the paper's), and the fast multi-fidelity search.
_TUNERS = ("glisr", "fast")

#: The fast tuner's totals, and the per-pair names they had before (deprecated for it).
_FAST_TOTALS = (("n_trainings", "budget"), ("n_random", "n_initial"))


def _check_fast_totals(n_trainings, n_random) -> tuple[int, int]:
    """The fast tuner's ``(n_trainings, n_random)`` as ints, raising unless ``1 <= n_random < n_trainings``."""
    return check_budget(n_trainings, n_random, names=("n_trainings", "n_random"))


class NeuralMoment(MomentEstimator):
    """Neural moment estimator (11)-(12): no biases, smooth activation with phi(0) = 0.

    The network has L layers (L - 1 hidden, activation ``phi``, and a linear
    output), widths ``n_1`` and ``n_l = ceil(rho n_{l-1})``, no biases at all, and
    Glorot-uniform initial weights; so ``W_hat(0) = 0`` exactly (Proposition 1).
    Training (Section 5.1): RMSProp at learning rate ``eps`` on
    ``MSE_train + lambda sum_l ||Xi_l||_F^2`` (13), mini-batches reshuffled each
    epoch, validation MSE every epoch, best-validation weights returned (15).
    Tuning (Section 5.2), with ``tuner="glisr"``: one GLIS-r run over (rho,
    lambda, eps) per (L, n1) pair, each with ``budget`` trainings of which
    ``n_initial`` form a Latin hypercube; the best training of all is kept
    (footnote 5). The default, ``tuner="fast"``, goes beyond the paper, at a
    small part of its cost: one TPE search over all five hyperparameters, ``n_trainings`` in
    all of which the first ``n_random`` are drawn at random, with poor trainings
    stopped early by successive halving (``multifidelity``); by default it
    validates and keeps a moving average of each training's weights
    (``ema_decay``), screens its best configurations on further splits
    (``candidates``), and averages the networks of the one chosen there trained
    on several train/validation splits (``ensemble`` configurations, ``splits``
    splits; ``bagging``), which one network chosen by the lowest validation
    MSE does not match on test data.

    Parameters
    ----------
    activation : {"gelu", "tanh"}
        GeLU ``p Phi(p)`` (M3) or tanh (M4); others raise by Proposition 1.
    layers, widths : tuple of int
        The sets of L and n1 searched.
    rho_bounds, lambda_bounds, lr_bounds : (float, float)
        Intervals of rho, lambda and eps.
    budget : int, optional
        ``tuner="glisr"``: trainings per (L, n1) pair (default 100, the paper's).
        With ``tuner="fast"`` it is deprecated: it warns and stands for
        ``n_trainings``.
    n_initial : int, optional
        ``tuner="glisr"``: initial Latin-hypercube points per pair (default 50),
        fewer than ``budget``. With ``tuner="fast"`` it is deprecated: it warns and
        stands for ``n_random``.
    n_trainings : int, optional
        ``tuner="fast"``: trainings started in all (default
        ``multifidelity.DEFAULT_TRAININGS``, chosen by measurement: a larger
        search lowers the validation MSE and not the test error).
    n_random : int, optional
        ``tuner="fast"``: trainings drawn at random before TPE models the results
        (default 27, the first wave, or fewer than ``n_trainings`` when that is
        smaller). Always fewer than ``n_trainings``.
    max_iter, batch_size : int
        K_max and the mini-batch size.
    val_fraction : float
        Share of the data held out for validation, drawn from ``seed``.
    tuner : {"fast", "glisr"}
        The fast multi-fidelity TPE search (default), or GLIS-r per pair (the
        paper's protocol). On the 51-run study the fast search is level with M2
        and beats the paper's protocol at a thirty-eighth of its CPU time
        (docs/reproduction.md). A study's ``m3``/``m4`` table without ``tuner``
        means ``"glisr"``, as it did before the default changed.
    ensemble : int, optional
        Configurations averaged: the ``ensemble`` finalists (the trainings of
        lowest validation MSE, or of lowest mean validation MSE on the screening
        splits, ``candidates``) and their twins on further splits (``splits``)
        make up the estimate, the mean of their networks (``bagging``). Each network
        is bias-free, so the mean keeps ``W_hat(0) = 0`` exactly. Choosing one
        network by the lowest of many validation MSEs over-fits the validation
        split; the mean does not. Default ``DEFAULT_ENSEMBLE`` with
        ``tuner="fast"`` (measured by bench/tuner_curve.py), 1 with
        ``tuner="glisr"`` (the paper's choice (15)-(16)). At most the number of
        trainings; not with ``hyperparameters``.
    splits : int, optional
        Train/validation splits each finalist is trained on: the search's own and
        ``splits - 1`` more, drawn from ``seed``, each early-stopped on its own
        validation set. Default ``DEFAULT_SPLITS`` with ``tuner="fast"``, 1
        (the search's split only) with ``tuner="glisr"``; not with ``hyperparameters``.
    candidates : int, optional
        Trainings screened before the finalists are chosen: the ``candidates``
        of lowest validation MSE are each trained on the ``screen_splits`` splits
        after the search's, and the ``ensemble`` of lowest mean validation MSE
        there become the finalists (``bagging.screened_order``). The search's
        lowest validation MSE, the least of dozens on one split, over-fits that
        split; the screening splits chose nothing. A twin that failed to train
        counts in the mean, so a configuration that fails on one split of few is
        not chosen. At least ``ensemble``, at most the number of trainings;
        ``ensemble`` for no screening. Default with ``tuner="fast"``:
        ``ensemble + 2`` (``DEFAULT_CANDIDATES`` for one finalist, measured by
        bench/tuner_curve.py) where ``splits`` leaves room to screen, else
        ``ensemble``; with ``tuner="glisr"``, ``ensemble``. Not with ``hyperparameters``.
    screen_splits : int, optional
        The splits the candidates are screened on (splits 2 to
        ``1 + screen_splits``), at most ``splits - 1``; the finalists' screening
        twins are members, and only the finalists train on the splits after.
        Default ``DEFAULT_SCREEN_SPLITS``; given, it needs ``candidates`` above
        ``ensemble``.
    ema_decay : float, optional
        Decay per epoch of an exponential moving average of the weights (Polyak
        averaging), in [0, 1): every training validates the average, and early
        stopping (15) keeps the average of the best epoch. It smooths the last
        iterates' mini-batch noise, which the network otherwise fits. 0: the last
        iterate, as in the paper. Default ``DEFAULT_EMA_DECAY`` with
        ``tuner="fast"`` (measured by bench/tuner_curve.py), 0 with ``tuner="glisr"``
        or ``hyperparameters`` (the paper's training of one configuration).
    hyperparameters : dict, optional
        ``dict(L=..., n1=..., rho=..., lam=..., eps=...)``: train this one
        configuration instead of tuning.
    seed : int
        Seed of the split, the tuners, the initial weights and the shuffling,
        and of the further splits and the twins' initial weights (``splits``).
    n_threads : int, optional
        Concurrent trainings on a CPU; default
        :func:`momentmatch.runtime.trainer_threads` (``MOMENTMATCH_THREADS``, else
        the number of cores).
    verbose : int
        0 (default): silent; 1: a line on stderr at most once a second with the
        trainings done and the best validation MSE so far (``momentmatch.progress``).

    Attributes
    ----------
    hyperparameters_ : dict
        The chosen gamma* with keys L, n1, rho, lam, eps.
    val_mse_ : float
        Its validation MSE J''(gamma*).
    trials_ : list of dict
        One per training: L, n1, rho, lam, eps, val_mse, best_epoch, and iterations
        (those the training actually ran, in whole epochs).
    weights_ : list of ndarray
        The trained weight matrices Xi_1..Xi_L of the first finalist's training in
        the search (without screening, the training of lowest validation MSE).
    members_ : list of list of ndarray
        The weights of every network averaged: finalist by finalist, best first,
        each followed by its twins of splits 2, 3, ... but those that failed to
        train (``bagging.twin_trained``); ``members_[0]`` is ``weights_``. One
        entry when ``ensemble`` and ``splits`` are 1.
    ensemble_, splits_ : int
        The finalists averaged (``ensemble``, or fewer where fewer trainings
        converged) and the splits each was trained on.
    candidates_, screen_splits_ : int
        The trainings screened and the splits they were screened on (``ensemble_``
        and 0: chosen by the search's validation MSE alone).
    ema_decay_ : float
        The decay of the weights' moving average the trainings used (0: none).
    best_params_ : dict
        What the fit chose, in plain Python values (JSON-ready): L, n1, rho, lam
        and eps of ``hyperparameters_``; ``"tuner"``, the tuner's name, or None
        when ``hyperparameters`` fixed the configuration; ``"ensemble"`` and
        ``"splits"``, as ``ensemble_`` and ``splits_``; ``"candidates"`` and
        ``"screen_splits"``, as ``candidates_`` and ``screen_splits_``; ``"ema_decay"``, as
        ``ema_decay_``. Read-only, computed from
        the learned attributes and the parameters ``hyperparameters`` and
        ``tuner`` (fit again after changing them).
    n_iter_ : int
        Iterations the chosen network (``weights_``) trained for, in the search
        (scikit-learn's name).

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> data = mm.collect_data(plant, gen, (20.0, 40.0), 200, noise_variance=1e-6, rng=0)
    >>> est = mm.NeuralMoment(hyperparameters=dict(L=2, n1=20, rho=1.0, lam=1e-6, eps=1e-2),
    ...                       max_iter=500, seed=0).fit(data)
    >>> est.hyperparameters_["L"], len(est.trials_)
    (2, 1)
    >>> truth = mm.simulate(plant, gen, np.linspace(40.0, 50.0, 200))
    >>> bool(mm.fit_index(truth.y, est.predict(truth.omega)) > 0.9)
    True
    >>> est.predict(np.zeros((1, 2)), check_extrapolation=False)       # no biases: W_hat(0) = 0
    array([[0.]])
    """

    #: The searches' optimizers: each (L, n1) pair's for ``tuner="glisr"`` (see
    #: :func:`.search.gamma_search`'s ``make_tuner``), and the Optuna sampler's factory
    #: for ``tuner="fast"`` (:func:`.multifidelity.fast_search`'s ``make_sampler``;
    #: None: TPE). A subclass may replace them to run the same schedules with another
    #: optimizer, as the random baselines of bench/tuner_quality.py do.
    _make_tuner = GLISr
    _make_sampler = None
    install_extra = "neural"

    def __init__(
        self,
        activation: str = "gelu",
        layers=(2, 3, 4, 5),
        widths=(20, 30, 40),
        rho_bounds=(0.1, 1.0),
        lambda_bounds=(1e-6, 1e-1),
        lr_bounds=(1e-5, 1e-1),
        budget: Optional[int] = None,
        n_initial: Optional[int] = None,
        n_trainings: Optional[int] = None,
        n_random: Optional[int] = None,
        max_iter: int = 5000,
        batch_size: int = 256,
        val_fraction: float = 0.2,
        tuner: str = "fast",
        ensemble: Optional[int] = None,
        splits: Optional[int] = None,
        candidates: Optional[int] = None,
        screen_splits: Optional[int] = None,
        ema_decay: Optional[float] = None,
        hyperparameters: Optional[Mapping[str, Any]] = None,
        seed: int = 0,
        n_threads: Optional[int] = None,
        verbose: int = 0,
    ):
        self.activation = activation
        self.layers = layers
        self.widths = widths
        self.rho_bounds = rho_bounds
        self.lambda_bounds = lambda_bounds
        self.lr_bounds = lr_bounds
        self.budget = budget
        self.n_initial = n_initial
        self.n_trainings = n_trainings
        self.n_random = n_random
        self.max_iter = max_iter
        self.batch_size = batch_size
        self.val_fraction = val_fraction
        self.tuner = tuner
        self.ensemble = ensemble
        self.splits = splits
        self.candidates = candidates
        self.screen_splits = screen_splits
        self.ema_decay = ema_decay
        self.hyperparameters = hyperparameters
        self.seed = seed
        self.n_threads = n_threads
        self.verbose = verbose

    def _validated(self) -> dict:
        if not isinstance(self.tuner, str) or self.tuner not in _TUNERS:
            raise ValidationError("tuner", f"expected one of {', '.join(_TUNERS)}, got {self.tuner!r}")
        if self.tuner == "fast":
            budget = n_initial = None
            totals = {}
            for new, old in _FAST_TOTALS:
                value = getattr(self, new)
                if getattr(self, old) is not None:
                    if value is not None:
                        raise ValidationError(f"{old}, {new}: got both; with tuner='fast' give {new} only "
                                              f"({old} counts per (L, n1) pair, for tuner='glisr')")
                    warn(f"NeuralMoment: {old} with tuner='fast' is deprecated and will be removed in 0.3.0; use "
                         f"{new}={getattr(self, old)!r} ({old} counts per (L, n1) pair, for tuner='glisr')",
                         DeprecationWarning)
                    value = getattr(self, old)
                totals[new] = value
            # None: the fast tuner's own (DEFAULT_TRAININGS; n_random from it), set by fit.
            n_trainings = totals["n_trainings"]
            n_trainings = None if n_trainings is None else positive_int("n_trainings", n_trainings, minimum=2)
            n_random = None if totals["n_random"] is None else positive_int("n_random", totals["n_random"])
            if n_trainings is not None and n_random is not None:
                _check_fast_totals(n_trainings, n_random)
        else:
            for new, _ in _FAST_TOTALS:
                if getattr(self, new) is not None:
                    raise ValidationError(new, f"only tuner='fast' takes it, got {getattr(self, new)!r} with "
                                          f"tuner={self.tuner!r} (which takes budget and n_initial per (L, n1) pair)")
            budget, n_initial = check_budget(PAPER_BUDGET if self.budget is None else self.budget,
                                             PAPER_N_INITIAL if self.n_initial is None else self.n_initial)
            n_trainings = n_random = None
        space = SearchSpace(self.layers, self.widths, self.rho_bounds, self.lambda_bounds, self.lr_bounds)
        hyperparameters = None if self.hyperparameters is None else _check_hyperparameters(self.hyperparameters)
        trainings = (n_trainings or DEFAULT_TRAININGS) if self.tuner == "fast" else budget * len(space.pairs)
        if hyperparameters is not None:
            for name in ("ensemble", "splits", "candidates", "screen_splits"):
                if getattr(self, name) is not None:
                    raise ValidationError(name, "hyperparameters= trains one network, so there is no ensemble or "
                                          f"configuration to choose; got {name}={getattr(self, name)!r} (leave it out)")
        ensemble, splits = self._checked_ensemble(hyperparameters, trainings)
        candidates, screen_splits = self._checked_screening(hyperparameters, trainings, ensemble, splits)
        val_fraction = self.val_fraction
        if isinstance(val_fraction, bool) or not (isinstance(val_fraction, (int, float)) and 0.0 < val_fraction < 1.0):
            raise ValidationError("val_fraction", f"expected a number in (0, 1), got {val_fraction!r}")
        return {
            "activation": check_activation(self.activation),
            "space": space,
            "budget": budget,
            "n_initial": n_initial,
            "n_trainings": n_trainings,
            "n_random": n_random,
            "max_iter": positive_int("max_iter", self.max_iter),
            "batch_size": positive_int("batch_size", self.batch_size),
            "val_fraction": float(val_fraction),
            "tuner": self.tuner,
            "ensemble": ensemble,
            "splits": splits,
            "candidates": candidates,
            "screen_splits": screen_splits,
            "ema_decay": check_ema_decay((DEFAULT_EMA_DECAY if self.tuner == "fast" and hyperparameters is None else 0.0)
                                         if self.ema_decay is None else self.ema_decay),
            "hyperparameters": hyperparameters,
            "seed": positive_int("seed", self.seed, minimum=0),
            "n_threads": None if self.n_threads is None else positive_int("n_threads", self.n_threads),
            "verbose": check_verbose(self.verbose),
        }

    def _checked_ensemble(self, hyperparameters, trainings: int) -> tuple[int, int]:
        """``(ensemble, splits)`` as ints: the tuner's defaults, or the values given; ``ensemble <= trainings``."""
        fast = self.tuner == "fast" and hyperparameters is None
        ensemble = (DEFAULT_ENSEMBLE if fast else 1) if self.ensemble is None else positive_int("ensemble", self.ensemble)
        splits = (DEFAULT_SPLITS if fast else 1) if self.splits is None else positive_int("splits", self.splits)
        if ensemble > trainings:
            what = "n_trainings" if self.tuner == "fast" else "budget x (L, n1) pairs"
            raise ValidationError("ensemble", f"expected at most the {trainings} trainings of the search ({what}), "
                                  f"got {ensemble}")
        return ensemble, splits

    def _checked_screening(self, hyperparameters, trainings: int, ensemble: int, splits: int) -> tuple[int, int]:
        """``(candidates, screen_splits)`` as ints, ``(ensemble, 0)`` for no screening.

        Screening (``candidates > ensemble``) needs ``screen_splits`` of the
        ``splits - 1`` splits after the search's. Left out, ``candidates`` screens
        by default with ``tuner="fast"`` where those splits and trainings exist.
        """
        screen_given = self.screen_splits is not None
        screen_splits = positive_int("screen_splits", self.screen_splits) if screen_given else DEFAULT_SCREEN_SPLITS
        if self.candidates is None:
            fast = self.tuner == "fast" and hyperparameters is None
            room = screen_splits <= splits - 1
            candidates = min(ensemble + DEFAULT_CANDIDATES - 1, trainings) if fast and room else ensemble
        else:
            candidates = positive_int("candidates", self.candidates)
            if candidates > trainings:
                raise ValidationError("candidates", f"expected at most the {trainings} trainings of the search, "
                                      f"got {candidates}")
            if candidates < ensemble:
                raise ValidationError("candidates", f"expected at least ensemble={ensemble} (the finalists are chosen "
                                      f"among the candidates), got {candidates}")
        if candidates == ensemble:
            if screen_given:
                raise ValidationError("screen_splits", f"nothing is screened with candidates={candidates} and "
                                      f"ensemble={ensemble}; got screen_splits={screen_splits} (give candidates above "
                                      f"ensemble to screen, or leave screen_splits out)")
            return candidates, 0
        if screen_splits > splits - 1:
            name = "screen_splits" if screen_given else "candidates"
            raise ValidationError(name, f"candidates={candidates} are screened on {screen_splits} splits after the "
                                  f"search's, and splits={splits} leaves {splits - 1}; expected splits >= "
                                  f"{screen_splits + 1}" + ("" if screen_given else " (or screen_splits smaller)"))
        return candidates, screen_splits

    def _min_samples(self, d_q: int, params: dict) -> tuple[int, str]:
        # At least two samples in each of the training and validation sets.
        fraction = params["val_fraction"]
        return max(4, math.ceil(2 / min(fraction, 1 - fraction))), f"val_fraction={fraction!r}"

    def _fit(self, q: np.ndarray, z: np.ndarray, params: dict) -> None:
        # JAX is slow to import, and optional: only training a network needs it.
        require_extra(self.install_extra, f"{type(self).__name__}.fit")
        from .trainer import BatchedTrainer

        train, val = validation_split(q.shape[0], params["val_fraction"], params["seed"])
        trainer = BatchedTrainer(q[train], z[train], q[val], z[val], params["activation"], params["max_iter"],
                                 params["batch_size"], n_threads=params["n_threads"], ema_decay=params["ema_decay"])
        if params["hyperparameters"] is not None:
            hp = params["hyperparameters"]
            config = TrainingConfig(hp["L"], hp["n1"], hp["rho"], hp["lam"], hp["eps"],
                                    seed=training_seed(params["seed"], 0, 0))
            results = _Reporting(trainer, Reporter("NeuralMoment", "trainings", 1, params["verbose"])).train([config])
        elif params["tuner"] == "fast":
            n_trainings = params["n_trainings"] or DEFAULT_TRAININGS
            n_random = params["n_random"] if params["n_random"] is not None else min(WAVE_SIZE, n_trainings - 1)
            n_trainings, n_random = _check_fast_totals(n_trainings, n_random)
            results = fast_search(trainer, params["space"], n_trainings, n_random, params["seed"],
                                  make_sampler=type(self)._make_sampler,
                                  reporter=Reporter("NeuralMoment", "trainings", n_trainings, params["verbose"]))
        else:
            total = params["budget"] * len(params["space"].pairs)
            results = gamma_search(_Reporting(trainer, Reporter("NeuralMoment", "trainings", total, params["verbose"])),
                                   params["space"], params["budget"], params["n_initial"], params["seed"],
                                   make_tuner=type(self)._make_tuner)
        self._choose(q, z, results, trainer, params)

    def _choose(self, q: np.ndarray, z: np.ndarray, results: list, trainer, params: dict) -> None:
        """Set the fitted attributes from every training of the search (``results``, in the order started)."""
        self.iterations_ = trainer.iterations
        # The public key "eps" is the paper's symbol for the learning rate (TrainingConfig.learning_rate).
        self.trials_ = [
            {"L": r.config.L, "n1": r.config.n1, "rho": r.config.rho, "lam": r.config.lam, "eps": r.config.learning_rate,
             "val_mse": r.val_mse, "best_epoch": r.best_epoch, "iterations": r.iterations}
            for r in results
        ]
        # Stable: of equal validation MSEs, the training started first.
        ranked = sorted((r for r in results if math.isfinite(r.val_mse)), key=lambda r: r.val_mse)
        if not ranked:
            raise MomentMatchError(
                f"NeuralMoment(activation={params['activation']!r}): every training diverged "
                "(non-finite validation MSE)"
            )
        if len(ranked) < params["ensemble"]:
            warn(f"NeuralMoment: ensemble={params['ensemble']}, but only {len(ranked)} of the {len(results)} "
                 f"trainings converged; the estimate averages those {len(ranked)}", MomentMatchWarning)
        candidates = ranked[:params["candidates"]]
        screening = len(candidates) > params["ensemble"] and params["screen_splits"] > 0
        if screening:
            screen_twins = self._twins(q, z, candidates, trainer, params, 2, 1 + params["screen_splits"])
            order = screened_order(screen_twins)[:params["ensemble"]]
            finalists, twins = [candidates[i] for i in order], [screen_twins[i] for i in order]
        else:
            finalists, twins = ranked[:params["ensemble"]], [[] for _ in ranked[:params["ensemble"]]]
        first = 2 + (params["screen_splits"] if screening else 0)
        if params["splits"] >= first:
            rest = self._twins(q, z, finalists, trainer, params, first, params["splits"])
            twins = [done + more for done, more in zip(twins, rest)]
        best = finalists[0]
        c = best.config
        self.hyperparameters_ = {"L": c.L, "n1": c.n1, "rho": c.rho, "lam": c.lam, "eps": c.learning_rate}
        self.val_mse_ = best.val_mse
        self.weights_ = best.weights
        self.n_iter_ = int(best.iterations)
        self.ensemble_, self.splits_, self.ema_decay_ = len(finalists), params["splits"], params["ema_decay"]
        self.candidates_ = len(candidates) if screening else len(finalists)
        self.screen_splits_ = params["screen_splits"] if screening else 0
        self.members_ = []
        for finalist, its_twins in zip(finalists, twins):
            self.members_.append(finalist.weights)
            self.members_.extend(r.weights for r in its_twins if twin_trained(r, finalist))
        self.activation_ = params["activation"]

    def _twins(self, q, z, finalists, trainer, params, first: int, last: int) -> list:
        """Per finalist, its twins of splits ``first`` to ``last`` (:func:`.bagging.train_on_splits`)."""
        from .trainer import BatchedTrainer

        def make_trainer(x_train, y_train, x_val, y_val):
            return BatchedTrainer(x_train, y_train, x_val, y_val, params["activation"], params["max_iter"],
                                  params["batch_size"], n_threads=1, ema_decay=params["ema_decay"])

        # A twin trains for K_max, as its finalist did: stopped at the finalist's best epoch, it did worse.
        return train_on_splits(make_trainer, q, z, [r.config for r in finalists], [trainer.n_epochs] * len(finalists),
                               last, params["val_fraction"], params["seed"], trainer.n_threads, first=first)

    def _best_params(self) -> dict:
        hp = self.hyperparameters_
        chosen = {"L": int(hp["L"]), "n1": int(hp["n1"]), **{k: float(hp[k]) for k in ("rho", "lam", "eps")}}
        tuner = None if self.hyperparameters is not None else str(self.tuner)
        return {**chosen, "tuner": tuner, "ensemble": int(self.ensemble_), "splits": int(self.splits_),
                "candidates": int(self.candidates_), "screen_splits": int(self.screen_splits_),
                "ema_decay": float(self.ema_decay_)}

    def _predict(self, q: np.ndarray) -> np.ndarray:
        outputs = [forward([np.asarray(w, dtype=float) for w in weights], q, self.activation_)
                   for weights in self.members_]
        return outputs[0] if len(outputs) == 1 else np.mean(outputs, axis=0)


class _Reporting:
    """The trainer, telling a :class:`~momentmatch.progress.Reporter` of each training it returns."""

    def __init__(self, trainer, reporter: Reporter):
        self._trainer, self._reporter = trainer, reporter

    def __getattr__(self, name):
        return getattr(self._trainer, name)

    def train(self, configs):
        results = self._trainer.train(configs)
        self._reporter.add(len(results), [r.val_mse for r in results])
        return results


def _check_hyperparameters(hp: Mapping[str, Any]) -> dict:
    """One configuration gamma = {L, n1, rho, lam, eps}, checked and normalized."""
    if not isinstance(hp, Mapping) or set(hp) != set(_HYPERPARAMETER_KEYS):
        keys = sorted(hp) if isinstance(hp, Mapping) else hp
        raise ValidationError("hyperparameters", f"expected exactly the keys {list(_HYPERPARAMETER_KEYS)}, got {keys}")
    out = {"L": positive_int(("hyperparameters", "L"), hp["L"], 2), "n1": positive_int(("hyperparameters", "n1"), hp["n1"])}
    for key in ("rho", "lam", "eps"):
        value = hp[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ValidationError(("hyperparameters", key), f"expected a positive number, got {value!r}")
        out[key] = float(value)
    layer_widths(1, 1, out["L"], out["n1"], out["rho"])  # checks rho in (0, 1]
    return out
