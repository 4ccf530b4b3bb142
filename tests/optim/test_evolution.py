import numpy as np
import pytest

from momentmatch.optim.evolution import _donors, differential_evolution


@pytest.mark.parametrize("size", [5, 6, 60])
def test_donors_are_distinct_from_each_other_and_the_member(size):
    rng = np.random.default_rng(0)
    counts = np.zeros((size, size))
    for _ in range(2000):
        first, second = _donors(size, rng)
        member = np.arange(size)
        assert np.all((first != member) & (second != member) & (first != second))
        assert first.min() >= 0 and second.max() < size
        counts[member, second] += 1
    # The second donor is uniform over the size - 2 indices left (a loose 5-sigma band).
    off = counts[~np.eye(size, dtype=bool)]
    mean = 2000 / (size - 1)
    assert np.all(np.abs(off - mean) < 5 * np.sqrt(mean))


def rastrigin(x):
    return 10 * x.shape[1] + np.sum((3 * x) ** 2 - 10 * np.cos(2 * np.pi * 3 * x), axis=1)


@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_finds_the_global_minimum_of_a_multimodal_function(dimension):
    shift = np.linspace(-0.4, 0.5, dimension)
    calls = []

    def f(x):
        calls.append(x.shape)
        assert np.all(np.abs(x) <= 1.0)
        return rastrigin(x - shift)

    best = differential_evolution(f, dimension, np.random.default_rng(1), popsize=20, maxiter=300)
    assert best.shape == (dimension,)
    np.testing.assert_allclose(best, shift, atol=1e-3)
    size = max(5, 20 * dimension)
    assert all(shape == (size, dimension) for shape in calls)  # one vectorized call a generation
    assert len(calls) <= 301


def test_same_seed_same_result_and_the_tolerance_stops_early():
    f = lambda x: np.sum(x**2, axis=1) + 1.0  # noqa: E731
    a = differential_evolution(f, 2, np.random.default_rng(5))
    b = differential_evolution(f, 2, np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    calls = []
    differential_evolution(lambda x: calls.append(1) or f(x), 2, np.random.default_rng(5), maxiter=1000, tol=1e-3)
    assert len(calls) < 1001
