"""Exception and warning classes of momentmatch.

Every error the package raises derives from :class:`MomentMatchError`. Bad user
input raises :class:`ValidationError`, which is also a :class:`ValueError`.
"""

from __future__ import annotations


class MomentMatchError(Exception):
    """Base class of all momentmatch errors."""


class ValidationError(MomentMatchError, ValueError):
    """Invalid user input; the message names the field and what was expected."""


class NotFittedError(ValidationError):
    """An estimator was used before ``fit``."""


class SimulationError(MomentMatchError, RuntimeError):
    """The ODE solver failed; the message gives the time reached and the solver's message."""

    def __init__(self, message: str, t_reached: float | None = None):
        super().__init__(message)
        self.t_reached = t_reached


class DivergenceError(SimulationError):
    """A reduced model's state left its bound or became non-finite."""


class GridBoundaryWarning(UserWarning):
    """A hyperparameter chosen by cross-validation lies on the edge of its grid."""


class ExtrapolationWarning(UserWarning):
    """A moment was evaluated far from the data it was fitted on; the message gives the share."""
