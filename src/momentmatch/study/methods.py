"""The comparison's methods M1-M4 by name, and how a study builds their estimators."""

from __future__ import annotations

import inspect
from typing import Any, Mapping

from ..errors import ValidationError
from ..estimators import KernelMoment, MomentEstimator, NeuralMoment, PolynomialMoment

#: Method name -> (estimator class, fixed arguments, description).
METHODS: dict[str, tuple[type[MomentEstimator], dict[str, Any], str]] = {
    "m1": (PolynomialMoment, {}, "M1: least squares on monomials of degree 1..5"),
    "m2": (KernelMoment, {}, "M2: kernel regression in an RKHS vanishing at 0, Monte Carlo k-fold CV"),
    "m3": (NeuralMoment, {"activation": "gelu"}, "M3: bias-free GeLU network tuned by GLIS-r"),
    "m4": (NeuralMoment, {"activation": "tanh"}, "M4: bias-free tanh network tuned by GLIS-r"),
}


def method_label(name: str) -> str:
    """Display label, e.g. ``"M2"``."""
    return name.upper()


def check_method(name: str, params: Mapping[str, Any]) -> None:
    """Raise unless ``name`` is a method and ``params`` are arguments of its estimator."""
    if name not in METHODS:
        raise ValidationError(f"methods: unknown method {name!r}; expected one of {', '.join(METHODS)}")
    cls, fixed, _ = METHODS[name]
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self"} - set(fixed)
    for key in params:
        if key in fixed:
            raise ValidationError(f"methods.{name}.{key}: fixed to {fixed[key]!r} by the method {name}")
        if key not in accepted:
            raise ValidationError(
                f"methods.{name}.{key}: not a parameter of {cls.__name__}; expected one of {', '.join(sorted(accepted))}"
            )


def build_estimator(name: str, params: Mapping[str, Any], seed: int) -> MomentEstimator:
    """A fresh estimator for method ``name``; ``seed`` is used unless ``params`` fixes one."""
    check_method(name, params)
    cls, fixed, _ = METHODS[name]
    kwargs = dict(params) | fixed
    if "seed" in inspect.signature(cls.__init__).parameters:
        kwargs.setdefault("seed", seed)
    return cls(**kwargs)
