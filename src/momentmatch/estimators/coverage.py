"""Where an estimator's data lie in q-space, and how far a query is from them.

A fitted estimator keeps a thinned copy of its scaled inputs ``q / input_scale``
and each point's *spacing*: the largest gap between successive distances to its
nearest other kept points. The distance of a query to its nearest data point, in
that point's spacing, says whether the estimate there is an interpolation (about
0.5 on the data's own orbit, up to about 1 where passes interleave) or an
extrapolation. Both come from the data's
geometry alone, so any order of the rows (shuffled for ``train_test_split``, say)
gives the same coverage (docs/design.md, "Extrapolation warnings").

Why the largest gap, and not the nearest neighbour's distance: data that go round
an orbit several times put samples of different passes arbitrarily close to each
other, and passes that coincide (a period of a whole number of samples) put them
on top of each other. A nearest-neighbour spacing then shrinks to nothing. Sorted,
the distances to the neighbours of a point on a curve rise in steps: a small step
within a bunch of passes' samples at one state, and one sample gap to the next
bunch. The largest step is that gap, however many passes lie on each other (up to
:data:`NEIGHBOURS` of them within a gap; any number within :data:`SAME_STATE`, which
count as one state). S1 as printed is the case in point of an
extrapolation: its test window lies on an arc of the generator's orbit that the
data window never visits.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import ExtrapolationWarning, warn

#: Most data points kept (a seeded random choice among the sorted states beyond that): 2000 x d_q floats.
MAX_POINTS = 2000

#: The neighbours whose sorted distances give a point's spacing: their largest step. More
#: would take the jump to another experiment's orbit for a step where an experiment has
#: few samples.
NEIGHBOURS = 16

#: Scaled inputs (of unit standard deviation) closer than this are one state: passes that
#: coincide up to rounding or an integrator's drift, however many. The data's own gaps
#: are far wider (2000 kept points along an orbit of unit size are 1e-3 apart).
SAME_STATE = 1e-5

#: A query farther than this many spacings from every data point is extrapolated.
EXTRAPOLATION_DISTANCE = 3.0

#: An ExtrapolationWarning is raised when more than this share of the queries is extrapolated.
EXTRAPOLATION_SHARE = 0.1


def data_region(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The kept points (at most :data:`MAX_POINTS`) of scaled inputs ``q (n, d_q)``, and their spacings.

    The rows are sorted, and those within :data:`SAME_STATE` of each other (in cells
    of that size) count once, by the first of them: so neither the order of the rows
    nor repeated samples change what is kept. Beyond ``MAX_POINTS``, a random choice
    of the sorted states from a fixed seed is kept (every k-th would alias: with
    symmetric data, ties in the first column put every other sorted row on one
    branch). A point's spacing is the largest step between the sorted distances to
    its :data:`NEIGHBOURS` nearest other kept points, the first step being the
    distance to the nearest (module docstring).
    """
    q = np.asarray(q, dtype=float)
    rows = q[np.lexsort(q.T[::-1])]  # lexicographic: the first column first
    _, first = np.unique(np.floor(rows / SAME_STATE), axis=0, return_index=True)
    points = rows[np.sort(first)]
    if len(points) > MAX_POINTS:
        points = points[np.sort(np.random.default_rng(0).choice(len(points), MAX_POINTS, replace=False))]
    if len(points) < 2:  # a constant input: no spacing of its own, so a typical scale
        return points, np.full(len(points), max(float(np.sqrt(np.mean(points**2))), 1.0))
    k = min(NEIGHBOURS, len(points) - 1)
    nearest, _ = cKDTree(points).query(points, k=k + 1)  # itself first, at distance 0
    return points, np.max(np.diff(nearest, axis=1), axis=1)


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
