"""Saving and loading models without pickle: a folder with ``model.json`` and ``arrays.npz``.

A model class turns itself into a *state* (``to_state``) and back (``from_state``).
A state is a tree of dicts, lists, tuples, numbers, strings, numpy arrays and
:class:`ObjectSlot` leaves. This module writes the tree as JSON, with every array
moved to one ``.npz`` file, and reads it back:

- arrays are read with ``np.load(..., allow_pickle=False)``, so a file holds data only;
- a generator or a ``delta`` function cannot be stored, only referred to as
  ``module:attribute``; :func:`load` imports such a reference only when its caller
  passes ``allow_imports=True``, so that opening a file never runs code behind the
  user's back; a lambda cannot be referred to, and must be passed again;
- ``model.json`` carries the SHA-256 of the arrays file and of its own content, so a
  truncated or edited folder is an error, not a model with wrong numbers.

The classes register here (:func:`register`); this module imports none of them, so
no import runs up the package's layers (docs/design.md, "Saving a model").
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import zipfile
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as metadata_version
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from ._checks import positive_int
from .errors import FolderNotEmpty, ObjectNeeded, ValidationError
from .references import check_reference, reference_of, resolve_reference
from .systems import SignalGenerator

#: Written into every ``model.json``. The minor version goes up whenever a model's
#: learned attributes are added to, the major version when a parameter is removed or
#: renamed (2.0: NeuralMoment's ``search``; 2.1 adds its ``architecture_``; 2.2 what ``return_std`` needs),
#: and :data:`MIGRATIONS` upgrades each older
#: one; a newer minor version adds to them, and is read as it is; another major version
#: is refused, unless it is an older one that :data:`MIGRATIONS` upgrades.
FORMAT = "momentmatch-model"
FORMAT_VERSION = "2.3"
METADATA_FILE = "model.json"
ARRAYS_FILE = "arrays.npz"

#: The roles of the objects a state may need, as keywords of :func:`load`.
ROLES = ("generator", "delta")

_REGISTRY: dict[str, type] = {}


def register(cls: type) -> type:
    """Class decorator: ``load`` may build ``cls`` (by its name) from a saved state."""
    _REGISTRY[cls.__name__] = cls
    return cls


def class_named(name: str) -> type:
    """The registered class ``name``."""
    if name not in _REGISTRY:
        raise ValidationError("class", f"{name!r} is not a model class; expected one of {', '.join(_REGISTRY)}")
    return _REGISTRY[name]


@dataclass(frozen=True)
class ObjectSlot:
    """A Python object that a state refers to but cannot hold: a generator or a function.

    Parameters
    ----------
    role : {"generator", "delta"}
        The keyword of :func:`load` that supplies the object again.
    value : object
        The object when saving; when loading, the object the caller passed or the
        imported reference, or None where the model does not need it.
    needed : bool
        Whether the loaded model needs the object: an estimator needs its generator
        only for a system that is not strictly proper; a reduced model needs both.
    """

    role: str
    value: Any
    needed: bool = True


def _slot_source(slot: ObjectSlot, references: Mapping[str, str]) -> dict:
    """How a slot's object can be found again: a reference, a generator of references, or not at all."""
    if slot.role in references:
        return {"reference": references[slot.role]}
    ref = reference_of(slot.value)
    if ref is not None:
        return {"reference": ref}
    if isinstance(slot.value, SignalGenerator):
        s, l = reference_of(slot.value.s), reference_of(slot.value.l)
        if s and l:
            return {"generator": {"s": s, "l": l, "omega0": slot.value.omega0}}
    return {"unreferenceable": type(slot.value).__name__}


def _resolve_slot(node: dict, given: Mapping[str, Any], allow_imports: bool) -> Any:
    role, needed, source = node["__slot__"], node["needed"], node["source"]
    if given.get(role) is not None:
        return given[role]
    if not needed:
        return None
    if "unreferenceable" in source:
        raise ObjectNeeded(
            role, f"the model was saved with a {source['unreferenceable']} made of lambdas or local functions, "
            f"which a file cannot hold; pass it again: load(path, {role}=...)",
            saved_type=source["unreferenceable"],
        )
    refs = [source["reference"]] if "reference" in source else [source["generator"]["s"], source["generator"]["l"]]
    if not allow_imports:
        raise ObjectNeeded(
            role, f"the model refers to {' and '.join(repr(r) for r in refs)}; pass load(path, {role}=...), "
            "or allow_imports=True to import it",
            references=tuple(refs),
        )
    if "reference" in source:
        return resolve_reference(source["reference"], role)
    gen = source["generator"]
    return SignalGenerator(resolve_reference(gen["s"], role), resolve_reference(gen["l"], role), gen["omega0"])


# --- the tree <-> JSON + arrays --------------------------------------------------------

class _Encoder:
    def __init__(self, references: Mapping[str, str]):
        self.references = references
        self.arrays: dict[str, np.ndarray] = {}
        self.must_pass: set[str] = set()

    def array(self, value: np.ndarray, where: str) -> dict:
        if value.dtype.kind not in "biuf":
            raise ValidationError(f"{where}: cannot save an array of dtype {value.dtype}; expected numbers")
        key = f"a{len(self.arrays)}"
        self.arrays[key] = value  # as it is: .npy keeps Fortran order, and BLAS rounds by layout
        return {"__array__": key}

    def __call__(self, value: Any, where: str) -> Any:
        if value is None or isinstance(value, (bool, str)):
            return value
        if isinstance(value, ObjectSlot):
            source = _slot_source(value, self.references)
            if "unreferenceable" in source and value.needed:
                self.must_pass.add(value.role)
            return {"__slot__": value.role, "needed": value.needed, "source": self(source, where)}
        if isinstance(value, (np.bool_,)):
            return bool(value)
        if isinstance(value, (int, np.integer)):
            return int(value)
        if isinstance(value, (float, np.float64)):
            value = float(value)
            return value if math.isfinite(value) else {"__float__": repr(value)}  # strict JSON has no NaN
        if isinstance(value, np.generic) or isinstance(value, np.ndarray):
            return self.array(np.asarray(value), where)
        if isinstance(value, tuple):
            return {"__tuple__": [self(v, f"{where}[{i}]") for i, v in enumerate(value)]}
        if isinstance(value, list):
            return [self(v, f"{where}[{i}]") for i, v in enumerate(value)]
        if isinstance(value, dict):
            if not all(isinstance(k, str) and not k.startswith("__") for k in value):
                raise ValidationError(f"{where}: cannot save a dict whose keys are not plain strings")
            return {k: self(v, f"{where}.{k}") for k, v in value.items()}
        raise ValidationError(f"{where}: cannot save a {type(value).__name__}; expected numbers, strings or arrays")


def _decode(node: Any, arrays: Mapping[str, np.ndarray], given: Mapping[str, Any], allow_imports: bool) -> Any:
    if isinstance(node, list):
        return [_decode(v, arrays, given, allow_imports) for v in node]
    if not isinstance(node, dict):
        return node
    if "__array__" in node:
        key = node["__array__"]
        if key not in arrays:
            raise ValidationError(f"{ARRAYS_FILE}: has no array {key!r}; the model folder is damaged")
        value = arrays[key]
        return value[()] if value.ndim == 0 else value
    if "__float__" in node:
        return float(node["__float__"])
    if "__tuple__" in node:
        return tuple(_decode(v, arrays, given, allow_imports) for v in node["__tuple__"])
    if "__slot__" in node:
        source = _decode(node["source"], arrays, given, allow_imports)
        return _resolve_slot({**node, "source": source}, given, allow_imports)
    return {k: _decode(v, arrays, given, allow_imports) for k, v in node.items()}


# --- older formats ------------------------------------------------------------------

def _number(node: Any) -> float:
    return float(node["__float__"]) if isinstance(node, dict) else float(node)


def _from_1_0(class_name: str, state: dict) -> dict:
    """1.0 -> 1.1: the learned attributes that models of 0.1 and early 0.2 lack, as those versions trained them.

    Today's models have them all, and pass unchanged. An estimator saved before
    ``fit(X, y)`` existed was fitted on a Dataset (``y_ndim_`` 2); M1 before
    ``rank_`` did not record it (None); M3/M4 before ``members_`` are their one
    network, before ``ema_decay_`` trained without averaging, and before
    ``candidates_`` were chosen by validation MSE alone, the first of the least.
    """
    kinds = {cls.__name__ for cls in class_named(class_name).__mro__}  # a subclass's file as its base's
    if "ReducedModel" in kinds:
        return {**state, "moment": _from_1_0(state["moment_class"], state["moment"])}
    learned = dict(state.get("learned") or {})
    if not learned:
        return state
    learned.setdefault("y_ndim_", 2)
    if "PolynomialMoment" in kinds:
        learned.setdefault("rank_", None)
    if "NeuralMoment" in kinds:
        if "members_" not in learned:
            learned.update(members_=[learned["weights_"]], ensemble_=1, splits_=1)
        learned.setdefault("ema_decay_", 0.0)
        if "candidates_" not in learned:
            best = min(learned["trials_"], key=lambda trial: _number(trial["val_mse"]))
            learned.update(candidates_=learned["ensemble_"], screen_splits_=0, n_iter_=int(best["iterations"]))
    return {**state, "learned": learned}


#: The keywords of 0.2's NeuralMoment that 0.3's ``search`` took the place of.
NEURAL_KEYWORDS_0_2 = ("tuner", "layers", "widths", "rho_bounds", "lambda_bounds", "lr_bounds", "budget", "n_initial",
                       "n_trainings", "n_random", "ensemble", "splits", "candidates", "screen_splits", "ema_decay",
                       "hyperparameters")

#: 0.2's defaults, as 0.2 had them (today's may differ): its search space, the paper's budget per (L, n1)
#: pair, and the fast tuner's totals, finalists and averaging.
_SPACE_0_2 = {"layers": [2, 3, 4, 5], "widths": [20, 30, 40], "rho_bounds": [0.1, 1.0], "lambda_bounds": [1e-6, 1e-1],
              "lr_bounds": [1e-5, 1e-1]}
_GLISR_0_2 = {"budget": 100, "n_initial": 50}
_FAST_0_2 = {"n_trainings": 45, "wave": 27, "ensemble": 1, "splits": 9, "candidates": 3, "screen_splits": 2,
             "ema_decay": 0.9}


def search_table_of_0_2(tuner: str = "fast", budget=None, n_initial=None, n_trainings=None, n_random=None,
                        ensemble=None, splits=None, candidates=None, screen_splits=None, ema_decay=None,
                        hyperparameters=None, **space) -> dict:
    """The search table (``estimators.neural.tuning.search_table``'s) that 0.2's NeuralMoment keywords meant.

    A None is the default 0.2 worked out for the tuner. For the keywords, which
    are deprecated since 0.3.0, and for models saved at format 1.1; the search's
    own checks run when the table becomes a search.

    Raises
    ------
    ValidationError
        On a keyword that 0.2 refused too: an unknown ``tuner``, the fast totals
        with ``tuner="glisr"``, ``budget`` or ``n_initial`` with ``tuner="fast"``
        (their 0.2 aliases, removed in 0.3.0), or finalists with ``hyperparameters``.
    """
    if hyperparameters is not None:
        if not isinstance(hyperparameters, Mapping) or set(hyperparameters) != {"L", "n1", "rho", "lam", "eps"}:
            keys = sorted(hyperparameters) if isinstance(hyperparameters, Mapping) else hyperparameters
            raise ValidationError("hyperparameters", "expected exactly the keys ['L', 'n1', 'rho', 'lam', 'eps'], "
                                  f"got {keys}")
        for name, value in (("ensemble", ensemble), ("splits", splits), ("candidates", candidates),
                            ("screen_splits", screen_splits)):
            if value is not None:
                raise ValidationError(name, "hyperparameters= trains one network, so there is no ensemble or "
                                      f"configuration to choose; got {name}={value!r} (leave it out)")
        hp = hyperparameters
        return {"kind": "fixed", "L": hp["L"], "n1": hp["n1"], "rho": hp["rho"], "lam": hp["lam"],
                "learning_rate": hp["eps"], "ema_decay": 0.0 if ema_decay is None else ema_decay}
    if not isinstance(tuner, str) or tuner not in ("fast", "glisr"):
        raise ValidationError("tuner", f"expected one of glisr, fast, got {tuner!r}")
    unknown = sorted(set(space) - set(_SPACE_0_2))
    if unknown:
        raise TypeError(f"search_table_of_0_2() got an unexpected keyword argument {unknown[0]!r}")
    table: dict[str, Any] = {"kind": tuner, "space": {**_SPACE_0_2, **{k: v for k, v in space.items() if v is not None}}}
    fast = tuner == "fast"
    if fast:
        for name, value in (("budget", budget), ("n_initial", n_initial)):
            if value is not None:
                new = "n_trainings" if name == "budget" else "n_random"
                raise ValidationError(name, f"with tuner='fast' it was removed in 0.3.0; use "
                                      f"search=FastSearch({new}={value!r}) ({name} counts per (L, n1) pair, for "
                                      "GLISrSearch)")
        trainings = _FAST_0_2["n_trainings"] if n_trainings is None else positive_int("n_trainings", n_trainings, 2)
        table.update(n_trainings=trainings,
                     n_random=min(_FAST_0_2["wave"], trainings - 1) if n_random is None else n_random)
    else:
        for name, value in (("n_trainings", n_trainings), ("n_random", n_random)):
            if value is not None:
                raise ValidationError(name, f"only tuner='fast' takes it, got {value!r} with tuner='glisr' (which "
                                      "takes budget and n_initial per (L, n1) pair)")
        table.update(budget=_GLISR_0_2["budget"] if budget is None else budget,
                     n_initial=_GLISR_0_2["n_initial"] if n_initial is None else n_initial)
        trainings = (positive_int("budget", table["budget"], 2)
                     * len(_levels(table["space"]["layers"])) * len(_levels(table["space"]["widths"])))
    ensemble = (_FAST_0_2["ensemble"] if fast else 1) if ensemble is None else positive_int("ensemble", ensemble)
    splits = (_FAST_0_2["splits"] if fast else 1) if splits is None else positive_int("splits", splits)
    screen_given = screen_splits is not None
    screen = positive_int("screen_splits", screen_splits) if screen_given else _FAST_0_2["screen_splits"]
    if candidates is None:
        room = screen <= splits - 1
        candidates = min(ensemble + _FAST_0_2["candidates"] - 1, trainings) if fast and room else ensemble
    if candidates == ensemble and not screen_given:
        screen = 0
    elif candidates > ensemble and screen > splits - 1 and not screen_given:
        raise ValidationError("candidates", f"candidates={candidates} are screened on {screen} splits after the "
                              f"search's, and splits={splits} leaves {splits - 1}; expected splits >= {screen + 1} "
                              "(or screen_splits smaller)")
    table.update(ensemble=ensemble, splits=splits, candidates=candidates, screen_splits=screen,
                 ema_decay=(_FAST_0_2["ema_decay"] if fast else 0.0) if ema_decay is None else ema_decay)
    return table


def _levels(values) -> list:
    try:
        return list(values)
    except TypeError:
        raise ValidationError("layers", f"expected a non-empty tuple of integers, got {values!r}") from None


def _plain(node: Any) -> Any:
    """A saved tree's numbers and tuples as Python's (no arrays in a model's parameters)."""
    if isinstance(node, list):
        return [_plain(v) for v in node]
    if isinstance(node, dict):
        if "__float__" in node:
            return float(node["__float__"])
        if "__tuple__" in node:
            return [_plain(v) for v in node["__tuple__"]]
        return {k: _plain(v) for k, v in node.items()}
    return node


def _from_1_1(class_name: str, state: dict) -> dict:
    """1.1 -> 2.0: a NeuralMoment's 0.2 keywords as its ``search`` (:func:`search_table_of_0_2`).

    0.2 read ``budget`` and ``n_initial`` with ``tuner="fast"`` as ``n_trainings`` and
    ``n_random``, with a warning; a model it saved so is read as it trained.
    """
    kinds = {cls.__name__ for cls in class_named(class_name).__mro__}
    if "ReducedModel" in kinds:
        return {**state, "moment": _from_1_1(state["moment_class"], state["moment"])}
    if "NeuralMoment" not in kinds or "search" in state["params"]:
        return state
    params = dict(state["params"])
    old = {name: _plain(params.pop(name)) for name in NEURAL_KEYWORDS_0_2 if name in params}
    if old.get("tuner", "fast") == "fast" and old.get("hyperparameters") is None:
        for alias, name in (("budget", "n_trainings"), ("n_initial", "n_random")):
            if old.get(alias) is not None and old.get(name) is None:
                old[name] = old.pop(alias)
            old.pop(alias, None)
    return {**state, "params": {**params, "search": search_table_of_0_2(**old)}}


def _from_2_0(class_name: str, state: dict) -> dict:
    """2.0 -> 2.1: a NeuralMoment saved before ``architecture`` is the paper's network ("mlp"): its parameter, and
    if fitted all its members and trials too (so that it stays so whatever NeuralMoment's default)."""
    kinds = {cls.__name__ for cls in class_named(class_name).__mro__}
    if "ReducedModel" in kinds:
        return {**state, "moment": _from_2_0(state["moment_class"], state["moment"])}
    if "NeuralMoment" not in kinds or "architecture" in state["params"]:
        return state
    state = {**state, "params": {**state["params"], "architecture": "mlp"}}
    learned = dict(state.get("learned") or {})
    if not learned:
        return state
    trials = [{**trial, "architecture": "mlp"} for trial in learned["trials_"]]
    return {**state, "learned": {**learned, "architecture_": "mlp", "member_architectures_": ["mlp"] * len(
        learned["members_"]), "trials_": trials}}


def _from_2_1(class_name: str, state: dict) -> dict:
    """2.1 -> 2.2: nothing to upgrade. What ``predict(return_std=True)`` needs (M1's ``noise_variance_``,
    ``covariance_factor_`` and ``bias_coef_``; M2's ``n_samples_``, ``prior_variance_`` and, on the low-rank path, ``pivot_factor_``
    and ``posterior_factor_``) comes from the data, which a model file does not hold: such a model predicts as
    before, and ``return_std`` asks for a new fit (``MomentEstimator.predict``)."""
    return state


def _from_2_2(class_name: str, state: dict) -> dict:
    """2.2 -> 2.3: nothing to upgrade. The new hyperparameters (``input_scale`` on every estimator; M1's and
    M2's ``window``, ``period``, ``convergence_tol`` and ``convergence_periods``) take their defaults, which
    are what a 2.2 model was fitted with. A 2.3 model saves them only where they are set
    (``estimators.base.PARAMS_ADDED_IN_2_3``), so that a reader of 2.2 reads the others as they are."""
    return state


#: Each older format version: the next one, and the step that upgrades a state to it
#: (the class's name, the state as ``model.json`` holds it), as the study store migrates
#: its schema. ``load`` applies them in turn, and the estimators know only the current one.
MIGRATIONS: dict[str, tuple[str, Callable[[str, dict], dict]]] = {
    "1.0": ("1.1", _from_1_0),
    "1.1": ("2.0", _from_1_1),
    "2.0": ("2.1", _from_2_0),
    "2.1": ("2.2", _from_2_1),
    "2.2": ("2.3", _from_2_2),
}


def upgraded(class_name: str, state: dict, version: str) -> dict:
    """``state``, saved at format ``version``, in the current format (:data:`MIGRATIONS`, step by step)."""
    while version in MIGRATIONS:
        version, step = MIGRATIONS[version]
        state = step(class_name, state)
    return state


def _digest(metadata: Mapping[str, Any]) -> str:
    text = json.dumps({k: v for k, v in metadata.items() if k != "metadata_sha256"}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# --- public --------------------------------------------------------------------------

def package_version() -> str:
    """The installed momentmatch's version (recorded in every saved model)."""
    try:
        return metadata_version("momentmatch")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "0+unknown"


def listed(entries: Sequence[str], shown: int = 3) -> str:
    """``"a, b, c and 2 more"``: the first ``shown`` names of a folder's entries, for a message."""
    more = f" and {len(entries) - shown} more" if len(entries) > shown else ""
    return ", ".join(entries[:shown]) + more


def check_empty(folder: Path, field: str) -> None:
    """Raise :class:`~momentmatch.errors.FolderNotEmpty` on ``field`` if ``folder`` exists and holds anything.

    A model is written into a new or an empty folder unless its caller asks to
    overwrite: a folder of other files must not get a ``model.json`` mixed among
    them, nor an earlier model be replaced, by a call that did not say so.
    """
    entries = sorted(entry.name for entry in folder.iterdir()) if folder.is_dir() else []
    if entries:
        raise FolderNotEmpty(
            field, f"{folder} exists and is not empty (it holds {listed(entries)}); pass overwrite=True to "
            "replace the model's files in it (no other file is deleted), or name a new folder",
            folder=str(folder), entries=entries,
        )


def remove_model(path: str | os.PathLike) -> None:
    """Delete a model folder's own files (``model.json``, ``arrays.npz``), and the folder if that empties it.

    Nothing else in the folder is deleted: it may hold a user's files.
    """
    folder = Path(os.fspath(path))
    if not folder.is_dir():
        return
    for name in (METADATA_FILE, ARRAYS_FILE):
        (folder / name).unlink(missing_ok=True)
    if not any(folder.iterdir()):
        folder.rmdir()


def save(model: Any, path: str | os.PathLike, references: Optional[Mapping[str, str]] = None,
         overwrite: bool = False) -> Path:
    """Write ``model.to_state()`` to the folder ``path`` (created if needed).

    Parameters
    ----------
    model : a registered class (M1-M4 estimators, ReducedModel)
    path : path-like
        A folder that does not exist or is empty (unless ``overwrite``).
    references : mapping, optional
        ``{"generator": "module:attribute", "delta": ...}``: where ``load`` can import
        an object that is not a module-level function itself (a generator object
        defined in a module, say). Without one, a module-level function or class is
        found by itself; anything else must be passed again to :func:`load`, which
        ``model.json`` records under ``must_pass``.
    overwrite : bool
        Write into a folder that holds files already: its ``model.json`` and
        ``arrays.npz`` are replaced, and no other file is touched or deleted.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    ValidationError
        On a malformed argument, or on ``path`` when it is a file; a
        :class:`~momentmatch.errors.FolderNotEmpty` when it is a folder that holds
        anything (another model's ``model.json``, a user's files) and ``overwrite``
        is False.
    """
    if type(model).__name__ not in _REGISTRY:
        raise ValidationError("model", f"cannot save a {type(model).__name__}; expected one of {', '.join(_REGISTRY)}")
    if not isinstance(path, (str, os.PathLike)) or not os.fspath(path):
        raise ValidationError("path", f"expected a folder path, got {path!r}")
    if references is not None and not isinstance(references, Mapping):
        raise ValidationError("references", f"expected a mapping of role to 'module:attribute', got {references!r}")
    references = dict(references or {})
    for role, spec in references.items():
        if role not in ROLES:
            raise ValidationError("references", f"unknown role {role!r}; expected one of {', '.join(ROLES)}")
        check_reference(spec, ("references", role))
    if not isinstance(overwrite, bool):
        raise ValidationError("overwrite", f"expected True or False, got {overwrite!r}")
    folder = Path(os.fspath(path))
    if folder.exists() and not folder.is_dir():
        raise ValidationError("path", f"{folder} is a file; expected a folder to save the model in")
    if not overwrite:
        check_empty(folder, "path")
    encoder = _Encoder(references)
    state = encoder(model.to_state(), "state")
    folder.mkdir(parents=True, exist_ok=True)
    np.savez(folder / ARRAYS_FILE, **encoder.arrays)
    metadata = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "package_version": package_version(),
        "class": type(model).__name__,
        "must_pass": sorted(encoder.must_pass),
        "arrays_sha256": _file_digest(folder / ARRAYS_FILE),
        "state": state,
    }
    metadata["metadata_sha256"] = _digest(metadata)
    (folder / METADATA_FILE).write_text(json.dumps(metadata, indent=1, allow_nan=False) + "\n")
    return folder


def read_metadata(path: str | os.PathLike) -> dict:
    """The checked ``model.json`` of a model folder (format, version, checksums)."""
    folder = Path(os.fspath(path))
    if not (folder / METADATA_FILE).is_file():
        what = "does not exist" if not folder.exists() else f"holds no {METADATA_FILE}"
        raise ValidationError("path", f"{folder} {what}; expected a folder written by save()")
    try:
        metadata = json.loads((folder / METADATA_FILE).read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValidationError(f"{folder / METADATA_FILE}: not valid JSON ({exc}); the file is truncated or damaged") from None
    if not isinstance(metadata, dict) or metadata.get("format") != FORMAT:
        raise ValidationError(f"{folder / METADATA_FILE}: not a momentmatch model (expected format {FORMAT!r})")
    version = str(metadata.get("format_version", ""))
    if version.split(".")[0] != FORMAT_VERSION.split(".")[0] and version not in MIGRATIONS:
        raise ValidationError(f"{folder / METADATA_FILE}: format version {version!r}; this momentmatch reads "
                              f"version {FORMAT_VERSION.split('.')[0]}.x (written by momentmatch "
                              f"{metadata.get('package_version', '?')})")
    if metadata.get("metadata_sha256") != _digest(metadata):
        raise ValidationError(f"{folder / METADATA_FILE}: its checksum does not match; the file was edited or damaged")
    return metadata


def load(path: str | os.PathLike, generator: Optional[SignalGenerator] = None,
         delta: Optional[Callable | np.ndarray] = None, allow_imports: bool = False) -> Any:
    """Read a model written by ``save`` (``estimator.save`` or ``reduced_model.save``).

    Parameters
    ----------
    path : path-like
        The model's folder.
    generator, delta : optional
        The objects that the model needs and the file could not hold (a lambda, a
        local function), or replacements for its references.
    allow_imports : bool
        Import the ``module:attribute`` references the file names. Off by default: a
        model file never runs code unless its user says so.

    Raises
    ------
    ValidationError
        For a folder that is not a model, another major format version, or a
        checksum that does not match (a truncated or edited file); an
        ``momentmatch.errors.ObjectNeeded`` for a needed object that was not
        passed (its role, as ``field``, and its references as attributes).

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> data = mm.collect_data(plant, gen, (20.0, 40.0), 200, noise_variance=1e-6, rng=0)
    >>> import tempfile
    >>> from pathlib import Path
    >>> folder = tempfile.TemporaryDirectory()
    >>> est = mm.PolynomialMoment().fit(data)
    >>> _ = est.save(Path(folder.name) / "m1")
    >>> back = mm.load(Path(folder.name) / "m1")
    >>> bool(np.array_equal(back.predict(data.omega), est.predict(data.omega)))
    True
    >>> rom = mm.ReducedModel(gen, est, mm.ConstantDelta([1.0, 0.0]))
    >>> _ = rom.save(Path(folder.name) / "rom")
    >>> try:
    ...     mm.load(Path(folder.name) / "rom")      # the generator's lambdas could not be saved
    ... except mm.ValidationError as exc:
    ...     print(exc)
    generator: the model was saved with a SignalGenerator made of lambdas or local functions, ...
    >>> mm.load(Path(folder.name) / "rom", generator=gen).delta
    ConstantDelta([1.0, 0.0])
    >>> folder.cleanup()
    """
    if not isinstance(allow_imports, bool):
        raise ValidationError("allow_imports", f"expected True or False, got {allow_imports!r}")
    if generator is not None and not isinstance(generator, SignalGenerator):
        raise ValidationError("generator", f"expected a SignalGenerator, got {type(generator).__name__}")
    if not isinstance(path, (str, os.PathLike)) or not os.fspath(path):
        raise ValidationError("path", f"expected a folder path, got {path!r}")
    folder = Path(os.fspath(path))
    metadata = read_metadata(folder)
    arrays_path = folder / ARRAYS_FILE
    if not arrays_path.is_file() or _file_digest(arrays_path) != metadata.get("arrays_sha256"):
        raise ValidationError(f"{arrays_path}: missing, or its checksum does not match; the file is truncated or damaged")
    try:
        with np.load(arrays_path, allow_pickle=False) as npz:
            arrays = {key: npz[key] for key in npz.files}
    except (ValueError, OSError, zipfile.BadZipFile) as exc:
        raise ValidationError(f"{arrays_path}: cannot be read ({exc})") from None
    cls = class_named(metadata.get("class"))
    saved = upgraded(metadata["class"], metadata["state"], metadata["format_version"])
    state = _decode(saved, arrays, {"generator": generator, "delta": delta}, allow_imports)
    return cls.from_state(state)
