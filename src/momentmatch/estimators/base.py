"""The estimator interface shared by M1-M4: ``fit(dataset) -> self``, ``predict(omega)``.

Estimators follow scikit-learn's contract: ``__init__`` stores its arguments
verbatim, ``fit`` validates them (so that changing an attribute, or
:meth:`~MomentEstimator.set_params`, takes effect at the next fit), learned state
ends in ``_``, and ``sklearn.base.clone`` works. They are scikit-learn regressors
too (``fit(X, y)``, ``score``, ``__sklearn_tags__``), so that model selection such
as ``GridSearchCV`` applies; scikit-learn itself stays optional.
"""

from __future__ import annotations

import inspect
from typing import Any, ClassVar, Optional

import numpy as np
from scipy.sparse import issparse

from .. import persist
from .._checks import as_float_array
from ..data import Dataset, checked_moment_input
from ..errors import SteadyStateUnknownWarning, SteadyStateWarning, ValidationError, not_fitted_error, warn
from ..steady_state import steady_state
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


def dense_float_array(name: str, value: Any, ndim: int | tuple[int, ...]) -> np.ndarray:
    """``as_float_array``, refusing sparse matrices and complex numbers in scikit-learn's words.

    scikit-learn's estimator checks pass such inputs and look for "sparse" and
    "Complex data not supported" in the error. An object that is not an ndarray
    but converts to one (a pandas DataFrame, anything with ``__array__``) is
    converted first, as numpy's functions may refuse it.
    """
    if not isinstance(value, np.ndarray) and hasattr(value, "__array__") and not issparse(value):
        value = np.asarray(value)
    if issparse(value):
        raise ValidationError(name, f"got a {type(value).__name__}; sparse input is not supported, pass a dense "
                              "array (value.toarray())")
    if np.iscomplexobj(value):
        raise ValidationError(name, "Complex data not supported; expected real numbers")
    return as_float_array(name, value, ndim)


#: The hyperparameters that model format 2.3 added, with the value at which they change nothing: a model
#: saves them only where they are set, so that momentmatch of format 2.2 reads every other model.
PARAMS_ADDED_IN_2_3 = {"input_scale": None, "window": None}

#: Those that matter only with a moving window (``window`` set).
WINDOW_PARAMS = ("period", "convergence_tol", "convergence_periods")


def _params_to_save(params: dict[str, Any]) -> dict[str, Any]:
    """``params`` without those of :data:`PARAMS_ADDED_IN_2_3` at their unset value (and the window's without one)."""
    unset = {name for name, value in PARAMS_ADDED_IN_2_3.items() if name in params and params[name] is value}
    if "window" in unset:
        unset |= set(WINDOW_PARAMS) & set(params)
    return {name: value for name, value in params.items() if name not in unset}


class MomentEstimator:
    """Base class of the moment estimators.

    A subclass lists its hyperparameters as ``__init__`` arguments and stores
    them unchanged. It implements ``_validated()``, which checks them and returns
    the values ``fit`` uses, ``_fit(q, z, params)`` on scaled inputs,
    ``_predict(q)``, ``_predict_std(q)`` (the mean and its standard deviation)
    and ``_best_params()`` (from the learned attributes), and may override
    ``_min_samples(d_q, params)`` (the count, and the parameter that asks for it),
    ``_check_memory(n_samples, params)`` and ``_std_attributes()`` (what
    ``_predict_std`` needs that an older model file may lack).

    Attributes
    ----------
    install_extra : str or None
        The extra of the package that fitting needs (``momentmatch.extras``):
        a class attribute, None where the core install suffices.
    input_scale_ : ndarray, shape (d_q,)
        The scale of each input: a fit divides ``q(w)`` by it, and never shifts it,
        so the origin stays the origin and ``W_hat(0) = 0`` holds exactly. Learned
        parameters such as M1's ``coef_`` are in these scaled inputs, ``q / input_scale_``.
        It is the data's own (``input_scale(q)``) unless the estimator's ``input_scale``
        hyperparameter fixes it, so that fits of different data can be compared.
    steady_state_ : dict
        The verdict of the steady-state test on the fitted Dataset
        (``momentmatch.steady_state``); absent after ``fit(X, y)``.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> data = mm.collect_data(plant, gen, (20.0, 40.0), 200, noise_variance=1e-6, rng=0)
    >>> isinstance(mm.KernelMoment(), mm.MomentEstimator)
    True
    >>> est = mm.PolynomialMoment().fit(data)                 # every estimator: fit, predict, coverage
    >>> est.predict(np.zeros((1, 2)), check_extrapolation=False)       # W_hat(0) = 0 exactly
    array([[0.]])
    >>> bool(est.coverage(data.omega).max() < 1)               # on the data's orbit
    True
    >>> bool(est.score(data.omega, data.z) > 0.99)             # R^2, as scikit-learn's regressors
    True
    """

    install_extra: ClassVar[Optional[str]] = None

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
                    key, f"not a parameter of {type(self).__name__}; expected one of {', '.join(names)}"
                )
            setattr(self, key, value)
        return self

    def check_params(self) -> None:
        """Raise a ValidationError naming the first invalid hyperparameter; ``fit`` does the same."""
        self._validated()
        scale = getattr(self, "input_scale", None)
        if scale is not None:  # its length is checked against the data's q(w) at the fit
            self._fixed_input_scale(np.size(scale))

    def _validated(self) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _min_samples(self, d_q: int, params: dict[str, Any]) -> tuple[int, str]:
        """The fewest samples a fit needs, and the parameter that asks for them (``"n_folds=10"``)."""
        return 1, ""

    def _check_memory(self, n_samples: int, params: dict[str, Any]) -> None:
        """Raise a ValidationError on ``dataset`` where the fit of ``n_samples`` would not fit in memory.

        Called before anything of the fit is allocated; an estimator whose memory
        grows faster than its data (M2's N x N matrices) overrides it.
        """

    def fit(self, X, y=None) -> "MomentEstimator":
        """Estimate ``mu`` with ``W(w) = mu(q(w))`` from the dataset (9).

        Parameters
        ----------
        X : Dataset or array_like, shape (n, d_omega)
            A :class:`Dataset`; or, as scikit-learn passes them, the generator
            states ``w_i``, one row each, with their outputs in ``y``.
        y : None or array_like, shape (n,) or (n, d_y)
            With a Dataset, None: it carries its outputs. With states ``X``, the
            measured outputs ``z_i``; ``X`` and ``y`` then make a strictly proper
            Dataset with ``t = arange(n)``. The rows may come in any order (the
            data spacings of :meth:`coverage` come from the data's geometry, not
            from consecutive rows). A 1-D ``y`` makes :meth:`predict` return 1-D,
            as scikit-learn's regressors do.

        Raises
        ------
        ValidationError
            If a hyperparameter is invalid, ``X`` is neither a :class:`Dataset`
            nor a 2-D array of finite numbers (with ``y``), or there are too few
            samples.

        Warns
        -----
        SteadyStateWarning
            When a Dataset's samples at the same generator state differ between
            passes of the orbit by more than noise: a transient (``momentmatch.steady_state``),
            naming each experiment that holds one or cannot be judged.
        SteadyStateUnknownWarning
            When none holds a transient but one or more experiments cannot be
            judged: they visit no generator state twice. The verdict, per
            experiment too, is kept in ``steady_state_``.
        """
        params = self._validated()
        dataset, y_ndim = self._dataset(X, y)
        needed, because = self._min_samples(dataset.q.shape[1], params)
        if dataset.n_samples < needed:
            raise ValidationError("dataset", f"has {dataset.n_samples} samples, but {type(self).__name__} with "
                                  f"{because} needs at least {needed}")
        self._check_memory(dataset.n_samples, params)
        self.generator_ = dataset.generator
        self.strictly_proper_ = dataset.strictly_proper
        self.d_omega_ = dataset.d_omega
        self.n_outputs_ = dataset.n_outputs
        self.y_ndim_ = y_ndim
        if isinstance(X, Dataset):  # fit(X, y) has no sample times: nothing to test
            check = steady_state(dataset.t, dataset.omega, dataset.z, dataset.experiment)
            self.steady_state_ = check.to_dict()
            if check.verdict != "steady":
                warn(f"{type(self).__name__}.fit: {check.reason}",
                     SteadyStateWarning if check.verdict == "transient" else SteadyStateUnknownWarning)
        elif hasattr(self, "steady_state_"):
            del self.steady_state_  # an earlier fit's verdict says nothing of these data
        # An earlier fit's band cache, and a partial_fit stream's state (estimators.window): the fit ends it.
        for name in ("_std_cache", "_stream", "history_", "converged_"):
            self.__dict__.pop(name, None)
        fixed = self._fixed_input_scale(dataset.q.shape[1])
        self.input_scale_ = input_scale(dataset.q) if fixed is None else fixed
        self.data_points_, self.data_spacings_ = data_region(dataset.q / self.input_scale_)
        self._fit(dataset.q / self.input_scale_, np.asarray(dataset.z), params)
        return self

    def _fixed_input_scale(self, d_q: int) -> np.ndarray | None:
        """The ``input_scale`` hyperparameter checked against ``d_q`` columns of ``q(w)``: None, or positive scales."""
        value = getattr(self, "input_scale", None)
        if value is None:
            return None
        scale = dense_float_array("input_scale", value, (0, 1)).reshape(-1)
        if scale.shape != (d_q,) or not np.all(scale > 0):
            raise ValidationError("input_scale", f"expected None or {d_q} positive numbers, one per column of "
                                  f"q(w) (a fit's input_scale_), got {np.asarray(value).tolist()!r}")
        return scale.copy()

    def _dataset(self, X, y) -> tuple[Dataset, int]:
        """The Dataset that ``fit(X, y)`` fits, and the number of dimensions of its outputs as given."""
        if isinstance(X, Dataset):
            if y is not None:
                raise ValidationError("y", "expected None with a momentmatch.Dataset, which carries its outputs, "
                                      f"got {type(y).__name__}")
            return X, 2
        if y is None:
            raise ValidationError(
                "y", f"{type(self).__name__} requires y to be passed, but the target y is None: call fit(dataset) "
                f"with one momentmatch.Dataset, as in fit(mm.Dataset(t, omega, z)), or fit(X, y) with states X "
                f"(n, d_omega) and outputs y; got {type(X).__name__}"
            )
        omega = dense_float_array("X", X, 2)
        if 0 in omega.shape:
            what = "sample" if omega.shape[0] == 0 else "feature"
            raise ValidationError("X", f"found array with 0 {what}(s) (shape={omega.shape}) while a minimum of 1 "
                                  "is required.")
        z = dense_float_array("y", y, (1, 2))
        if z.shape[0] != omega.shape[0]:
            raise ValidationError("y", f"expected {omega.shape[0]} rows (one per row of X), got {z.shape[0]}")
        return Dataset(np.arange(omega.shape[0], dtype=float), omega, z), z.ndim

    def predict(self, omega, *, return_std: bool = False, check_extrapolation: bool = True):
        """Estimated moment ``W_hat(w) = mu_hat(q(w))``, shape ``(n, d_y)``; with its standard deviation.

        Parameters
        ----------
        omega : array_like, shape (n, d_omega) or (d_omega,)
            Generator states; ``q(w)`` of (10) is built here when needed.
        return_std : bool
            Also return the standard deviation of ``W_hat(w)`` as an estimate of
            ``W(w)`` (docs/design.md, "Uncertainty bands"): M1's least-squares
            prediction covariance with BIC's truncation bias, M2's
            Gaussian-process posterior, M3/M4's calibrated ensemble spread. On
            M2's exact path its factor is computed at the first call that asks
            for it, and cached.
        check_extrapolation : bool
            Whether to warn when the states lie far from the data. False skips the
            check, and its cost, where the caller checks :meth:`coverage` itself
            or evaluates one state at a time (``ReducedModel.to_control``).

        Returns
        -------
        mean : ndarray, shape (n, d_y)
            Or ``(n,)`` after ``fit(X, y)`` with a 1-D ``y``, as scikit-learn's
            regressors return. The same numbers, bit for bit, with or without
            ``return_std``.
        std : ndarray, of ``mean``'s shape
            Only with ``return_std=True``; ``mean +- 1.96 std`` is the nominal 95%
            band of ``W(w)``.

        Raises
        ------
        NotFittedError
            Before ``fit``.
        ValidationError
            On ``return_std`` where the model cannot give one (a network search
            that kept one network; a model saved before format 2.2), saying what to do.

        Warns
        -----
        ExtrapolationWarning
            When more than 10% of the states lie farther than 3 data spacings from
            the data (:meth:`coverage`; ``estimators.coverage`` holds both numbers).
            It points at the user's line, also when a ``ReducedModel`` called this.
        """
        q = self._scaled_input(omega)
        if check_extrapolation:
            warn_if_extrapolated(distances(self.data_points_, self.data_spacings_, q), f"{type(self).__name__}.predict")
        if not return_std:
            out = self._predict(q)
            return out[:, 0] if self.y_ndim_ == 1 else out
        missing = [name for name in self._std_attributes() if not hasattr(self, name)]
        if missing:
            raise ValidationError("return_std", f"{type(self).__name__} was saved without {', '.join(missing)}, "
                                  "which the standard deviation needs (a model file of format 2.1 or older); "
                                  "fit it again")
        mean, std = self._predict_std(q)
        return (mean[:, 0], std[:, 0]) if self.y_ndim_ == 1 else (mean, std)

    def score(self, X, y) -> float:
        """Coefficient of determination ``R^2`` of :meth:`predict` on ``X`` against ``y``.

        As scikit-learn's regressors: per output ``1 - SS_res / SS_tot``, averaged
        uniformly over the outputs; an output of zero variance scores 1 when
        predicted exactly, else 0. :class:`~sklearn.model_selection.GridSearchCV`
        ranks candidates by it unless given a ``scoring``.

        Parameters
        ----------
        X : array_like, shape (n, d_omega)
            Generator states.
        y : array_like, shape (n,) or (n, d_y)
            Their outputs.
        """
        y_hat = self.predict(X)
        y = dense_float_array("y", y, (1, 2))
        y, y_hat = (a[:, None] if a.ndim == 1 else a for a in (y, y_hat))
        if y.shape != y_hat.shape:
            raise ValidationError("y", f"expected shape {y_hat.shape}, as predict(X) returns, got {y.shape}")
        ss_res = np.sum((y - y_hat) ** 2, axis=0)
        ss_tot = np.sum((y - y.mean(axis=0)) ** 2, axis=0)
        fallback = np.where(ss_res == 0.0, 1.0, 0.0)
        r2 = np.divide(ss_res, ss_tot, out=np.ones_like(ss_res), where=ss_tot > 0)
        return float(np.mean(np.where(ss_tot > 0, 1.0 - r2, fallback)))

    def coverage(self, omega) -> np.ndarray:
        """Distance of each state's ``q(w)`` to the fitted data, in data spacings, shape ``(n,)``.

        The unit is the nearest data point's spacing, the gap between samples
        there, read from the distances to its neighbours (inputs scaled as in
        ``fit``; ``estimators.coverage``): about 0.5 on the data's own orbit, up to
        about 1 where passes interleave, large where the moment is extrapolated.
        It depends on the data's geometry alone, not on the order of their rows.
        """
        return distances(self.data_points_, self.data_spacings_, self._scaled_input(omega))

    def _scaled_input(self, omega) -> np.ndarray:
        """``q(w)`` of the states ``omega``, scaled as in ``fit``; ``omega`` is checked here, once."""
        self.check_fitted()
        omega = dense_float_array("omega", omega, (1, 2))
        if omega.ndim == 1:
            omega = omega[None, :]
        if omega.shape[1] != self.d_omega_:
            raise ValidationError(
                "omega", f"expected {self.d_omega_} columns, got shape {omega.shape}: X has {omega.shape[1]} "
                f"features, but {type(self).__name__} is expecting {self.d_omega_} features as input"
            )
        # C order whatever the caller's layout: BLAS rounds differently on a transposed view,
        # and the same states must give the same numbers bit for bit (a CSV round trip, say).
        q = checked_moment_input(omega, self.generator_, self.strictly_proper_)
        return np.ascontiguousarray(q / self.input_scale_)

    @property
    def n_features_in_(self) -> int:
        """Columns of the states ``omega`` seen in ``fit`` (scikit-learn's name for ``d_omega_``)."""
        self.check_fitted()
        return self.d_omega_

    @property
    def best_params_(self) -> dict[str, Any]:
        """What the fit chose, as plain JSON-ready Python values (see the subclass's Attributes)."""
        self.check_fitted()
        return self._best_params()

    def _best_params(self) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def __sklearn_is_fitted__(self) -> bool:
        """Whether ``fit`` has run, for ``sklearn.utils.validation.check_is_fitted``."""
        return hasattr(self, "input_scale_")

    def __sklearn_tags__(self):
        """scikit-learn's description of the estimator (its Tags API of 1.6).

        A regressor of one or several outputs on dense, finite 2-D inputs. The
        moment's constraint ``W_hat(0) = 0`` (no intercept) rules out no check:
        the checks' targets are centred or not scored; tests/estimators/test_sklearn.py
        lists the checks that fail by design, with their reasons. scikit-learn is
        imported here, so that it stays optional.
        """
        from sklearn.utils import InputTags, RegressorTags, Tags, TargetTags

        return Tags(
            estimator_type="regressor",
            target_tags=TargetTags(required=True, single_output=True, multi_output=True),
            regressor_tags=RegressorTags(),
            input_tags=InputTags(two_d_array=True, sparse=False, allow_nan=False),
        )

    def to_state(self) -> dict[str, Any]:
        """Hyperparameters and learned attributes, for ``momentmatch.persist.save``.

        The generator is a ``momentmatch.persist.ObjectSlot``, needed again
        only for a system that is not strictly proper.
        """
        learned = {k: v for k, v in vars(self).items() if k.endswith("_") and not k.startswith("_")}
        generator = learned.pop("generator_", None)
        state: dict[str, Any] = {"params": _params_to_save(self.get_params(deep=False)), "learned": learned}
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

    def save(self, path, references=None, overwrite=False):
        """Save to the folder ``path`` (JSON and ``.npz``, no pickle); read it with :func:`momentmatch.load`.

        A folder that holds files already is refused unless ``overwrite=True``, which
        replaces the model's own files only. See ``momentmatch.persist.save``
        for ``references``.
        """
        return persist.save(self, path, references, overwrite=overwrite)

    def check_fitted(self) -> None:
        """Raise :class:`NotFittedError` unless ``fit`` has run."""
        if not hasattr(self, "input_scale_"):
            raise not_fitted_error(f"{type(self).__name__}: not fitted yet; call fit(dataset) before predict")

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    def _fit(self, q: np.ndarray, z: np.ndarray, params: dict[str, Any]) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _predict(self, q: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _predict_std(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(_predict(q), std)``, both ``(n, d_y)``: the mean bit for bit as ``_predict`` gives it.

        An estimator of another package that does not implement it gives no band:
        a ValidationError, which a study and the fit report take as "no std".
        """
        raise ValidationError("return_std", f"{type(self).__name__} gives no standard deviation: it does not "
                              "implement _predict_std; call predict(omega) without return_std")

    def _std_attributes(self) -> tuple[str, ...]:
        """The learned attributes ``_predict_std`` needs, which a model of an older format may lack."""
        return ()
