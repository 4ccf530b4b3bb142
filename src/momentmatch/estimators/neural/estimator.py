"""M3/M4: the bias-free feed-forward network of Section 4, tuned as in Section 5."""

from __future__ import annotations

import math
from typing import Any, Optional, Sequence, Union

import numpy as np

from ..._checks import positive_int
from ...errors import MomentMatchError, MomentMatchWarning, ValidationError, warn
from ...extras import require_extra
from ...optim import GLISr
from ...progress import Reporter, check_verbose
from ..base import MomentEstimator
from .bagging import SPREAD_FACTOR, screened_order, train_on_splits, twin_trained, validation_split
from .multifidelity import fast_search
from .architectures import PAPER_ARCHITECTURE, architecture, check_architectures
from .network import check_activation
from .search import gamma_search, search_runs, training_seed
from .training import TrainingConfig
from .tuning import (OLD_KEYWORDS, FastSearch, Fixed, check_search, nested_params, replaced,
                     search_from_keywords, search_from_table, search_table)

#: The default of each 0.2 keyword, deprecated since 0.3.0 (``search=`` takes their place): left at it,
#: a keyword is not given. scikit-learn's own deprecations use such a marker, so ``clone`` keeps working.
DEPRECATED = "deprecated"


class NeuralMoment(MomentEstimator):
    """Neural moment estimator (11)-(12): no biases, smooth activation with phi(0) = 0.

    The network has L layers (L - 1 hidden, activation ``phi``, and a linear
    output), widths ``n_1`` and ``n_l = ceil(rho n_{l-1})``, no biases at all, and
    Glorot-uniform initial weights; so ``W_hat(0) = 0`` exactly (Proposition 1).
    Training (Section 5.1): RMSProp at learning rate ``eps`` on
    ``MSE_train + lambda sum_l ||Xi_l||_F^2`` (13), mini-batches reshuffled each
    epoch, validation MSE every epoch, best-validation weights returned (15).
    Tuning (Section 5.2) is the ``search``'s: :class:`~.tuning.GLISrSearch`
    runs one GLIS-r over (rho, lambda, eps) per (L, n1) pair, each with
    ``budget`` trainings of which ``n_initial`` form a Latin hypercube, and keeps
    the best training of all (footnote 5). The default,
    :class:`~.tuning.FastSearch`, goes beyond the paper at a small part of its
    cost: one TPE search over all five hyperparameters with successive halving
    (``multifidelity``), a moving average of each training's weights, its best
    configurations screened on further splits, and the mean of the networks of
    the one chosen there trained on several splits (``bagging``), which one
    network chosen by the lowest validation MSE does not match on test data.
    :class:`~.tuning.Fixed` trains one configuration.

    Parameters
    ----------
    activation : {"gelu", "tanh"}
        GeLU ``p Phi(p)`` (M3) or tanh (M4); others raise by Proposition 1.
    architecture : str or list of str
        The network of every training (``estimators/neural/architectures.py``):
        ``"mlp"``, the paper's (default); ``"residual"``, with identity skips
        (every hidden layer ``n1`` wide, ``rho`` unused); ``"linear-plus"``, a
        linear map, started at the least-squares fit, plus the paper's network
        (the study method ``m5``); ``"features"``, ``n1`` learned sine and cosine
        features, their output weights started in closed form (``L``, ``rho``
        and the activation unused); or
        ``"highway"``, gated skips (``rho`` unused). Each keeps ``W_hat(0) = 0``
        exactly. A list or tuple of several: the search chooses among them, one
        more categorical dimension of the fast search, one GLIS-r run per
        architecture and (L, n1) pair of the paper's;
        ``Fixed`` takes one.
    search : GLISrSearch, FastSearch or Fixed
        How the configuration is chosen (docs/design.md, "The neural search as
        objects"); its fields are nested parameters, ``search__n_trainings``. On
        the 51-run study the fast search is level with M2 and beats the paper's
        protocol at a thirty-eighth of its CPU time (docs/reproduction.md). A
        study's ``m3``/``m4`` table without ``search`` means ``GLISrSearch()``.
    max_iter, batch_size : int
        K_max and the mini-batch size.
    val_fraction : float
        Share of the data held out for validation, drawn from ``seed``.
    seed : int
        Seed of the split, the search, the initial weights and the shuffling,
        and of the further splits and the twins' initial weights.
    n_threads : int, optional
        Concurrent trainings on a CPU; default
        :func:`momentmatch.runtime.trainer_threads` (``MOMENTMATCH_THREADS``, else
        the number of cores).
    verbose : int
        0 (default): silent; 1: a line on stderr at most once a second with the
        trainings done and the best validation MSE so far (``momentmatch.progress``).
    input_scale : array_like, shape (d_q,), optional
        Fixes ``input_scale_`` in place of the data's own, so that fits of
        different data share their scaled inputs.
    layers, widths, rho_bounds, lambda_bounds, lr_bounds, budget, n_initial, n_trainings, n_random, tuner, ensemble, splits, candidates, screen_splits, ema_decay, hyperparameters
        0.2's keywords, deprecated since 0.3.0 and removed in 0.4.0: they warn,
        and stand for the search they named with 0.2's defaults
        (``persist.search_table_of_0_2``); not with ``search``.

    Attributes
    ----------
    hyperparameters_ : dict
        The chosen gamma* with keys L, n1, rho, lam, eps.
    val_mse_ : float
        Its validation MSE J''(gamma*).
    trials_ : list of dict
        One per training: L, n1, rho, lam, eps, architecture, val_mse, best_epoch,
        and iterations (those the training actually ran, in whole epochs).
    weights_ : list of ndarray
        The trained weight matrices of the first finalist's training (Xi_1..Xi_L
        for the paper's network; ``architectures.py`` for the others) in
        the search (without screening, the training of lowest validation MSE).
    members_ : list of list of ndarray
        The weights of every network averaged: finalist by finalist, best first,
        each followed by its twins of splits 2, 3, ... but those that failed to
        train (``bagging.twin_trained``); ``members_[0]`` is ``weights_``. One
        entry when ``ensemble`` and ``splits`` are 1.
    architecture_ : str
        The architecture of ``weights_``, the best training's.
    member_architectures_ : list of str
        The architecture of each of ``members_`` (a twin has its finalist's).
        ``predict(omega, return_std=True)`` gives their sample spread times
        ``bagging.SPREAD_FACTOR`` (docs/design.md, "Uncertainty bands"); it needs
        two members or more.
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
        and eps of ``hyperparameters_``; ``"tuner"``, the search's ``kind``
        (``"glisr"``, ``"fast"``), or None for ``Fixed``; ``"ensemble"`` and
        ``"splits"``, as ``ensemble_`` and ``splits_``; ``"candidates"`` and
        ``"screen_splits"``, as ``candidates_`` and ``screen_splits_``; ``"ema_decay"``, as
        ``ema_decay_``. Read-only, computed from
        the learned attributes and the parameter ``search`` (fit again after
        changing it).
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
    >>> est = mm.NeuralMoment(search=mm.Fixed(L=2, n1=20, rho=1.0, lam=1e-6, learning_rate=1e-2),
    ...                       max_iter=500, seed=0).fit(data)
    >>> est.hyperparameters_["L"], len(est.trials_)
    (2, 1)
    >>> truth = mm.simulate(plant, gen, np.linspace(40.0, 50.0, 200))
    >>> bool(mm.fit_index(truth.y, est.predict(truth.omega)) > 0.9)
    True
    >>> est.predict(np.zeros((1, 2)), check_extrapolation=False)       # no biases: W_hat(0) = 0
    array([[0.]])
    """

    #: The searches' optimizers: each (L, n1) pair's for ``GLISrSearch`` (see
    #: :func:`.search.gamma_search`'s ``make_tuner``), and the Optuna sampler's factory
    #: for ``FastSearch`` (:func:`.multifidelity.fast_search`'s ``make_sampler``;
    #: None: TPE). A subclass may replace them to run the same schedules with another
    #: optimizer, as the random baselines of bench/tuner_quality.py do.
    _make_tuner = GLISr
    _make_sampler = None
    install_extra = "neural"

    def __init__(
        self,
        activation: str = "gelu",
        *,
        architecture: Union[str, Sequence[str]] = PAPER_ARCHITECTURE,
        search=FastSearch(),
        max_iter: int = 5000,
        batch_size: int = 256,
        val_fraction: float = 0.2,
        seed: int = 0,
        n_threads: Optional[int] = None,
        verbose: int = 0,
        input_scale=None,
        layers=DEPRECATED,
        widths=DEPRECATED,
        rho_bounds=DEPRECATED,
        lambda_bounds=DEPRECATED,
        lr_bounds=DEPRECATED,
        budget=DEPRECATED,
        n_initial=DEPRECATED,
        n_trainings=DEPRECATED,
        n_random=DEPRECATED,
        tuner=DEPRECATED,
        ensemble=DEPRECATED,
        splits=DEPRECATED,
        candidates=DEPRECATED,
        screen_splits=DEPRECATED,
        ema_decay=DEPRECATED,
        hyperparameters=DEPRECATED,
    ):
        self.activation = activation
        self.architecture = architecture
        self.search = search
        self.max_iter = max_iter
        self.batch_size = batch_size
        self.val_fraction = val_fraction
        self.seed = seed
        self.n_threads = n_threads
        self.verbose = verbose
        self.input_scale = input_scale
        self.layers = layers
        self.widths = widths
        self.rho_bounds = rho_bounds
        self.lambda_bounds = lambda_bounds
        self.lr_bounds = lr_bounds
        self.budget = budget
        self.n_initial = n_initial
        self.n_trainings = n_trainings
        self.n_random = n_random
        self.tuner = tuner
        self.ensemble = ensemble
        self.splits = splits
        self.candidates = candidates
        self.screen_splits = screen_splits
        self.ema_decay = ema_decay
        self.hyperparameters = hyperparameters

    def _old_keywords(self) -> dict[str, Any]:
        """The deprecated 0.2 keywords given, by name."""
        return {name: getattr(self, name) for name in OLD_KEYWORDS if not _is_deprecated(getattr(self, name))}

    def _search(self):
        """The search that this estimator runs: ``search``, or the one its deprecated keywords mean (with a warning)."""
        old = self._old_keywords()
        if not old:
            return check_search(self.search)
        if self.search != FastSearch():
            raise ValidationError(next(iter(old)), f"give search={type(self.search).__name__}(...) alone; the "
                                  f"0.2 keywords {', '.join(old)} are deprecated, and spelled in it")
        search = search_from_keywords(**old)
        warn(f"NeuralMoment: the keywords {', '.join(old)} are deprecated since 0.3.0 and will be removed in 0.4.0; "
             f"write search={search!r}, the search they name", DeprecationWarning)
        return search

    def _validated(self) -> dict:
        search = self._search()
        val_fraction = self.val_fraction
        if isinstance(val_fraction, bool) or not (isinstance(val_fraction, (int, float)) and 0.0 < val_fraction < 1.0):
            raise ValidationError("val_fraction", f"expected a number in (0, 1), got {val_fraction!r}")
        fixed = isinstance(search, Fixed)
        architectures = check_architectures(self.architecture)
        if fixed and len(architectures) > 1:
            raise ValidationError("architecture", f"Fixed(...) trains one configuration; give one architecture, got "
                                  f"{self.architecture!r}")
        return {
            "activation": check_activation(self.activation),
            "architectures": architectures,
            "search": search,
            "space": None if fixed else search.space,
            "budget": getattr(search, "budget", None),
            "n_initial": getattr(search, "n_initial", None),
            "n_trainings": getattr(search, "n_trainings", None),
            "n_random": getattr(search, "n_random", None),
            "max_iter": positive_int("max_iter", self.max_iter),
            "batch_size": positive_int("batch_size", self.batch_size),
            "val_fraction": float(val_fraction),
            "tuner": search.kind,
            "ensemble": search.ensemble,
            "splits": search.splits,
            "candidates": search.candidates,
            "screen_splits": search.screen_splits,
            "ema_decay": float(search.ema_decay),
            "hyperparameters": ({"L": search.L, "n1": search.n1, "rho": float(search.rho), "lam": float(search.lam),
                                 "eps": float(search.learning_rate)} if fixed else None),
            "seed": positive_int("seed", self.seed, minimum=0),
            "n_threads": None if self.n_threads is None else positive_int("n_threads", self.n_threads),
            "verbose": check_verbose(self.verbose),
        }

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The parameters, as passed to ``__init__``; ``deep`` adds the search's fields, ``search__n_trainings``."""
        params = super().get_params(deep)
        return params | nested_params("search", self.search) if deep else params

    def set_params(self, **params) -> "NeuralMoment":
        """Set parameters by name; ``search__<field>`` replaces a field of the search (``search__space__layers``)."""
        nested = {key.removeprefix("search__"): value for key, value in params.items() if key.startswith("search__")}
        super().set_params(**{key: value for key, value in params.items() if not key.startswith("search__")})
        if nested:
            try:
                self.search = replaced(check_search(self.search), nested)
            except ValidationError as exc:
                raise exc.at("search") from None
            except TypeError as exc:  # a field of a nested field that it does not have
                raise ValidationError("search", f"{exc}") from None
        return self

    def __repr__(self) -> str:
        old = self._old_keywords()  # 0.2's keywords, given: the search they name is theirs, not the default
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params(deep=False).items()
                         if not _is_deprecated(v) and not (k == "search" and old))
        return f"{type(self).__name__}({args})"

    def to_state(self) -> dict[str, Any]:
        """As :meth:`MomentEstimator.to_state`, the search as its table (``tuning.search_table``)."""
        state = super().to_state()
        params = {k: v for k, v in state["params"].items() if k not in OLD_KEYWORDS}  # folded into the search
        state["params"] = params | {"search": search_table(self._search())}
        return state

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> "NeuralMoment":
        params = dict(state["params"])
        params["search"] = search_from_table(params["search"])
        return super().from_state({**state, "params": params})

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
                                    seed=training_seed(params["seed"], 0, 0), architecture=params["architectures"][0])
            results = _Reporting(trainer, Reporter("NeuralMoment", "trainings", 1, params["verbose"])).train([config])
        elif params["tuner"] == "fast":
            n_trainings, n_random = params["n_trainings"], params["n_random"]
            results = fast_search(trainer, params["space"], n_trainings, n_random, params["seed"],
                                  make_sampler=type(self)._make_sampler, architectures=params["architectures"],
                                  reporter=Reporter("NeuralMoment", "trainings", n_trainings, params["verbose"]))
        else:
            total = params["budget"] * len(search_runs(params["space"], params["architectures"]))
            results = gamma_search(_Reporting(trainer, Reporter("NeuralMoment", "trainings", total, params["verbose"])),
                                   params["space"], params["budget"], params["n_initial"], params["seed"],
                                   make_tuner=type(self)._make_tuner, architectures=params["architectures"])
        self._choose(q, z, results, trainer, params)

    def _choose(self, q: np.ndarray, z: np.ndarray, results: list, trainer, params: dict) -> None:
        """Set the fitted attributes from every training of the search (``results``, in the order started)."""
        self.iterations_ = trainer.iterations
        # The public key "eps" is the paper's symbol for the learning rate (TrainingConfig.learning_rate).
        self.trials_ = [
            {"L": r.config.L, "n1": r.config.n1, "rho": r.config.rho, "lam": r.config.lam, "eps": r.config.learning_rate,
             "architecture": r.config.architecture, "val_mse": r.val_mse, "best_epoch": r.best_epoch,
             "iterations": r.iterations}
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
        self.members_, self.member_architectures_ = [], []
        for finalist, its_twins in zip(finalists, twins):
            kept = [finalist, *(r for r in its_twins if twin_trained(r, finalist))]
            self.members_.extend(r.weights for r in kept)
            self.member_architectures_.extend(r.config.architecture for r in kept)
        self.activation_ = params["activation"]
        self.architecture_ = c.architecture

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
        chosen = {"L": int(hp["L"]), "n1": int(hp["n1"]), **{k: float(hp[k]) for k in ("rho", "lam", "eps")},
                  "architecture": str(self.architecture_)}
        kind = self._search().kind
        tuner = None if kind == "fixed" else kind
        return {**chosen, "tuner": tuner, "ensemble": int(self.ensemble_), "splits": int(self.splits_),
                "candidates": int(self.candidates_), "screen_splits": int(self.screen_splits_),
                "ema_decay": float(self.ema_decay_)}

    def _member_outputs(self, q: np.ndarray) -> list[np.ndarray]:
        return [architecture(name).forward([np.asarray(w, dtype=float) for w in weights], q, self.activation_)
                for weights, name in zip(self.members_, self.member_architectures_, strict=True)]

    def _predict(self, q: np.ndarray) -> np.ndarray:
        outputs = self._member_outputs(q)
        return outputs[0] if len(outputs) == 1 else np.mean(outputs, axis=0)

    def _predict_std(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if len(self.members_) < 2:
            raise ValidationError("return_std", "this NeuralMoment averages one network, so there is no spread to "
                                  "give a standard deviation; fit it with search=FastSearch() (its 9 splits, for "
                                  "which the band is calibrated), or a search with splits >= 2 or ensemble >= 2 "
                                  "(a band whose factor was calibrated for 9 splits)")
        outputs = self._member_outputs(q)
        # The sample spread of the members, scaled by the factor calibrated on validation runs.
        return np.mean(outputs, axis=0), SPREAD_FACTOR * np.std(outputs, axis=0, ddof=1)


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


def _is_deprecated(value) -> bool:
    return isinstance(value, str) and value == DEPRECATED
