import numpy as np
import pytest

import momentmatch as mm
from momentmatch.optim import GLISr
from momentmatch.optim.glisr import idw_distance, plog

BRANIN_MIN = 0.397887
HARTMANN3_MIN = -3.86278


def branin(x):
    x1, x2 = x[:, 0], x[:, 1]
    b, c, t = 5.1 / (4 * np.pi**2), 5 / np.pi, 1 / (8 * np.pi)
    return (x2 - b * x1**2 + c * x1 - 6) ** 2 + 10 * (1 - t) * np.cos(x1) + 10


_A = np.array([[3, 10, 30], [0.1, 10, 35], [3, 10, 30], [0.1, 10, 35]])
_C = np.array([1, 1.2, 3, 3.2])
_P = 1e-4 * np.array([[3689, 1170, 2673], [4699, 4387, 7470], [1091, 8732, 5547], [381, 5743, 8828]])


def hartmann3(x):
    return -np.sum(_C * np.exp(-np.sum(_A[None] * (x[:, None, :] - _P[None]) ** 2, axis=2)), axis=1)


def minimize(f, lower, upper, budget, n_initial, seed):
    opt = GLISr(lower, upper, budget=budget, n_initial=n_initial, seed=seed)
    while not opt.done:
        x = opt.ask()
        opt.tell(x, f(x))
    assert opt.n_evaluated == budget
    return opt.best_f


def random_search(f, lower, upper, budget, seed):
    return float(f(np.random.default_rng(1000 + seed).uniform(lower, upper, (budget, len(lower)))).min())


@pytest.mark.slow
@pytest.mark.parametrize(
    "f, lower, upper, budget, n_initial, f_min",
    [(branin, [-5, 0], [10, 15], 40, 8, BRANIN_MIN), (hartmann3, [0, 0, 0], [1, 1, 1], 60, 10, HARTMANN3_MIN)],
    ids=["branin", "hartmann3"],
)
def test_glisr_finds_the_global_minimum(f, lower, upper, budget, n_initial, f_min):
    gaps = np.array([minimize(f, lower, upper, budget, n_initial, seed) - f_min for seed in range(10)])
    random_gaps = np.array([random_search(f, lower, upper, budget, seed) - f_min for seed in range(10)])
    assert np.all(gaps > -1e-6)  # never below the true minimum
    assert np.sum(gaps < 1e-2) >= 6, gaps  # within 1e-2 in most of 10 seeds
    assert gaps.mean() < random_gaps.mean()


def test_log_scaled_dimension_and_initial_design():
    opt = GLISr([1e-6, 0.0], [1e-1, 1.0], log_scale=[True, False], budget=8, n_initial=5, seed=3)
    design = opt.ask()
    assert design.shape == (5, 2)
    assert np.all((design[:, 0] >= 1e-6) & (design[:, 0] <= 1e-1))
    # Latin hypercube in log10 space: one point per fifth of each axis.
    strata = np.floor((np.log10(design[:, 0]) + 6) / 5 * 5).astype(int)
    assert sorted(strata) == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(opt.from_unit(opt.to_unit(design)), design)


def test_ask_a_batch_never_repeats_a_point():
    opt = GLISr([0, 0], [1, 1], budget=12, n_initial=6, seed=0)
    x = opt.ask()
    opt.tell(x, np.sum((x - 0.5) ** 2, axis=1))
    batch = opt.ask(3)
    assert batch.shape == (3, 2)
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(batch) for b in batch[i + 1:]]
    assert min(gaps) > 1e-6  # no point is asked twice
    opt.tell(batch, np.sum((batch - 0.5) ** 2, axis=1))
    assert opt.n_evaluated == 9 and not opt.done


def test_same_seed_same_sequence():
    def run(seed):
        opt = GLISr([0, 0], [1, 1], budget=10, n_initial=4, seed=seed)
        while not opt.done:
            x = opt.ask()
            opt.tell(x, np.sum((x - 0.3) ** 2, axis=1))
        return opt.X

    np.testing.assert_array_equal(run(5), run(5))
    assert not np.array_equal(run(5), run(6))


def test_non_finite_values_are_tolerated():
    opt = GLISr([0, 0], [1, 1], budget=8, n_initial=4, seed=0)
    x = opt.ask()
    opt.tell(x, [1.0, np.inf, np.nan, 0.5])
    assert np.all(np.isfinite(opt.F)) and opt.best_f == 0.5
    nxt = opt.ask()
    assert np.all(np.isfinite(nxt))


def test_idw_distance_is_zero_at_samples_and_grows_away():
    samples = np.array([[0.0, 0.0], [1.0, 0.0]])
    z = idw_distance(np.array([[0.0, 0.0], [0.5, 0.5], [-1.0, 1.0]]), samples)
    assert z[0] == 0.0 and 0 < z[1] < z[2] < 1


def test_idw_distance_is_the_definition_to_the_bit():
    """GLIS-r's path depends on every bit of z: the fast form must equal the broadcast definition."""
    rng = np.random.default_rng(5)
    for n_points, n_samples in [(60, 100), (2000, 57), (1, 1), (7, 3)]:
        x, samples = rng.uniform(-1, 1, (n_points, 3)), rng.uniform(-1, 1, (n_samples, 3))
        inv = np.sum(1.0 / np.sum((x[:, None, :] - samples[None, :, :]) ** 2, axis=2), axis=1)
        np.testing.assert_array_equal(idw_distance(x, samples), (2.0 / np.pi) * np.arctan(1.0 / inv))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"lower": [1, 0], "upper": [0, 1]}, "bounds: expected lower < upper"),
        ({"log_scale": [True, False], "lower": [0, 0]}, "log-scaled dimensions need positive bounds"),
        ({"n_initial": 10, "budget": 10}, "n_initial: expected fewer than budget=10"),
        ({"log_scale": [True]}, "log_scale: expected 2 flags"),
    ],
)
def test_bad_arguments(kwargs, message):
    args = {"lower": [0.1, 0.1], "upper": [1, 1], "budget": 10, "n_initial": 4} | kwargs
    with pytest.raises(mm.ValidationError, match=message):
        GLISr(**args)


def test_protocol_errors():
    opt = GLISr([0, 0], [1, 1], budget=5, n_initial=4, seed=0)
    with pytest.raises(mm.ValidationError, match="tell: point .* was not asked for"):
        opt.tell([[0.123, 0.456]], [1.0])
    x = opt.ask()
    with pytest.raises(mm.ValidationError, match="tell: got 4 points but 1 values"):
        opt.tell(x, [1.0])
    opt.tell(x, np.ones(4))
    opt.tell(opt.ask(), [0.0])
    with pytest.raises(mm.ValidationError, match="budget of 5 evaluations is spent"):
        opt.ask()


def test_plog_is_monotone_and_odd():
    f = np.array([-100.0, -1.0, 0.0, 2.0, 1e6])
    assert np.all(np.diff(plog(f)) > 0) and plog(np.array([0.0]))[0] == 0.0
    np.testing.assert_allclose(plog(-f), -plog(f))
