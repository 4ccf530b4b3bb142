"""Study configuration: the presets shipped as TOML, and command-line overrides."""

from __future__ import annotations

import hashlib
import json
import os
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from typing import Any, Mapping, Optional, Sequence

from .. import benchmarks
from .._checks import positive_int
from ..errors import ValidationError
from ..methods import get_method
from .cluster import SlurmSettings

_KEYS = {"name", "description", "runs", "seed", "benchmarks", "methods", "cluster"}


@dataclass(frozen=True)
class StudyConfig:
    """What a Monte Carlo study runs: benchmarks x methods x runs, from one seed.

    Examples
    --------
    >>> from momentmatch.study import StudyConfig
    >>> config = StudyConfig(name="tiny", runs=2, seed=0, benchmarks=("s2",), methods={"m1": {}, "m2": {"n_repeats": 1}})
    >>> config.runs * len(config.benchmarks) * len(config.methods)       # tasks
    4
    >>> len(config.hash)
    64
    """

    name: str
    runs: int
    seed: int
    benchmarks: tuple[str, ...]
    methods: Mapping[str, Mapping[str, Any]]
    description: str = ""
    #: Where the workers run (a study file's ``[cluster]`` table). Not part of
    #: :meth:`to_dict` or :attr:`hash`: it never changes the results.
    cluster: Optional[SlurmSettings] = field(default=None, compare=False)

    def __post_init__(self) -> None:
        positive_int("runs", self.runs)
        positive_int("seed", self.seed, minimum=0)
        if not self.benchmarks:
            raise ValidationError("benchmarks", "expected at least one benchmark name")
        for name in self.benchmarks:
            try:
                benchmarks.get(name)
            except ValidationError as exc:  # the key of a study file is "benchmarks"
                raise ValidationError("benchmarks", exc.problem) from exc
        if len(set(self.benchmarks)) != len(self.benchmarks):
            raise ValidationError("benchmarks", f"names repeat in {list(self.benchmarks)}")
        if self.cluster is not None and not isinstance(self.cluster, SlurmSettings):
            raise ValidationError("cluster", f"expected SlurmSettings, got {self.cluster!r}")
        if not self.methods:
            raise ValidationError("methods", "expected at least one method")
        for name, params in self.methods.items():
            if not isinstance(params, Mapping):
                raise ValidationError(("methods", name), f"expected a table of parameters, got {params!r}")
            get_method(name).validate(params)

    def to_dict(self) -> dict[str, Any]:
        """The configuration as plain JSON-ready data."""
        return {"name": self.name, "description": self.description, "runs": self.runs, "seed": self.seed,
                "benchmarks": list(self.benchmarks), "methods": {k: dict(v) for k, v in self.methods.items()}}

    @property
    def hash(self) -> str:
        """SHA-256 of what determines the results: runs, seed, benchmarks, methods."""
        core = {k: v for k, v in self.to_dict().items() if k not in ("name", "description")}
        core["methods"] = {name: get_method(name).hashed(params) for name, params in core["methods"].items()}
        return hashlib.sha256(json.dumps(core, sort_keys=True).encode()).hexdigest()

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], source: str = "config") -> "StudyConfig":
        """Build from a parsed TOML table; unknown keys and wrong types name the key."""
        unknown = set(table) - _KEYS
        if unknown:
            raise ValidationError(f"{source}: unknown key(s) {sorted(unknown)}; expected {sorted(_KEYS)}")
        missing = {"runs", "benchmarks", "methods"} - set(table)
        if missing:
            raise ValidationError(f"{source}: missing key(s) {sorted(missing)}")
        bench = table["benchmarks"]
        if not isinstance(bench, list) or not all(isinstance(b, str) for b in bench):
            raise ValidationError("benchmarks", f"expected a list of names, got {bench!r}", source=source)
        methods = table["methods"]
        if not isinstance(methods, Mapping):
            raise ValidationError("methods", f"expected a table of method tables, got {methods!r}", source=source)
        for key in ("name", "description"):
            if key in table and not isinstance(table[key], str):
                raise ValidationError(key, f"expected a string, got {table[key]!r}", source=source)
        try:
            return cls(
                name=str(table.get("name", source)),
                description=str(table.get("description", "")),
                runs=table["runs"],
                seed=table.get("seed", 0),
                benchmarks=tuple(bench),
                methods={name: dict(params) if isinstance(params, Mapping) else params for name, params in methods.items()},
                cluster=SlurmSettings.from_table(table["cluster"]) if "cluster" in table else None,
            )
        except ValidationError as exc:  # the location stays the key's path; the file leads the message
            raise exc.within(source) from exc

    def with_overrides(
        self,
        runs: int | None = None,
        benchmarks: Sequence[str] | None = None,
        methods: Sequence[str] | None = None,
        seed: int | None = None,
    ) -> "StudyConfig":
        """A copy with the command-line overrides applied (``None`` keeps a field)."""
        changes: dict[str, Any] = {}
        if runs is not None:
            changes["runs"] = runs
        if seed is not None:
            changes["seed"] = seed
        if benchmarks is not None:
            changes["benchmarks"] = tuple(benchmarks)
        if methods is not None:
            changes["methods"] = {name: dict(self.methods.get(name, {})) for name in methods}
        return replace(self, **changes)


def preset_names() -> list[str]:
    """Names of the presets shipped with the package.

    Examples
    --------
    >>> from momentmatch.study import preset_names
    >>> preset_names()
    ['fast', 'paper', 'quick', 'suite']
    """
    files = resources.files("momentmatch.study").joinpath("presets").iterdir()
    return sorted(f.name.removesuffix(".toml") for f in files if f.name.endswith(".toml"))


def load_preset(name: str) -> StudyConfig:
    """The shipped preset ``name`` (``"quick"``, ``"paper"``, ``"fast"`` or ``"suite"``).

    Examples
    --------
    >>> from momentmatch.study import load_preset
    >>> quick = load_preset("quick")
    >>> quick.runs, sorted(quick.methods)
    (5, ['m1', 'm2', 'm3', 'm4'])
    >>> load_preset("paper").runs
    51
    """
    if name not in preset_names():
        raise ValidationError("preset", f"unknown preset {name!r}; expected one of {', '.join(preset_names())}")
    text = resources.files("momentmatch.study").joinpath("presets", f"{name}.toml").read_text()
    return StudyConfig.from_dict(tomllib.loads(text), source=f"preset {name}")


def load_config(path: str | os.PathLike) -> StudyConfig:
    r"""A user's study from a TOML file (same keys as the presets); every error names the key.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from momentmatch.study import load_config
    >>> lines = ["runs = 3", 'benchmarks = ["s2"]', "[methods.m1]", "[methods.m2]", "n_folds = 5"]
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "mine.toml"
    ...     _ = path.write_text("\n".join(lines))
    ...     config = load_config(path)
    >>> config.runs, config.benchmarks, dict(config.methods["m2"])
    (3, ('s2',), {'n_folds': 5})
    """
    try:
        with open(path, "rb") as fh:
            table = tomllib.load(fh)
    except FileNotFoundError as exc:
        raise ValidationError("path", f"no such study file {path}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ValidationError(f"{path}: not valid TOML: {exc}") from exc
    table.setdefault("name", os.path.splitext(os.path.basename(os.fspath(path)))[0])
    return StudyConfig.from_dict(table, source=os.fspath(path))
