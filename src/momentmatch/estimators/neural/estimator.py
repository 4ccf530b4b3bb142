"""M3/M4: the bias-free feed-forward network of Section 4, tuned as in Section 5."""

from __future__ import annotations

import math
from typing import Any, Mapping, Optional

import numpy as np

from ..._checks import positive_int
from ...errors import MomentMatchError, ValidationError
from ...optim import check_budget
from ..base import MomentEstimator
from .network import check_activation, forward, layer_widths
from .multifidelity import SAMPLERS, WAVE_SIZE, default_trainings, fast_search
from .search import PAPER_BUDGET, PAPER_N_INITIAL, TUNERS, SearchSpace, gamma_search, training_seed
from .training import TrainingConfig

_HYPERPARAMETER_KEYS = ("L", "n1", "rho", "lam", "eps")


class NeuralMoment(MomentEstimator):
    """Neural moment estimator (11)-(12): no biases, smooth activation with phi(0) = 0.

    The network has L layers (L - 1 hidden, activation ``phi``, and a linear
    output), widths ``n_1`` and ``n_l = ceil(rho n_{l-1})``, no biases at all, and
    Glorot-uniform initial weights; so ``W_hat(0) = 0`` exactly (Proposition 1).
    Training (Section 5.1): RMSProp at learning rate ``eps`` on
    ``MSE_train + lambda sum_l ||Xi_l||_F^2`` (13), mini-batches reshuffled each
    epoch, validation MSE every epoch, best-validation weights returned (15).
    Tuning (Section 5.2): one GLIS-r run over (rho, lambda, eps) per (L, n1) pair,
    each with ``budget`` trainings of which ``n_initial`` form a Latin hypercube;
    the best training of all is kept (footnote 5). ``tuner="fast"`` goes beyond
    the paper: one TPE search over all five hyperparameters, with poor trainings
    stopped early by successive halving (:mod:`.multifidelity`), in a tenth of the
    paper protocol's iterations.

    Parameters
    ----------
    activation : {"gelu", "tanh"}
        GeLU ``p Phi(p)`` (M3) or tanh (M4); others raise by Proposition 1.
    layers, widths : tuple of int
        The sets of L and n1 searched.
    rho_bounds, lambda_bounds, lr_bounds : (float, float)
        Intervals of rho, lambda and eps.
    budget : int, optional
        ``"glisr"`` and ``"random"``: trainings per (L, n1) pair (default 100, the
        paper's). ``"fast"`` and ``"fast-random"``: trainings started in all; the
        default is as many as fit in a tenth of the paper protocol's iterations on
        the same Gamma (336 on the default one at K_max = 5000).
    n_initial : int, optional
        ``"glisr"`` and ``"random"``: initial Latin-hypercube points per pair
        (default 50). ``"fast"``: trainings drawn at random before TPE models the
        results (default 27, the first wave, or fewer than ``budget`` when that is
        smaller). Always fewer than ``budget``.
    max_iter, batch_size : int
        K_max and the mini-batch size.
    val_fraction : float
        Share of the data held out for validation, drawn from ``seed``.
    tuner : {"glisr", "random", "fast", "fast-random"}
        GLIS-r per pair (the paper's protocol), random search per pair, the fast
        multi-fidelity TPE search, or that search's schedule with random sampling
        (a baseline that isolates the sampler).
    hyperparameters : dict, optional
        ``dict(L=..., n1=..., rho=..., lam=..., eps=...)``: train this one
        configuration instead of tuning.
    seed : int
        Seed of the split, the tuners, the initial weights and the shuffling.
    n_threads : int, optional
        Concurrent trainings on a CPU; default
        :func:`momentmatch.runtime.trainer_threads` (``MOMENTMATCH_THREADS``, else
        the number of cores).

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
        The trained weight matrices Xi_1..Xi_L.
    best_params_ : dict
        What the fit chose, in plain Python values (JSON-ready): L, n1, rho, lam
        and eps of ``hyperparameters_``; ``"tuner"``, the tuner's name, or None
        when ``hyperparameters`` fixed the configuration; and ``"ensemble"``, the
        number of networks averaged (1). Read-only, computed from the learned
        attributes and the parameters ``hyperparameters`` and ``tuner`` (fit
        again after changing them).
    n_iter_ : int
        Iterations the chosen network trained for (scikit-learn's name; from
        ``trials_``).
    """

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
        max_iter: int = 5000,
        batch_size: int = 256,
        val_fraction: float = 0.2,
        tuner: str = "glisr",
        hyperparameters: Optional[Mapping[str, Any]] = None,
        seed: int = 0,
        n_threads: Optional[int] = None,
    ):
        self.activation = activation
        self.layers = layers
        self.widths = widths
        self.rho_bounds = rho_bounds
        self.lambda_bounds = lambda_bounds
        self.lr_bounds = lr_bounds
        self.budget = budget
        self.n_initial = n_initial
        self.max_iter = max_iter
        self.batch_size = batch_size
        self.val_fraction = val_fraction
        self.tuner = tuner
        self.hyperparameters = hyperparameters
        self.seed = seed
        self.n_threads = n_threads

    def _validated(self) -> dict:
        tuners = (*TUNERS, *SAMPLERS)
        if not isinstance(self.tuner, str) or self.tuner not in tuners:
            raise ValidationError(f"tuner: expected one of {', '.join(tuners)}, got {self.tuner!r}")
        if self.tuner in SAMPLERS:
            # None: the fast tuner's own, which depends on the epochs that the data fix.
            budget = None if self.budget is None else positive_int("budget", self.budget, minimum=2)
            n_initial = None if self.n_initial is None else positive_int("n_initial", self.n_initial)
            if budget is not None and n_initial is not None:
                check_budget(budget, n_initial)
        else:
            budget, n_initial = check_budget(PAPER_BUDGET if self.budget is None else self.budget,
                                             PAPER_N_INITIAL if self.n_initial is None else self.n_initial)
        val_fraction = self.val_fraction
        if isinstance(val_fraction, bool) or not (isinstance(val_fraction, (int, float)) and 0.0 < val_fraction < 1.0):
            raise ValidationError(f"val_fraction: expected a number in (0, 1), got {val_fraction!r}")
        return {
            "activation": check_activation(self.activation),
            "space": SearchSpace(self.layers, self.widths, self.rho_bounds, self.lambda_bounds, self.lr_bounds),
            "budget": budget,
            "n_initial": n_initial,
            "max_iter": positive_int("max_iter", self.max_iter),
            "batch_size": positive_int("batch_size", self.batch_size),
            "val_fraction": float(val_fraction),
            "tuner": self.tuner,
            "hyperparameters": None if self.hyperparameters is None else _check_hyperparameters(self.hyperparameters),
            "seed": positive_int("seed", self.seed, minimum=0),
            "n_threads": None if self.n_threads is None else positive_int("n_threads", self.n_threads),
        }

    def _min_samples(self, d_q: int, params: dict) -> int:
        # At least two samples in each of the training and validation sets.
        fraction = params["val_fraction"]
        return max(4, math.ceil(2 / min(fraction, 1 - fraction)))

    def _fit(self, q: np.ndarray, z: np.ndarray, params: dict) -> None:
        # JAX takes about a second to import: only training a network needs it.
        from .trainer import BatchedTrainer

        n = q.shape[0]
        order = np.random.default_rng(params["seed"]).permutation(n)
        n_val = min(max(2, round(params["val_fraction"] * n)), n - 2)
        val, train = order[:n_val], order[n_val:]
        trainer = BatchedTrainer(q[train], z[train], q[val], z[val], params["activation"], params["max_iter"],
                                 params["batch_size"], n_threads=params["n_threads"])
        if params["hyperparameters"] is not None:
            config = TrainingConfig(**params["hyperparameters"], seed=training_seed(params["seed"], 0, 0))
            results = trainer.train([config])
        elif params["tuner"] in SAMPLERS:
            budget = params["budget"] or default_trainings(params["space"], params["max_iter"], trainer.n_epochs,
                                                           trainer.n_batches)
            n_initial = params["n_initial"] if params["n_initial"] is not None else min(WAVE_SIZE, budget - 1)
            budget, n_initial = check_budget(budget, n_initial)
            results = fast_search(trainer, params["space"], budget, n_initial, params["seed"], params["tuner"])
        else:
            results = gamma_search(trainer, params["space"], params["budget"], params["n_initial"], params["seed"],
                                   params["tuner"])
        self.iterations_ = trainer.iterations
        self.trials_ = [
            {"L": r.config.L, "n1": r.config.n1, "rho": r.config.rho, "lam": r.config.lam, "eps": r.config.eps,
             "val_mse": r.val_mse, "best_epoch": r.best_epoch, "iterations": r.iterations}
            for r in results
        ]
        best = min(results, key=lambda r: r.val_mse)
        if not math.isfinite(best.val_mse):
            raise MomentMatchError(
                f"NeuralMoment(activation={params['activation']!r}): every training diverged "
                "(non-finite validation MSE)"
            )
        c = best.config
        self.hyperparameters_ = {"L": c.L, "n1": c.n1, "rho": c.rho, "lam": c.lam, "eps": c.eps}
        self.val_mse_ = best.val_mse
        self.weights_ = best.weights
        self.activation_ = params["activation"]

    def _best_params(self) -> dict:
        hp = self.hyperparameters_
        chosen = {"L": int(hp["L"]), "n1": int(hp["n1"]), **{k: float(hp[k]) for k in ("rho", "lam", "eps")}}
        return {**chosen, "tuner": None if self.hyperparameters is not None else str(self.tuner), "ensemble": 1}

    @property
    def n_iter_(self) -> int:
        self.check_fitted()
        # The first of least validation MSE, as _fit chooses it.
        return int(min(self.trials_, key=lambda trial: trial["val_mse"])["iterations"])

    def _predict(self, q: np.ndarray) -> np.ndarray:
        return forward([np.asarray(w, dtype=float) for w in self.weights_], q, self.activation_)


def _check_hyperparameters(hp: Mapping[str, Any]) -> dict:
    """One configuration gamma = {L, n1, rho, lam, eps}, checked and normalized."""
    if not isinstance(hp, Mapping) or set(hp) != set(_HYPERPARAMETER_KEYS):
        keys = sorted(hp) if isinstance(hp, Mapping) else hp
        raise ValidationError(f"hyperparameters: expected exactly the keys {list(_HYPERPARAMETER_KEYS)}, got {keys}")
    out = {"L": positive_int("hyperparameters['L']", hp["L"], 2), "n1": positive_int("hyperparameters['n1']", hp["n1"])}
    for key in ("rho", "lam", "eps"):
        value = hp[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ValidationError(f"hyperparameters['{key}']: expected a positive number, got {value!r}")
        out[key] = float(value)
    layer_widths(1, 1, out["L"], out["n1"], out["rho"])  # checks rho in (0, 1]
    return out
