import numpy as np

from momentmatch.optim import RandomSearch


def test_design_then_uniform_draws_within_the_box():
    opt = RandomSearch([0.0, 1e-6], [1.0, 1e-1], [False, True], budget=7, n_initial=4, seed=0)
    design = opt.ask()
    assert design.shape == (4, 2)
    rest = np.vstack([opt.ask(2), opt.ask()])
    assert rest.shape == (3, 2) and opt.done
    points = np.vstack((design, rest))
    assert np.all((points[:, 0] >= 0) & (points[:, 0] <= 1) & (points[:, 1] >= 1e-6) & (points[:, 1] <= 1e-1))


def test_same_seed_same_points():
    def run(seed):
        opt = RandomSearch([0, 0], [1, 1], budget=6, n_initial=3, seed=seed)
        return np.vstack([opt.ask() for _ in range(4)])

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))
