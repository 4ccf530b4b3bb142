"""Seeds derived from a seed: the one place that turns (seed, key) into an integer seed.

Every random stream of the package starts from an explicit seed. Where one seed
must give many independent streams (a study's runs, a search's trainings), each
stream's seed is a child of it by :class:`numpy.random.SeedSequence` with a spawn
key, so a stream depends only on its seed and its key, never on the order of draws.
"""

from __future__ import annotations

import numpy as np


def derive_seed(seed: int, *key: int, bits: int = 32) -> int:
    """The integer seed of the child ``key`` of ``seed`` (``SeedSequence(seed, spawn_key=key)``).

    Parameters
    ----------
    seed : int
        The parent seed, >= 0.
    *key : int
        The child's spawn key; none gives the seed's own first word.
    bits : {32, 63}
        32: a uint32, the first word of the child's state. 63: the first 64-bit
        word shifted right by one, so that it is a signed 64-bit integer in SQLite
        and CSV readers.
    """
    sequence = np.random.SeedSequence(seed, spawn_key=key)
    if bits == 32:
        return int(sequence.generate_state(1)[0])
    if bits == 63:
        return int(sequence.generate_state(1, dtype=np.uint64)[0] >> 1)
    raise ValueError(f"bits: expected 32 or 63, got {bits!r}")
