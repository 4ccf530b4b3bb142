"""Where an estimator's data lie in q-space, and how far a query is from them.

A fitted estimator keeps a thinned copy of its scaled inputs ``q / input_scale``
and each point's *spacing*: the larger of its distances to the samples before and
after it in time. The distance of a query to its nearest data point, in that
point's spacing, says whether the estimate there is an interpolation (at most
about 0.5 on the data's own orbit) or an extrapolation. Neighbours in time, not
in space, because data that go round an orbit several times put samples of
different passes arbitrarily close to each other. S1 as printed is the case in point: its test window lies on an arc
of the generator's orbit that the data window never visits (docs/design.md,
"Extrapolation warnings").
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import ExtrapolationWarning, warn

#: Most data points kept (every k-th sample beyond that): 2000 x d_q floats.
MAX_POINTS = 2000

#: A query farther than this many spacings from every data point is extrapolated.
EXTRAPOLATION_DISTANCE = 3.0

#: An ExtrapolationWarning is raised when more than this share of the queries is extrapolated.
EXTRAPOLATION_SHARE = 0.1


def data_region(q: np.ndarray, experiment: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The kept points (at most :data:`MAX_POINTS`) of time-ordered scaled inputs ``q (n, d_q)``, and their spacings.

    A point's neighbours in time are those of its own experiment (``experiment``,
    one label per sample; one experiment by default), so the seam between two
    experiments does not make the space between their orbits look covered.
    """
    stride = -(-len(q) // MAX_POINTS)
    points = np.array(q[::stride], dtype=float)
    if len(points) < 2:
        return points, np.ones(len(points))
    labels = np.zeros(len(points)) if experiment is None else np.asarray(experiment)[::stride]
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    steps[labels[1:] != labels[:-1]] = 0.0  # no step across a seam: 0 counts as "no neighbour" below
    spacing = np.maximum(np.r_[steps[:1], steps], np.r_[steps, steps[-1:]])
    positive = spacing[spacing > 0]
    # Repeated points (a constant input), or an experiment of one kept point, have no spacing
    # of their own: borrow a typical one.
    fallback = float(np.median(positive)) if positive.size else max(float(np.sqrt(np.mean(points**2))), 1.0)
    return points, np.where(spacing > 0, spacing, fallback)


def distances(points: np.ndarray, spacings: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distance of each scaled query ``q (n, d_q)`` to its nearest kept data point, in that point's spacing."""
    nearest, index = cKDTree(points).query(q, k=1)
    return np.asarray(nearest, dtype=float).reshape(len(q)) / spacings[np.asarray(index).reshape(len(q))]


def warn_if_extrapolated(distance: np.ndarray, caller: str) -> None:
    """Raise an :class:`~momentmatch.ExtrapolationWarning`, naming ``caller``, when too many queries lie far from the data.

    The warning points at the user's line (:func:`momentmatch.errors.warn`).
    """
    if distance.size == 0:
        return
    share = float(np.mean(distance > EXTRAPOLATION_DISTANCE))
    if share > EXTRAPOLATION_SHARE:
        warn(
            f"{caller}: {100 * share:.0f}% of the {distance.size} states lie farther than "
            f"{EXTRAPOLATION_DISTANCE:g} data spacings from the data the moment was fitted on "
            "(estimator.coverage), so the moment there is extrapolated",
            ExtrapolationWarning,
        )
