"""Progress of long fits: verbose=1 prints, a listener (the CLI's bar) gets every step, verbose=0 is silent."""

import numpy as np
import pytest

import momentmatch as mm
from momentmatch import progress


def _neural(**params):
    return mm.NeuralMoment(layers=(2,), widths=(8,), max_iter=20, n_threads=1, **params)


def test_neural_verbose_prints_trainings_and_the_best_mse(lti_data, capsys):
    _neural(tuner="glisr", budget=3, n_initial=2, verbose=1).fit(lti_data)
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("NeuralMoment: 3/3 trainings, best validation MSE ")
    _neural(tuner="glisr", budget=3, n_initial=2).fit(lti_data)
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("params, total", [({"tuner": "glisr", "budget": 3, "n_initial": 2}, 3),
                                           ({"tuner": "fast", "n_trainings": 4, "n_random": 3}, 4)])
def test_a_listener_gets_every_step_whatever_verbose(lti_data, params, total):
    steps = []
    with progress.listening(steps.append):
        est = _neural(**params).fit(lti_data)
    assert steps[-1].done == steps[-1].total == total and steps[-1].what == "trainings"
    assert [s.done for s in steps] == sorted(s.done for s in steps)
    assert steps[-1].best == pytest.approx(min(t["val_mse"] for t in est.trials_))


def test_verbose_is_checked():
    with pytest.raises(mm.ValidationError, match="verbose: expected an integer >= 0"):
        mm.NeuralMoment(verbose=True).check_params()


def test_the_reporter_prints_at_most_once_a_second_but_always_the_last(capsys, monkeypatch):
    clock = iter(np.arange(0.0, 10.0, 0.25))
    monkeypatch.setattr(progress.time, "monotonic", lambda: next(clock))
    reporter = progress.Reporter("X", "folds", 8, verbose=1)
    for _ in range(8):
        reporter.add(1, [0.5])
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "X: 1/8 folds, best validation MSE 0.5" and lines[-1] == "X: 8/8 folds, best validation MSE 0.5"
    assert len(lines) == 3  # t = 0, 1.0 (the fifth step), and the end


def test_momentmatch_fit_shows_the_trainings_and_the_best_mse(tmp_path, lti_data, capsys, monkeypatch):
    from momentmatch.cli import main

    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "lti_gen.py").write_text("from closed_forms import make_lti\ngenerator = make_lti().generator\n")
    lti_data.to_csv(tmp_path / "data.csv")
    (tmp_path / "m3.toml").write_text("[methods.m3]\nlayers = [2]\nwidths = [8]\nbudget = 3\nn_initial = 2\n"
                                      "max_iter = 20\n")
    assert main(["fit", str(tmp_path / "data.csv"), "--generator", "lti_gen:generator", "--method", "m3",
                 "--config", str(tmp_path / "m3.toml"), "--out", str(tmp_path / "m3")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith("NeuralMoment trainings: 3/3, best validation MSE ")  # not a terminal: plain lines
