"""Data shared by the trainer benchmarks: one S2 run's training/validation split."""

from __future__ import annotations

import numpy as np

import momentmatch as mm
from momentmatch.estimators.base import input_scale


def s2_split(seed: int = 0, n_val: int = 300):
    """The 80/20 split of one S2 Monte Carlo run's scaled data, as the neural estimator makes it.

    Returns ``(q_train, z_train, q_val, z_val)`` in float32.
    """
    data = mm.benchmarks.get("s2").sample_run(seed).data
    q = data.q / input_scale(data.q)
    order = np.random.default_rng(seed).permutation(len(q))
    val, train = order[:n_val], order[n_val:]
    return tuple(a.astype(np.float32) for a in (q[train], data.z[train], q[val], data.z[val]))
