"""The random baselines of bench/tuner_quality.py, run through the searches' hooks."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.seeds import derive_seed

_PATH = Path(__file__).resolve().parents[3] / "bench" / "_tuner_baselines.py"
_spec = importlib.util.spec_from_file_location("_tuner_baselines", _PATH)
B = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(B)


def test_random_search_is_a_design_then_uniform_draws_within_the_box():
    opt = B.RandomSearch([0.0, 1e-6], [1.0, 1e-1], [False, True], budget=7, n_initial=4, seed=0)
    design = opt.ask()
    assert design.shape == (4, 2)
    rest = np.vstack([opt.ask(2), opt.ask()])
    assert rest.shape == (3, 2) and opt.done
    points = np.vstack((design, rest))
    assert np.all((points[:, 0] >= 0) & (points[:, 0] <= 1) & (points[:, 1] >= 1e-6) & (points[:, 1] <= 1e-1))


def test_random_search_same_seed_same_points():
    def run(seed):
        opt = B.RandomSearch([0, 0], [1, 1], budget=6, n_initial=3, seed=seed)
        return np.vstack([opt.ask() for _ in range(4)])

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_the_per_pair_baseline_draws_the_paper_schedule_at_random(lti_data):
    kwargs = dict(layers=(2,), widths=(8,), budget=4, n_initial=2, max_iter=20, seed=3)
    est = B.random_estimator(**kwargs).fit(lti_data)
    opt = B.RandomSearch([0.1, 1e-6, 1e-5], [1.0, 1e-1, 1e-1], [False, True, True], 4, 2, derive_seed(3, 0))
    expected = np.vstack([opt.ask(), opt.ask(), opt.ask()])
    np.testing.assert_array_equal([[t["rho"], t["lam"], t["eps"]] for t in est.trials_], expected)
    glisr = mm.NeuralMoment(tuner="glisr", **kwargs).fit(lti_data)
    assert est.trials_[:2] == glisr.trials_[:2]  # the same Latin hypercube, then random draws


@pytest.mark.filterwarnings("ignore::momentmatch.ExtrapolationWarning")
def test_the_fast_random_baseline_keeps_the_fast_schedule(lti_data):
    kwargs = dict(layers=(2, 3), widths=(8,), n_trainings=12, n_random=6, max_iter=20, seed=4)
    est = B.fast_random_estimator(**kwargs).fit(lti_data)
    fast = mm.NeuralMoment(tuner="fast", **kwargs).fit(lti_data)
    assert sorted(t["iterations"] for t in est.trials_) == sorted(t["iterations"] for t in fast.trials_)
    assert est.get_params()["tuner"] == "fast" and type(est).__name__ == "FastRandomMoment"
