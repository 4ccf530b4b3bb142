"""How NeuralMoment chooses its configuration: ``GLISrSearch`` (the paper's), ``FastSearch``, or ``Fixed``.

Each is a small frozen dataclass that checks itself when it is built, with its
defaults in its own signature. ``NeuralMoment(search=...)`` takes one, and
scikit-learn's nested parameters reach its fields (``search__n_trainings``).
:func:`search_from_table` and :func:`search_table` convert one to and from the
plain table that a study's TOML file (``[methods.m3.search]``) and a saved model
hold, and :func:`search_from_keywords` reads the flat keywords of 0.2.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, Union

from ... import persist
from ..._checks import positive_int
from ...errors import ValidationError, warn
from ...optim import check_budget
from .multifidelity import DEFAULT_TRAININGS, WAVE_SIZE
from .network import layer_widths
from .search import PAPER_BUDGET, PAPER_N_INITIAL, SearchSpace
from .training import check_ema_decay

#: ``FastSearch``'s defaults of ``ensemble`` and ``splits``: measured by bench/tuner_curve.py.
DEFAULT_ENSEMBLE, DEFAULT_SPLITS = 1, 9

#: ``FastSearch``'s defaults of ``candidates`` and ``screen_splits``: measured by bench/tuner_curve.py.
DEFAULT_CANDIDATES, DEFAULT_SCREEN_SPLITS = 3, 2

#: ``FastSearch``'s default ``ema_decay`` (the weights' moving average): measured by bench/tuner_curve.py.
DEFAULT_EMA_DECAY = 0.9


def _check_finalists(search, trainings: int, counted: str) -> None:
    """Check ``ensemble``, ``splits``, ``candidates`` and ``screen_splits`` of a search of ``trainings`` trainings.

    Screening (``candidates > ensemble``) needs ``screen_splits`` of the
    ``splits - 1`` splits after the search's; ``candidates == ensemble`` screens
    nothing, and then ``screen_splits`` is 0.
    """
    ensemble, splits = positive_int("ensemble", search.ensemble), positive_int("splits", search.splits)
    candidates = positive_int("candidates", search.candidates)
    screen_splits = positive_int("screen_splits", search.screen_splits, minimum=0)
    if ensemble > trainings:
        raise ValidationError("ensemble", f"expected at most the {trainings} trainings of the search ({counted}), "
                              f"got {ensemble}")
    if candidates > trainings:
        raise ValidationError("candidates", f"expected at most the {trainings} trainings of the search, got "
                              f"{candidates}")
    if candidates < ensemble:
        raise ValidationError("candidates", f"expected at least ensemble={ensemble} (the finalists are chosen among "
                              f"the candidates), got {candidates}")
    if candidates == ensemble and screen_splits:
        raise ValidationError("screen_splits", f"nothing is screened with candidates={candidates} and "
                              f"ensemble={ensemble}; got screen_splits={screen_splits} (give candidates above "
                              "ensemble to screen, or screen_splits=0)")
    if candidates > ensemble and not screen_splits:
        raise ValidationError("screen_splits", f"candidates={candidates} above ensemble={ensemble} are screened "
                              "on further splits; expected screen_splits >= 1")
    if candidates > ensemble and screen_splits > splits - 1:
        raise ValidationError("screen_splits", f"candidates={candidates} are screened on {screen_splits} splits after "
                              f"the search's, and splits={splits} leaves {splits - 1}; expected splits >= "
                              f"{screen_splits + 1}")
    check_ema_decay(search.ema_decay)


@dataclass(frozen=True, kw_only=True)
class GLISrSearch:
    """The paper's protocol (Section 5.2): one GLIS-r run over (rho, lambda, eps) per (L, n1) pair.

    Parameters
    ----------
    space : SearchSpace
        Gamma of (16b): the sets of L and n1, and the intervals of rho, lambda, eps.
    budget : int
        Trainings per (L, n1) pair (the paper's 100).
    n_initial : int
        Initial Latin-hypercube points per pair (the paper's 50), fewer than ``budget``.
    ensemble, splits, candidates, screen_splits, ema_decay
        As for :class:`FastSearch`; the paper's choice (15)-(16) by default: the
        one training of lowest validation MSE, no screening, no averaging.

    Examples
    --------
    >>> import momentmatch as mm
    >>> paper = mm.GLISrSearch()                     # 12 pairs x 100 trainings, as Section 5.2
    >>> paper.budget * len(paper.space.pairs)
    1200
    >>> small = mm.GLISrSearch(space=mm.SearchSpace(layers=(2, 3), widths=(20, 40)), budget=10, n_initial=5)
    >>> est = mm.NeuralMoment("tanh", search=small)   # M4, as the quick preset runs it
    """

    space: SearchSpace = SearchSpace()
    budget: int = PAPER_BUDGET
    n_initial: int = PAPER_N_INITIAL
    ensemble: int = 1
    splits: int = 1
    candidates: int = 1
    screen_splits: int = 0
    ema_decay: float = 0.0

    #: The name a study's table, a saved model and ``best_params_["tuner"]`` give it.
    kind = "glisr"

    def __post_init__(self) -> None:
        _check_space(self.space)
        check_budget(self.budget, self.n_initial)
        _check_finalists(self, self.budget * len(self.space.pairs), "budget x (L, n1) pairs")


@dataclass(frozen=True, kw_only=True)
class FastSearch:
    """One TPE search over all of Gamma with successive halving, then screening and an ensemble (beyond the paper).

    Parameters
    ----------
    space : SearchSpace
        Gamma of (16b).
    n_trainings : int
        Trainings started in all (a larger search lowers the validation MSE, not
        the test error: bench/tuner_curve.py).
    n_random : int
        Trainings drawn at random before TPE models the results (the first wave);
        fewer than ``n_trainings``.
    ensemble : int
        Configurations averaged: the finalists and their twins on further splits
        make up the estimate, the mean of their networks (``bagging``); the mean
        of bias-free networks keeps ``W_hat(0) = 0`` exactly.
    splits : int
        Train/validation splits each finalist is trained on: the search's own and
        ``splits - 1`` more, each early-stopped on its own validation set.
    candidates : int
        Trainings screened before the finalists are chosen: the ``candidates`` of
        lowest validation MSE are trained on the ``screen_splits`` splits after the
        search's, and the ``ensemble`` of lowest mean validation MSE there become
        the finalists; ``ensemble`` screens nothing (with ``screen_splits=0``).
    screen_splits : int
        The splits the candidates are screened on, at most ``splits - 1``.
    ema_decay : float
        Decay per epoch of a moving average of the weights, in [0, 1): each
        training validates the average, and early stopping (15) keeps the average
        of the best epoch. 0: the last iterate, as in the paper.

    Examples
    --------
    >>> import momentmatch as mm
    >>> mm.FastSearch().n_trainings                   # NeuralMoment's default search
    45
    >>> est = mm.NeuralMoment(search=mm.FastSearch(n_trainings=20, n_random=10))
    >>> est.set_params(search__n_trainings=30).search.n_trainings      # scikit-learn's nested parameters
    30
    >>> try:
    ...     mm.FastSearch(n_trainings=10, n_random=10)
    ... except mm.ValidationError as exc:             # each search checks itself when it is built
    ...     print(exc)
    n_random: expected fewer than n_trainings=10, got 10
    """

    space: SearchSpace = SearchSpace()
    n_trainings: int = DEFAULT_TRAININGS
    n_random: int = WAVE_SIZE
    ensemble: int = DEFAULT_ENSEMBLE
    splits: int = DEFAULT_SPLITS
    candidates: int = DEFAULT_CANDIDATES
    screen_splits: int = DEFAULT_SCREEN_SPLITS
    ema_decay: float = DEFAULT_EMA_DECAY

    kind = "fast"

    def __post_init__(self) -> None:
        _check_space(self.space)
        check_budget(self.n_trainings, self.n_random, names=("n_trainings", "n_random"))
        _check_finalists(self, self.n_trainings, "n_trainings")


@dataclass(frozen=True, kw_only=True)
class Fixed:
    """No search: train the one configuration gamma = (L, n1, rho, lambda, eps) of (11)-(13).

    Parameters
    ----------
    L, n1 : int
        Layers (at least 2) and the first hidden layer's width.
    rho : float
        Width ratio in (0, 1], ``n_l = ceil(rho n_{l-1})``.
    lam : float
        The weight penalty lambda of (13), positive.
    learning_rate : float
        RMSProp's step eps, positive.
    ema_decay : float
        As for :class:`FastSearch`; 0 (the paper's training) by default.

    Examples
    --------
    >>> import momentmatch as mm
    >>> est = mm.NeuralMoment(search=mm.Fixed(L=2, n1=20, rho=1.0, lam=1e-6, learning_rate=1e-2), max_iter=500)
    >>> est.search.L
    2
    """

    L: int
    n1: int
    rho: float
    lam: float
    learning_rate: float
    ema_decay: float = 0.0

    kind = "fixed"

    #: The searches' fields of the finalists: one network, on the search's split.
    ensemble, splits, candidates, screen_splits = 1, 1, 1, 0

    def __post_init__(self) -> None:
        positive_int("L", self.L, 2)
        positive_int("n1", self.n1)
        for name in ("rho", "lam", "learning_rate"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValidationError(name, f"expected a positive number, got {value!r}")
        layer_widths(1, 1, self.L, self.n1, self.rho)  # checks rho in (0, 1]
        check_ema_decay(self.ema_decay)


Search = Union[GLISrSearch, FastSearch, Fixed]

#: Each search by the name of its ``kind``.
SEARCHES: dict[str, type] = {cls.kind: cls for cls in (GLISrSearch, FastSearch, Fixed)}


def _check_space(space) -> None:
    if not isinstance(space, SearchSpace):
        raise ValidationError("space", f"expected a SearchSpace, got {space!r}")


def check_search(search) -> Search:
    """``search`` itself, or a ValidationError unless it is a GLISrSearch, a FastSearch or a Fixed."""
    if not isinstance(search, tuple(SEARCHES.values())):
        raise ValidationError("search", "expected GLISrSearch(...), FastSearch(...) or Fixed(...), got "
                              f"{search!r}")
    return search


def search_table(search: Search) -> dict[str, Any]:
    """``search`` as a plain table: ``{"kind": "fast", "n_trainings": 45, "space": {...}, ...}`` (lists, no tuples)."""
    table: dict[str, Any] = {"kind": search.kind}
    for f in dataclasses.fields(search):
        value = getattr(search, f.name)
        if isinstance(value, SearchSpace):
            value = {g.name: list(getattr(value, g.name)) for g in dataclasses.fields(value)}
        table[f.name] = value
    return table


def search_from_table(table: Mapping[str, Any]) -> Search:
    """The search a table describes (:func:`search_table`'s, or a study's ``[methods.m3.search]``).

    ``kind`` names the search; the other keys are its fields, ``space`` a table
    of :class:`SearchSpace`'s. A key left out keeps the search's default.

    Raises
    ------
    ValidationError
        At the key at fault (``("kind",)``, ``("space", "layers")``, ``("n_trainings",)``).
    """
    if not isinstance(table, Mapping):
        raise ValidationError(f"expected a table with kind = 'fast', 'glisr' or 'fixed', got {table!r}")
    kind = table.get("kind")
    if kind not in SEARCHES:
        raise ValidationError("kind", f"expected one of {', '.join(repr(k) for k in SEARCHES)}, got {kind!r}")
    cls = SEARCHES[kind]
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(table) - {"kind", *names})
    if unknown:
        raise ValidationError(unknown[0], f"not a field of {cls.__name__}; expected one of {', '.join(names)}")
    fields = {k: v for k, v in table.items() if k != "kind"}
    if "space" in fields:
        space = fields["space"]
        if not isinstance(space, Mapping):
            raise ValidationError("space", f"expected a table of SearchSpace's fields, got {space!r}")
        space_names = [f.name for f in dataclasses.fields(SearchSpace)]
        for key in space:
            if key not in space_names:
                raise ValidationError(("space", key), f"not a field of SearchSpace; expected one of "
                                      f"{', '.join(space_names)}")
        try:
            fields["space"] = SearchSpace(**space)
        except ValidationError as exc:
            raise exc.at("space") from None
    try:
        return cls(**fields)
    except TypeError as exc:  # a field Fixed needs, left out
        raise ValidationError(f"{cls.__name__}: {exc}") from None


def search_from_keywords(**keywords) -> Search:
    """The search that 0.2's flat keywords of ``NeuralMoment`` meant, with 0.2's defaults.

    For the deprecated keywords: :func:`momentmatch.persist.search_table_of_0_2`,
    which also reads the models that 0.2 saved, gives the table.
    """
    table = persist.search_table_of_0_2(**keywords)
    try:
        return search_from_table(table)
    except ValidationError as exc:
        raise (exc.at("hyperparameters") if table["kind"] == "fixed" else exc) from None


#: The 0.2 keywords of NeuralMoment, which :func:`search_from_keywords` reads.
OLD_KEYWORDS = persist.NEURAL_KEYWORDS_0_2


def replaced(search: Search, changes: Mapping[str, Any]) -> Search:
    """``search`` with the fields ``changes`` (``{"n_trainings": 5, "space__layers": (2,)}``), checked once.

    The nested parameters of scikit-learn: ``search__n_trainings`` reaches here as
    ``n_trainings``, ``search__space__layers`` as ``space__layers``.
    """
    names = [f.name for f in dataclasses.fields(search)]
    direct, nested = {}, {}
    for key, value in changes.items():
        head, _, rest = key.partition("__")
        if head not in names:
            raise ValidationError(head, f"not a field of {type(search).__name__}; expected one of {', '.join(names)}")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            direct[head] = value
    for head, inner in nested.items():
        base = direct.get(head, getattr(search, head))
        direct[head] = dataclasses.replace(base, **inner)
    return dataclasses.replace(search, **direct)


def nested_params(prefix: str, value: Any) -> dict[str, Any]:
    """``{prefix}__field`` for each field of a search (and of its space), as ``get_params(deep=True)`` lists them."""
    out: dict[str, Any] = {}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            inner = getattr(value, f.name)
            out[f"{prefix}__{f.name}"] = inner
            out.update(nested_params(f"{prefix}__{f.name}", inner))
    return out


__all__ = ["DEFAULT_CANDIDATES", "DEFAULT_EMA_DECAY", "DEFAULT_ENSEMBLE", "DEFAULT_SCREEN_SPLITS", "DEFAULT_SPLITS",
           "FastSearch", "Fixed", "GLISrSearch", "SEARCHES", "Search", "SearchSpace", "check_search", "replaced", "search_from_keywords", "search_from_table", "search_table"]


def kwargs_of_table(table: Mapping[str, Any], where: tuple) -> dict[str, Any]:
    """A method table's NeuralMoment arguments: its ``search`` table as a search.

    A table without ``search`` is the paper's GLIS-r protocol, as a study's
    ``m3``/``m4`` keys have always meant. 0.2's flat keys (``tuner``, ``budget``,
    ``layers``, ...) still work until 0.4.0, read as 0.2 read them, with a
    ``DeprecationWarning`` that spells them as a ``[...search]`` table.

    ``where`` is the table's location, ``("methods", "m3")``, for the messages.
    """
    kwargs = dict(table)
    old = {name: kwargs.pop(name) for name in OLD_KEYWORDS if name in kwargs}
    if "search" in kwargs:
        if old:
            raise ValidationError(next(iter(old)), "give it in the search table, not beside it: the 0.2 keys "
                                  f"{', '.join(old)} are deprecated, and the search table replaces them")
        try:
            kwargs["search"] = search_from_table(kwargs["search"])
        except ValidationError as exc:
            raise exc.at("search") from None
        return kwargs
    search = search_from_keywords(**({"tuner": "glisr"} | old))
    if old:
        name = ".".join(str(part) for part in where)
        table = search_table(search)  # every field: 0.2's defaults for the ones not given, spelled out
        space = table.pop("space", None)
        spelled = ", ".join(f"{key} = {value!r}" for key, value in table.items())
        space = ", ".join(f"{key} = {value!r}" for key, value in (space or {}).items())
        warn(f"{name}: the keys {', '.join(old)} are deprecated since 0.3.0 and will be removed in 0.4.0; write "
             f"[{name}.search] with {spelled}" + (f", and [{name}.search.space] with {space}" if space else ""),
             DeprecationWarning)
    kwargs["search"] = search
    return kwargs


def keywords_of_table(table: Mapping[str, Any]) -> dict[str, Any]:
    """A method table in 0.2's flat keys, the form a study's configuration hash reads.

    So a study written with a ``search`` table hashes as the same study written
    in 0.2's keys, and resumes: ``kind = "fast"`` is ``tuner = "fast"``, ``"glisr"``
    no ``tuner`` (a table's default), ``"fixed"`` ``hyperparameters``; the space's
    fields are flat keys. A key the table leaves out stays out.
    """
    search = table.get("search")
    if not isinstance(search, Mapping):
        return dict(table)
    flat = _flat_keywords(table, search)
    try:  # the flat form only where 0.2 read it as the same search: else the table's own form
        same = search_from_table(search) == search_from_table(persist.search_table_of_0_2(
            **({"tuner": "glisr"} | {k: v for k, v in flat.items() if k in OLD_KEYWORDS})))
    except (ValidationError, TypeError):
        same = False
    return flat if same else dict(table)


def _flat_keywords(table: Mapping[str, Any], search: Mapping[str, Any]) -> dict[str, Any]:
    out = {key: value for key, value in table.items() if key != "search"}
    fields = {key: value for key, value in search.items() if key not in ("kind", "space")}
    if search.get("kind") == "fixed":
        hp = {("eps" if key == "learning_rate" else key): fields.pop(key)
              for key in ("L", "n1", "rho", "lam", "learning_rate") if key in fields}
        out["hyperparameters"] = hp
    elif search.get("kind") == "fast":
        out["tuner"] = "fast"
    space = search.get("space", {})
    return out | (dict(space) if isinstance(space, Mapping) else {"space": space}) | fields
