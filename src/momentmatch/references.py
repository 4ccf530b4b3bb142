"""References ``"module:attribute"``: the one way the package names, checks and imports a user's object.

A generator, a ``delta`` or a benchmark that a file or the command line cannot hold
is named by where it lives. :func:`persist.save <momentmatch.persist.save>` writes
such names, :func:`~momentmatch.load` and the study's benchmarks import them.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any, Optional

from .errors import ValidationError


def reference_of(obj: Any) -> Optional[str]:
    """``"module:attribute"`` of a module-level function or class, if it resolves to ``obj`` itself.

    Only modules already imported are searched, so this imports nothing.
    """
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if not module or not qualname or "<" in qualname or module not in sys.modules:
        return None
    target: Any = sys.modules[module]
    for part in qualname.split("."):
        target = getattr(target, part, None)
    return f"{module}:{qualname}" if target is obj else None


def check_reference(spec: Any, role: str) -> str:
    """Raise unless ``spec`` has the form ``"module:attribute"``; the message names ``role``."""
    if not isinstance(spec, str) or spec.count(":") != 1 or not all(spec.split(":")):
        raise ValidationError(f"{role}: expected a reference 'module:attribute', got {spec!r}")
    return spec


def resolve_reference(spec: str, role: str) -> Any:
    """Import ``"module:attribute"`` (the attribute may be dotted); errors name ``role``."""
    module_name, attribute = check_reference(spec, role).split(":")
    try:
        target: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValidationError(f"{role}: cannot import module {module_name!r} of {spec!r}: {exc}") from exc
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise ValidationError(f"{role}: {spec!r} does not exist (no attribute {part!r})")
        target = getattr(target, part)
    return target
