"""Exception and warning classes of momentmatch.

Every error the package raises derives from :class:`MomentMatchError`. Bad user
input raises :class:`ValidationError`, which is also a :class:`ValueError`.
"""

from __future__ import annotations

import re

#: A message's leading field name: ``"methods.m2.n_folds: expected ..."`` -> ``"methods.m2.n_folds"``.
_FIELD = re.compile(r"([A-Za-z_][\w.\[\]'-]*): ")


class MomentMatchError(Exception):
    """Base class of all momentmatch errors.

    Parameters
    ----------
    message : str
        ``"field: what was wrong; what was expected"`` where a field is at fault.
    field : str, optional
        The parameter, key or column at fault (a dotted path for a configuration
        key). By default the name that starts the message, if it starts with one.

    Attributes
    ----------
    field : str or None
        What a caller (the command line) needs to say which of its own names was
        at fault, without parsing the message.
    """

    def __init__(self, message: str = "", *, field: str | None = None):
        super().__init__(message)
        if field is None and isinstance(message, str):
            match = _FIELD.match(message)
            field = match[1] if match else None
        self.field = field

    def __reduce__(self):  # keeps .field across pickling (Dask sends errors between processes)
        return (_rebuild, (type(self), str(self), self.field, dict(vars(self))))


def _rebuild(cls: type, message: str, field: str | None, attributes: dict) -> "MomentMatchError":
    error = cls.__new__(cls)
    MomentMatchError.__init__(error, message, field=field)
    vars(error).update(attributes)
    return error


class ValidationError(MomentMatchError, ValueError):
    """Invalid user input; the message names the field (:attr:`field`) and what was expected."""


class StudyNotFound(ValidationError):
    """A folder that should hold a study holds none (no results store); :attr:`folder` names it."""

    def __init__(self, message: str, folder: str):
        super().__init__(message, field="folder")
        self.folder = folder


class NotFittedError(ValidationError):
    """An estimator was used before ``fit``."""


class SimulationError(MomentMatchError, RuntimeError):
    """The ODE solver failed; the message gives the time reached and the solver's message."""

    def __init__(self, message: str, t_reached: float | None = None):
        super().__init__(message, field="solver")
        self.t_reached = t_reached


class DivergenceError(SimulationError):
    """A reduced model's state left its bound or became non-finite."""


class GridBoundaryWarning(UserWarning):
    """A hyperparameter chosen by cross-validation lies on the edge of its grid."""


class ExtrapolationWarning(UserWarning):
    """A moment was evaluated far from the data it was fitted on; the message gives the share."""
