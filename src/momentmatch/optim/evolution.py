"""Differential evolution over [-1, 1]^n, one vectorized call per generation.

GLIS-r minimizes its acquisition with it (about a hundred generations per proposed
point). It is scipy's ``differential_evolution`` with ``strategy="best1bin"``,
``updating="deferred"``, ``init="latinhypercube"``, ``vectorized=True`` and
``polish=False``, written again for one reason: scipy draws each member's donors
with a Python-level shuffle of the whole population (``_select_samples``), which
dominates an acquisition's time on GLIS-r's small populations. Here one generation
draws all the donors in three array calls.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .box import latin_hypercube


def _donors(size: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Two donor indices per member ``i``, distinct from each other and from ``i``, uniformly."""
    member = np.arange(size)
    first = rng.integers(0, size - 1, size)
    first += first >= member
    second = rng.integers(0, size - 2, size)
    low, high = np.minimum(member, first), np.maximum(member, first)
    second += second >= low
    second += second >= high
    return first, second


def differential_evolution(
    func: Callable[[np.ndarray], np.ndarray],
    dimension: int,
    rng: np.random.Generator,
    popsize: int = 20,
    maxiter: int = 150,
    tol: float = 1e-8,
    mutation: tuple[float, float] = (0.5, 1.0),
    recombination: float = 0.7,
) -> np.ndarray:
    """Minimize ``func`` over [-1, 1]^dimension by DE/best/1/bin (Storn & Price 1997).

    Parameters
    ----------
    func : callable
        Maps points of shape (m, dimension) to values of shape (m,).
    dimension : int
        Number of coordinates.
    rng : numpy.random.Generator
        Source of every draw: the initial Latin hypercube, the dithered scale, the
        donors, the crossover and the re-draw of coordinates that leave the box.
    popsize : int
        Members per dimension (scipy's meaning): ``max(5, popsize * dimension)`` in all.
    maxiter : int
        Most generations after the initial population.
    tol : float
        Stop when the spread of the population's values is at most ``tol`` times the
        magnitude of their mean (scipy's relative criterion, its ``atol`` being 0).
    mutation : (float, float)
        The scale ``F`` is drawn uniformly from this range at every generation (dither).
    recombination : float
        Probability that a coordinate comes from the mutant; one random coordinate always does.

    Returns
    -------
    numpy.ndarray, shape (dimension,)
        The best member found.
    """
    size = max(5, popsize * dimension)
    population = latin_hypercube(dimension, size, rng)
    energies = func(population)
    rows = np.arange(size)
    for _ in range(maxiter):
        if np.std(energies) <= tol * abs(np.mean(energies)):
            break
        scale = rng.uniform(*mutation)
        first, second = _donors(size, rng)
        mutant = population[np.argmin(energies)] + scale * (population[first] - population[second])
        crossover = rng.uniform(size=(size, dimension)) < recombination
        crossover[rows, rng.integers(0, dimension, size)] = True
        trial = np.where(crossover, mutant, population)
        outside = np.abs(trial) > 1.0
        trial[outside] = rng.uniform(-1.0, 1.0, np.count_nonzero(outside))
        trial_energies = func(trial)
        better = trial_energies < energies
        population[better], energies[better] = trial[better], trial_energies[better]
    return population[np.argmin(energies)]
