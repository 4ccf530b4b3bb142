"""The optional parts of the package, and the error that names the install line of a missing one.

``pip install momentmatch`` gives M1, M2, the reduced model (8), ``design_delta``,
data, saving and loading, and the command line's ``fit`` and ``predict`` for those
methods. The rest comes with an extra (pyproject.toml's
``optional-dependencies``): the package imports each of them only where it is
used, and checks for it first with :func:`require_extra`, so that a user without
it reads which extra to install, not a ``ModuleNotFoundError`` from inside.
"""

from __future__ import annotations

import importlib.util
from typing import Optional

from .errors import MissingExtraError

#: Each extra: what it serves, and the top-level modules it installs.
EXTRAS: dict[str, tuple[str, tuple[str, ...]]] = {
    "neural": ("for the neural methods M3 and M4", ("jax", "optax", "optuna")),
    "study": ("for a study on several workers or a Dask scheduler; one worker needs none", ("dask", "distributed")),
    "slurm": ("for a study on SLURM", ("dask", "distributed", "dask_jobqueue")),
    "control": ("for python-control models", ("control",)),
}


def installed(module: str) -> bool:
    """Whether ``module`` (a top-level name) can be imported here, found without importing it."""
    try:
        return importlib.util.find_spec(module) is not None
    except ImportError:  # a finder that refuses it (or a parent that fails to import): not usable
        return False


def missing_modules(extra: str) -> list[str]:
    """The modules of ``extra`` that cannot be imported here (none once it is installed)."""
    return [module for module in EXTRAS[extra][1] if not installed(module)]


def require_extra(extra: Optional[str], what: str) -> None:
    """Raise :class:`~momentmatch.errors.MissingExtraError` unless every module of ``extra`` is installed.

    Parameters
    ----------
    extra : str or None
        A key of :data:`EXTRAS`; None, the core install, needs nothing.
    what : str or tuple
        Who needs it, the error's location: ``"NeuralMoment.fit"``,
        ``("methods", "m3")``.

    Examples
    --------
    >>> from momentmatch.extras import require_extra
    >>> require_extra("neural", "NeuralMoment.fit")  # installed here: nothing happens
    """
    missing = [] if extra is None else missing_modules(extra)
    if missing:
        them = "it" if len(missing) == 1 else "them"
        raise MissingExtraError(
            what, f"{', '.join(missing)} not installed; the {extra} extra installs {them} ({EXTRAS[extra][0]}): "
            f"pip install 'momentmatch[{extra}]'", extra=extra)
