"""A study table passes the fast tuner's totals, old names or new, to the estimator."""

import warnings

import pytest

from momentmatch.study.config import load_config
from momentmatch.methods import get_method

TABLE = 'runs = 1\nbenchmarks = ["s2"]\n[methods.m3]\ntuner = "fast"\nlayers = [2]\nwidths = [8]\n'


def test_budget_with_the_fast_tuner_passes_through_with_the_estimator_s_warning(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(TABLE + "budget = 12\n")
    with pytest.warns(DeprecationWarning, match="budget with tuner='fast' is deprecated.*use n_trainings=12"):
        cfg = load_config(path)
    assert cfg.methods["m3"] == {"tuner": "fast", "layers": [2], "widths": [8], "budget": 12}  # verbatim
    with pytest.warns(DeprecationWarning, match="use n_trainings=12"):
        params = get_method("m3").build(cfg.methods["m3"], seed=0)._validated()
    assert params["n_trainings"] == 12 and params["budget"] is None


def test_the_new_names_pass_through_without_a_warning(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(TABLE + "n_trainings = 12\nn_random = 6\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        cfg = load_config(path)
        params = get_method("m3").build(cfg.methods["m3"], seed=0)._validated()
    assert (params["n_trainings"], params["n_random"]) == (12, 6)
