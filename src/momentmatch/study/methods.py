"""The comparison's methods M1-M4 by name, and how a study builds their estimators."""

from __future__ import annotations

import inspect
from typing import Any, Mapping

from ..errors import ValidationError
from ..estimators import KernelMoment, MomentEstimator, PolynomialMoment

#: Method name -> (estimator class, description).
METHODS: dict[str, tuple[type[MomentEstimator], str]] = {
    "m1": (PolynomialMoment, "M1: least squares on monomials of degree 1..5"),
    "m2": (KernelMoment, "M2: kernel regression in an RKHS vanishing at 0, Monte Carlo k-fold CV"),
}


def method_label(name: str) -> str:
    """Display label, e.g. ``"M2"``."""
    return name.upper()


def check_method(name: str, params: Mapping[str, Any]) -> None:
    """Raise unless ``name`` is a method and ``params`` are arguments of its estimator."""
    if name not in METHODS:
        raise ValidationError(f"methods: unknown method {name!r}; expected one of {', '.join(METHODS)}")
    accepted = set(inspect.signature(METHODS[name][0].__init__).parameters) - {"self"}
    for key in params:
        if key not in accepted:
            raise ValidationError(
                f"methods.{name}.{key}: not a parameter of {METHODS[name][0].__name__}; "
                f"expected one of {', '.join(sorted(accepted))}"
            )


def build_estimator(name: str, params: Mapping[str, Any], seed: int) -> MomentEstimator:
    """A fresh estimator for method ``name``; ``seed`` is used unless ``params`` fixes one."""
    check_method(name, params)
    cls = METHODS[name][0]
    kwargs = dict(params)
    if "seed" in inspect.signature(cls.__init__).parameters:
        kwargs.setdefault("seed", seed)
    return cls(**kwargs)
