"""The benchmarks and their registry.

The paper's (Section 6): ``get("s1")`` is the nonlinear RC ladder exactly as printed,
``get("s2")`` the spring-mass-damper, and ``get("s1-periodic")`` is S1 with its test
window moved one generator period later, onto the arc the data cover
(docs/design.md, "F1").

The suite beyond the paper (docs/suite.md): the RL ladders of Doebeli et al. at 100
and 1000 states, with a harmonic, a Van der Pol and a five-tone generator
(``rl-ladder-100``, ``rl-ladder-1000``, ``rl-ladder-vdp``, ``ladder-five-tone``),
the tethered Toda lattice (``toda-100``) and a Duffing oscillator driven by two
incommensurate tones (``duffing-two-tone``).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Callable

from ..errors import ValidationError
from ..references import resolve_reference
from .base import N_TEST, Benchmark, SampledRun
from .duffing import duffing_two_tone_benchmark
from .ladder import (ladder_five_tone_benchmark, rl_ladder_benchmark, rl_ladder_vdp_benchmark)
from .paper import rc_ladder_f, rc_ladder_jac, s1_benchmark, s1_periodic_benchmark, s2_benchmark
# A model saved before this module became a package names its generator's and delta's
# functions as momentmatch.benchmarks:_s2 and so on: they resolve here too.
from .paper import _delta1, _delta2, _l1, _l2, _s1, _s2  # noqa: F401
from .toda import toda_benchmark

# What the API page of this module shows: the registry, and each benchmark's factory
# with its source, equations, windows and noise (Benchmark and SampledRun have their own pages).
__all__ = ["get", "names", "s1_benchmark", "s1_periodic_benchmark", "s2_benchmark", "rl_ladder_benchmark",
           "rl_ladder_vdp_benchmark", "ladder_five_tone_benchmark", "toda_benchmark", "duffing_two_tone_benchmark",
           "rc_ladder_f", "rc_ladder_jac"]

_FACTORIES: dict[str, Callable[[], Benchmark]] = {
    "s1": s1_benchmark,
    "s1-periodic": s1_periodic_benchmark,
    "s2": s2_benchmark,
    "rl-ladder-100": lambda: rl_ladder_benchmark(100),
    "rl-ladder-1000": lambda: rl_ladder_benchmark(1000),
    "rl-ladder-vdp": rl_ladder_vdp_benchmark,
    "toda-100": lambda: toda_benchmark(100),
    "duffing-two-tone": duffing_two_tone_benchmark,
    "ladder-five-tone": ladder_five_tone_benchmark,
}

#: The paper's benchmarks, and the suite beyond them (docs/suite.md).
PAPER = ("s1", "s1-periodic", "s2")
SUITE = ("rl-ladder-100", "rl-ladder-1000", "rl-ladder-vdp", "toda-100", "duffing-two-tone", "ladder-five-tone")


@lru_cache(maxsize=None)
def _get_cached(name: str) -> Benchmark:
    return _FACTORIES[name]()


@lru_cache(maxsize=None)
def _import_benchmark(spec: str) -> Benchmark:
    value = resolve_reference(spec, "benchmark")
    if not isinstance(value, Benchmark):
        raise ValidationError("benchmark", f"{spec!r} is a {type(value).__name__}, expected a momentmatch.Benchmark")
    return value


def names() -> list[str]:
    """Names of the registered benchmarks: the paper's first, then the suite's.

    Examples
    --------
    >>> import momentmatch as mm
    >>> mm.benchmarks.names()[:3]
    ['s1', 's1-periodic', 's2']
    >>> "rl-ladder-1000" in mm.benchmarks.names()
    True
    """
    return list(_FACTORIES)


def get(name: str) -> Benchmark:
    """The registered benchmark ``name`` (``"s2"``, ``"rl-ladder-1000"``, ... : :func:`names`).

    A name of the form ``"module:attribute"`` imports a user's own
    :class:`~momentmatch.Benchmark` (the module must be importable by every worker).

    Raises
    ------
    ValidationError
        If no benchmark of that name is registered or importable.

    Examples
    --------
    >>> import momentmatch as mm
    >>> mm.benchmarks.get("s1").system.n_states
    25
    >>> mm.benchmarks.get("s3")
    Traceback (most recent call last):
        ...
    momentmatch.errors.ValidationError: benchmark: ...
    """
    if not isinstance(name, str):
        raise ValidationError("benchmark", f"expected a name such as 's2' or 'module:attribute', got {name!r}")
    if ":" in name:
        return _import_benchmark(name)
    if name not in _FACTORIES:
        raise ValidationError("benchmark", f"unknown name {name!r}; expected one of {', '.join(_FACTORIES)}")
    return _get_cached(name)
