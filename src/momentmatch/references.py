"""References ``"module:attribute"``: the one way the package names, checks and imports a user's object.

A generator, a ``delta`` or a benchmark that a file or the command line cannot hold
is named by where it lives. :func:`persist.save <momentmatch.persist.save>` writes
such names, :func:`~momentmatch.load` and the study's benchmarks import them, from
the working folder first (as ``python -m`` does), then from ``sys.path``.
"""

from __future__ import annotations

import importlib
import os
import sys
import threading
from contextlib import contextmanager
from typing import Any, Iterator, Optional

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
        raise ValidationError(role, f"expected a reference 'module:attribute', got {spec!r}")
    return spec


#: Held while the working folder is on sys.path for an import (re-entrant: an import may resolve a reference).
_SYS_PATH = threading.RLock()


@contextmanager
def working_folder_first() -> Iterator[str]:
    """While the block runs, the working folder comes first on ``sys.path``, as ``python -m`` puts it.

    So that ``momentmatch fit --generator my_plant:generator``, run beside
    ``my_plant.py``, finds it without ``PYTHONPATH``, as ``python -m`` would; and
    so does a study's worker, which starts in the same folder (a local worker, a
    SLURM job). Only for the import: a user's own folder does not shadow the
    modules that the rest of the process imports. Yields the folder.
    """
    with _SYS_PATH:  # threads that import at once (a worker's) must not remove each other's entry
        folder = os.getcwd()
        added = not sys.path or os.path.abspath(sys.path[0] or os.curdir) != folder
        if added:
            sys.path.insert(0, folder)
        try:
            yield folder
        finally:
            if added and sys.path and sys.path[0] == folder:
                del sys.path[0]


def resolve_reference(spec: str, role: str) -> Any:
    """Import ``"module:attribute"`` (the attribute may be dotted), from the working folder first; errors name ``role``."""
    module_name, attribute = check_reference(spec, role).split(":")
    with working_folder_first() as folder:
        try:
            target: Any = importlib.import_module(module_name)
        except ImportError as exc:
            raise ValidationError(role, f"cannot import module {module_name!r} of {spec!r} (looked in the "
                                  f"working folder {folder} first, then on sys.path): {exc}") from exc
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise ValidationError(role, f"{spec!r} does not exist (no attribute {part!r})")
        target = getattr(target, part)
    return target
