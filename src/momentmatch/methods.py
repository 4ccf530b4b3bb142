"""The comparison's methods, M1 (and M1 as printed) to M4 and M5: one registry of what a study needs to know of each."""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Optional

from .errors import ValidationError
from .estimators import KernelMoment, MomentEstimator, NeuralMoment, PolynomialMoment
from .estimators.neural.architectures import PAPER_ARCHITECTURE
from .estimators.neural.tuning import keywords_of_table, kwargs_of_table


@dataclass(frozen=True)
class Method:
    """A method of the comparison: how to build its estimator, and how to show it.

    Attributes
    ----------
    name : str
        The key in study files and on the command line, e.g. ``"m2"``.
    label : str
        The paper's name, shown in tables and figures, e.g. ``"M2"``.
    description : str
    estimator : type
        The :class:`~momentmatch.estimators.base.MomentEstimator` subclass.
    fixed : mapping
        Arguments the method fixes (a study may not override them).
    defaults : mapping
        Arguments the method sets where its table does not: so that a key keeps its
        meaning when the estimator's default changes (``m3``/``m4``: the paper's
        network, ``architecture="mlp"``).
    read_table : callable, optional
        ``read_table(table, where)``: a table's estimator arguments, where they are
        not the table as it is (``m3``/``m4``: its ``search`` table as a search;
        without one, the paper's GLIS-r protocol).
    hash_form : callable, optional
        A table in the form its study's configuration hash reads (``m3``/``m4``:
        0.2's flat keys, so that a study keeps its hash across the change).
    cost : int
        Relative cost, so that a study starts its long tasks first (less idle tail).
    colour : str
        Colour in the figures: state-of-the-art methods red, neural ones blue (Fig. 4/5).
    """

    name: str
    label: str
    description: str
    estimator: type[MomentEstimator]
    fixed: Mapping[str, Any] = field(default_factory=dict)
    defaults: Mapping[str, Any] = field(default_factory=dict)
    read_table: Optional[Callable[[Mapping[str, Any], tuple], dict]] = None
    hash_form: Optional[Callable[[Mapping[str, Any]], dict]] = None
    cost: int = 1
    colour: str = "grey"

    @property
    def parameters(self) -> set[str]:
        """The estimator arguments a study may set."""
        return set(inspect.signature(self.estimator.__init__).parameters) - {"self"} - set(self.fixed)

    def check(self, params: Mapping[str, Any]) -> None:
        """Raise unless every key of ``params`` is an argument of the estimator that is not fixed."""
        for key in params:
            if key in self.fixed:
                raise ValidationError(("methods", self.name, key), f"fixed to {self.fixed[key]!r} by the method {self.name}")
            if key not in self.parameters:
                raise ValidationError(
                    ("methods", self.name, key), f"not a parameter of {self.estimator.__name__}; "
                    f"expected one of {', '.join(sorted(self.parameters))}"
                )

    def hashed(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """``params`` in the form a study's configuration hash reads (:attr:`hash_form`)."""
        return dict(params) if self.hash_form is None else self.hash_form(params)

    def validate(self, params: Mapping[str, Any]) -> None:
        """Raise unless ``params`` are settable arguments of the estimator and their values are valid.

        Every error carries the dotted path of the key at fault, as a configuration
        file spells it: ``methods.m2.n_folds: expected an integer >= 2, got 'ten'``.
        """
        self.check(params)
        try:  # values of the wrong type or out of range, named by the estimator
            self.build(params, seed=0).check_params()
        except ValidationError as exc:
            raise exc.at("methods", self.name) from exc
        except (TypeError, ValueError) as exc:
            raise ValidationError(("methods", self.name), f"{exc}") from exc

    def build(self, params: Mapping[str, Any], seed: int, from_table: bool = True) -> MomentEstimator:
        """A fresh estimator; ``seed`` is used unless ``params`` sets one.

        ``from_table``: ``params`` is a method table (a study's, or a fit's
        ``--config``), read by ``read_table`` where the method has one; False takes
        the estimator's own defaults (``momentmatch fit`` without ``--config``).
        """
        self.check(params)
        table = dict(params)
        if self.read_table is not None and (from_table or params):
            table = self.read_table(table, ("methods", self.name))
        kwargs = dict(self.defaults) | table | dict(self.fixed)
        if "seed" in self.parameters:
            kwargs.setdefault("seed", seed)
        return self.estimator(**kwargs)


#: What ``m3`` and ``m4`` build where their table names no architecture: the paper's network.
PAPER_NETWORK = {"architecture": PAPER_ARCHITECTURE}

METHODS: dict[str, Method] = {m.name: m for m in (
    Method("m1", "M1", "M1: least squares on monomials of degree 1..5, degree by BIC", PolynomialMoment,
           cost=1, colour="#c0392b"),
    Method("m1-printed", "M1 (as printed)",
           "M1 as printed: least squares on every monomial of degree 1..5, MATLAB's backslash",
           PolynomialMoment, {"selection": None, "solver": "backslash"}, cost=1, colour="#e67e22"),
    Method("m2", "M2", "M2: kernel regression in an RKHS vanishing at 0, Monte Carlo k-fold CV", KernelMoment,
           cost=10, colour="#e74c3c"),
    Method("m3", "M3", "M3: bias-free GeLU network, tuned by GLIS-r (the paper) or the fast search", NeuralMoment,
           {"activation": "gelu"}, PAPER_NETWORK, read_table=kwargs_of_table, hash_form=keywords_of_table, cost=100,
           colour="#1f4e9c"),
    Method("m4", "M4", "M4: bias-free tanh network, tuned by GLIS-r (the paper) or the fast search", NeuralMoment,
           {"activation": "tanh"}, PAPER_NETWORK, read_table=kwargs_of_table, hash_form=keywords_of_table, cost=100,
           colour="#3f7fd6"),
    Method("m5", "M5", "M5 (beyond the paper): W_hat(q) = C q + N(q), a linear map plus a bias-free GeLU network, "
           "tuned by GLIS-r or the fast search", NeuralMoment, {"activation": "gelu", "architecture": "linear-plus"},
           read_table=kwargs_of_table, hash_form=keywords_of_table, cost=100, colour="#16a085"),
)}


def get_method(name: str) -> Method:
    """The registered method ``name``.

    Raises
    ------
    ValidationError
        If there is none of that name.
    """
    if name not in METHODS:
        raise ValidationError("methods", f"unknown method {name!r}; expected one of {', '.join(METHODS)}")
    return METHODS[name]


def label(name: str) -> str:
    """Display label of a method, e.g. ``"M2"``; a name the registry lacks is shown upper-cased."""
    return METHODS[name].label if name in METHODS else name.upper()


def colour(name: str) -> str:
    """Figure colour of a method (grey for a name the registry lacks)."""
    return METHODS[name].colour if name in METHODS else "grey"
