"""Study configuration: the presets shipped as TOML, and command-line overrides."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from typing import Any, Mapping, Sequence

from .. import benchmarks
from .._checks import positive_int
from ..errors import ValidationError
from .methods import check_method

_KEYS = {"name", "description", "runs", "seed", "benchmarks", "methods"}


@dataclass(frozen=True)
class StudyConfig:
    """What a Monte Carlo study runs: benchmarks x methods x runs, from one seed."""

    name: str
    runs: int
    seed: int
    benchmarks: tuple[str, ...]
    methods: Mapping[str, Mapping[str, Any]]
    description: str = ""

    def __post_init__(self) -> None:
        positive_int("runs", self.runs)
        positive_int("seed", self.seed, minimum=0)
        if not self.benchmarks:
            raise ValidationError("benchmarks: expected at least one benchmark name")
        for name in self.benchmarks:
            benchmarks.get(name)
        if len(set(self.benchmarks)) != len(self.benchmarks):
            raise ValidationError(f"benchmarks: names repeat in {list(self.benchmarks)}")
        if not self.methods:
            raise ValidationError("methods: expected at least one method")
        for name, params in self.methods.items():
            if not isinstance(params, Mapping):
                raise ValidationError(f"methods.{name}: expected a table of parameters, got {params!r}")
            check_method(name, params)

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
            raise ValidationError(f"{source}: benchmarks: expected a list of names, got {bench!r}")
        methods = table["methods"]
        if not isinstance(methods, Mapping):
            raise ValidationError(f"{source}: methods: expected a table of method tables, got {methods!r}")
        return cls(
            name=str(table.get("name", source)),
            description=str(table.get("description", "")),
            runs=table["runs"],
            seed=table.get("seed", 0),
            benchmarks=tuple(bench),
            methods={name: dict(params) if isinstance(params, Mapping) else params for name, params in methods.items()},
        )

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
    """Names of the presets shipped with the package."""
    files = resources.files("momentmatch.study").joinpath("presets").iterdir()
    return sorted(f.name.removesuffix(".toml") for f in files if f.name.endswith(".toml"))


def load_preset(name: str) -> StudyConfig:
    """The shipped preset ``name`` (``"quick"`` or ``"paper"``)."""
    if name not in preset_names():
        raise ValidationError(f"preset: unknown preset {name!r}; expected one of {', '.join(preset_names())}")
    text = resources.files("momentmatch.study").joinpath("presets", f"{name}.toml").read_text()
    return StudyConfig.from_dict(tomllib.loads(text), source=f"preset {name}")
