"""The estimator interface shared by M1-M4: ``fit(dataset) -> self``, ``predict(omega)``."""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from .._checks import as_float_array
from ..data import Dataset, moment_input
from ..errors import ValidationError


def input_scale(q: np.ndarray) -> np.ndarray:
    """Per-column scale of ``q``: its standard deviation (RMS where that is zero, else 1).

    Inputs are divided by it and never shifted, so the origin stays the origin and
    ``W_hat(0) = 0`` survives the standardization (SPEC section 4.1).
    """
    scale = q.std(axis=0)
    rms = np.sqrt(np.mean(q**2, axis=0))
    scale = np.where(scale > 1e-12 * np.maximum(rms, 1e-300), scale, rms)
    return np.where(scale > 0, scale, 1.0)


class MomentEstimator:
    """Base class of the moment estimators.

    A subclass implements ``_fit(q, z)`` on scaled inputs and ``_predict(q)``,
    and may override ``min_samples(d_q)``. Hyperparameters are the ``__init__``
    arguments; learned state ends in ``_``.
    """

    #: Short label used in tables and figures.
    label = "estimator"

    def min_samples(self, d_q: int) -> int:
        """Fewest samples ``fit`` accepts for inputs of dimension ``d_q``."""
        return 1

    def fit(self, dataset: Dataset) -> "MomentEstimator":
        """Estimate ``mu`` with ``W(w) = mu(q(w))`` from the dataset (9).

        Raises
        ------
        ValidationError
            If ``dataset`` is not a :class:`Dataset` or has too few samples.
        """
        if not isinstance(dataset, Dataset):
            raise ValidationError(f"dataset: expected a momentmatch.Dataset, got {type(dataset).__name__}")
        needed = self.min_samples(dataset.q.shape[1])
        if dataset.n_samples < needed:
            raise ValidationError(
                f"dataset: has {dataset.n_samples} samples, but {self!r} needs at least {needed}"
            )
        self.generator_ = dataset.generator
        self.strictly_proper_ = dataset.strictly_proper
        self.d_omega_ = dataset.d_omega
        self.n_outputs_ = dataset.n_outputs
        self.input_scale_ = input_scale(dataset.q)
        self._fit(dataset.q / self.input_scale_, np.asarray(dataset.z))
        return self

    def predict(self, omega) -> np.ndarray:
        """Estimated moment ``W_hat(w) = mu_hat(q(w))``, shape ``(n, d_y)``.

        Parameters
        ----------
        omega : array_like, shape (n, d_omega) or (d_omega,)
            Generator states; ``q(w)`` of (10) is built here when needed.
        """
        if not hasattr(self, "input_scale_"):
            raise ValidationError(f"{type(self).__name__}: call fit(dataset) before predict")
        omega = as_float_array("omega", omega, (1, 2))
        if omega.ndim == 1:
            omega = omega[None, :]
        if omega.shape[1] != self.d_omega_:
            raise ValidationError(f"omega: expected {self.d_omega_} columns, got shape {omega.shape}")
        q = moment_input(omega, self.generator_, self.strictly_proper_)
        return self._predict(q / self.input_scale_)

    def get_params(self) -> dict[str, Any]:
        """Hyperparameters, as passed to ``__init__``."""
        names = [p for p in inspect.signature(type(self).__init__).parameters if p != "self"]
        return {name: getattr(self, name) for name in names}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    def _fit(self, q: np.ndarray, z: np.ndarray) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _predict(self, q: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError
