"""The estimator interface shared by M1-M4: ``fit(dataset) -> self``, ``predict(omega)``.

Estimators follow scikit-learn's contract: ``__init__`` stores its arguments
verbatim, ``fit`` validates them (so that changing an attribute, or
:meth:`~MomentEstimator.set_params`, takes effect at the next fit), learned state
ends in ``_``, and ``sklearn.base.clone`` works.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from .. import persist
from .._checks import as_float_array
from ..data import Dataset, moment_input
from ..errors import NotFittedError, ValidationError
from .coverage import data_region, distances, warn_if_extrapolated


def input_scale(q: np.ndarray) -> np.ndarray:
    """Per-column scale of ``q``: its standard deviation (RMS where that is zero, else 1).

    Inputs are divided by it and never shifted, so the origin stays the origin and
    ``W_hat(0) = 0`` survives the standardization (docs/design.md, "Scale, never shift").
    """
    scale = q.std(axis=0)
    rms = np.sqrt(np.mean(q**2, axis=0))
    scale = np.where(scale > 1e-12 * np.maximum(rms, 1e-300), scale, rms)
    return np.where(scale > 0, scale, 1.0)


class MomentEstimator:
    """Base class of the moment estimators.

    A subclass lists its hyperparameters as ``__init__`` arguments and stores
    them unchanged. It implements ``_validated()``, which checks them and returns
    the values ``fit`` uses, ``_fit(q, z, params)`` on scaled inputs and
    ``_predict(q)``, and may override ``_min_samples(d_q, params)``.
    """

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        persist.register(cls)  # so that momentmatch.load can rebuild it by name

    @classmethod
    def _param_names(cls) -> list[str]:
        return [p for p in inspect.signature(cls.__init__).parameters if p != "self"]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Hyperparameters, as passed to ``__init__`` (no nested estimators, so ``deep`` changes nothing)."""
        return {name: getattr(self, name) for name in self._param_names()}

    def set_params(self, **params) -> "MomentEstimator":
        """Set hyperparameters by name; they are checked, and take effect, at the next ``fit``.

        Raises
        ------
        ValidationError
            If a name is not a hyperparameter of this estimator.
        """
        names = self._param_names()
        for key, value in params.items():
            if key not in names:
                raise ValidationError(
                    f"{key}: not a parameter of {type(self).__name__}; expected one of {', '.join(names)}"
                )
            setattr(self, key, value)
        return self

    def check_params(self) -> None:
        """Raise a ValidationError naming the first invalid hyperparameter; ``fit`` does the same."""
        self._validated()

    def _validated(self) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _min_samples(self, d_q: int, params: dict[str, Any]) -> int:
        return 1

    def fit(self, dataset: Dataset, y=None) -> "MomentEstimator":
        """Estimate ``mu`` with ``W(w) = mu(q(w))`` from the dataset (9).

        Parameters
        ----------
        dataset : Dataset
        y : None
            Not used: a :class:`Dataset` carries its outputs. Present so that
            scikit-learn's ``fit(X, y)`` habit gets a clear error, not a TypeError.

        Raises
        ------
        ValidationError
            If a hyperparameter is invalid, ``dataset`` is not a :class:`Dataset`
            (or ``y`` is given), or it has too few samples.
        """
        params = self._validated()
        if y is not None or not isinstance(dataset, Dataset):
            raise ValidationError(
                f"dataset: expected one momentmatch.Dataset, as in fit(mm.Dataset(t, omega, z)), got "
                f"{type(dataset).__name__}{'' if y is None else ' and y'}"
            )
        needed = self._min_samples(dataset.q.shape[1], params)
        if dataset.n_samples < needed:
            raise ValidationError(
                f"dataset: has {dataset.n_samples} samples, but {self!r} needs at least {needed}"
            )
        self.generator_ = dataset.generator
        self.strictly_proper_ = dataset.strictly_proper
        self.d_omega_ = dataset.d_omega
        self.n_outputs_ = dataset.n_outputs
        self.input_scale_ = input_scale(dataset.q)
        self.data_points_, self.data_spacings_ = data_region(dataset.q / self.input_scale_)
        self._fit(dataset.q / self.input_scale_, np.asarray(dataset.z), params)
        return self

    def predict(self, omega) -> np.ndarray:
        """Estimated moment ``W_hat(w) = mu_hat(q(w))``, shape ``(n, d_y)``.

        Parameters
        ----------
        omega : array_like, shape (n, d_omega) or (d_omega,)
            Generator states; ``q(w)`` of (10) is built here when needed.

        Raises
        ------
        NotFittedError
            Before ``fit``.

        Warns
        -----
        ExtrapolationWarning
            When more than 10% of the states lie farther than 3 data spacings from
            the data (:meth:`coverage`; ``estimators.coverage`` holds both numbers).
        """
        return self.predict_checked(omega, f"{type(self).__name__}.predict", user_frames=2)

    def predict_checked(self, omega, caller: str, user_frames: int = 1) -> np.ndarray:
        """:meth:`predict`, with ``caller`` named in its :class:`~momentmatch.ExtrapolationWarning`.

        The warning points at the line ``user_frames`` calls up from this one.
        """
        q = self._scaled_input(omega)
        warn_if_extrapolated(distances(self.data_points_, self.data_spacings_, q), caller, stacklevel=2 + user_frames)
        return self._predict(q)

    def coverage(self, omega) -> np.ndarray:
        """Distance of each state's ``q(w)`` to the fitted data, in data spacings, shape ``(n,)``.

        The unit is the nearest data point's spacing, its distance to the samples
        next to it in time (inputs scaled as in ``fit``): at most about 0.5 on the
        data's own orbit, large where the moment is extrapolated.
        """
        return distances(self.data_points_, self.data_spacings_, self._scaled_input(omega))

    def _scaled_input(self, omega) -> np.ndarray:
        self.check_fitted()
        omega = as_float_array("omega", omega, (1, 2))
        if omega.ndim == 1:
            omega = omega[None, :]
        if omega.shape[1] != self.d_omega_:
            raise ValidationError(f"omega: expected {self.d_omega_} columns, got shape {omega.shape}")
        # C order whatever the caller's layout: BLAS rounds differently on a transposed view,
        # and the same states must give the same numbers bit for bit (a CSV round trip, say).
        return np.ascontiguousarray(moment_input(omega, self.generator_, self.strictly_proper_) / self.input_scale_)

    def to_state(self) -> dict[str, Any]:
        """Hyperparameters and learned attributes, for :func:`momentmatch.persist.save`.

        The generator is an :class:`~momentmatch.persist.ObjectSlot`, needed again
        only for a system that is not strictly proper.
        """
        learned = {k: v for k, v in vars(self).items() if k.endswith("_") and not k.startswith("_")}
        generator = learned.pop("generator_", None)
        state: dict[str, Any] = {"params": self.get_params(), "learned": learned}
        if learned:
            state["generator"] = persist.ObjectSlot("generator", generator, needed=not self.strictly_proper_)
        return state

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> "MomentEstimator":
        """The estimator that :meth:`to_state` described; its hyperparameters are checked."""
        est = cls(**state["params"])
        est._validated()
        if state["learned"]:
            est.generator_ = state["generator"]
            for key, value in state["learned"].items():
                setattr(est, key, value)
        return est

    def save(self, path, references=None):
        """Save to the folder ``path`` (JSON and ``.npz``, no pickle); read it with :func:`momentmatch.load`.

        See :func:`momentmatch.persist.save` for ``references``.
        """
        return persist.save(self, path, references)

    def check_fitted(self) -> None:
        """Raise :class:`NotFittedError` unless ``fit`` has run."""
        if not hasattr(self, "input_scale_"):
            raise NotFittedError(f"{type(self).__name__}: not fitted yet; call fit(dataset) before predict")

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    def _fit(self, q: np.ndarray, z: np.ndarray, params: dict[str, Any]) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _predict(self, q: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError
