"""SteadyStateWarning: fit on data that still hold a transient (docs/design.md, "The steady-state test")."""

import warnings

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.steady_state import steady_state
from momentmatch.study.runner import run_seed

FREQUENCY = 0.9
PENDULUM = mm.NonlinearSystem(lambda x, u: np.array([x[1], -np.sin(x[0]) - 0.4 * x[1] + u[0]]),
                              lambda x, u: np.array([x[0] + 0.2 * x[0] ** 3]), 2)


def _drive_s(w):
    return np.array([FREQUENCY * w[1], -FREQUENCY * w[0]])


def _drive_l(w):
    return w[:1]


DRIVE = mm.SignalGenerator(_drive_s, _drive_l, np.array([0.0, 0.5]))


def pendulum(window, noise_variance=1e-4, seed=0):
    return mm.collect_data(PENDULUM, DRIVE, window=window, n_samples=1500, noise_variance=noise_variance, rng=seed)


def _fit(data):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = mm.PolynomialMoment().fit(data)
    return est, [w for w in caught if issubclass(w.category, mm.SteadyStateWarning)]


@pytest.mark.parametrize("window, first", [((0.0, 21.0), 0.0), ((10.0, 31.0), 10.0)])
def test_a_window_that_starts_too_early_warns(window, first):
    est, caught = _fit(pendulum(window))
    assert len(caught) == 1 and caught[0].filename == __file__
    message = str(caught[0].message)
    assert message.startswith("PolynomialMoment.fit: the data still hold a transient: outputs at the same generator "
                              "state differ between passes of the orbit")
    assert f"the earliest such sample is at t={first:g}" in message and "start the data window later" in message
    assert est.steady_state_["verdict"] == "transient" and est.steady_state_["noise_ratio"] > 5


def test_a_window_at_steady_state_does_not_warn():
    for seed in range(3):
        est, caught = _fit(pendulum((60.0, 81.0), seed=seed))
        assert caught == [] and est.steady_state_["verdict"] == "steady"
        assert 0.8 < est.steady_state_["noise_ratio"] < 1.3  # the differences are the noise
    noise_free = steady_state(*_arrays(pendulum((60.0, 81.0), noise_variance=0.0)))
    assert noise_free.verdict == "steady" and noise_free.relative_size < 1e-4


def _arrays(data):
    return data.t, data.omega, data.z, data.experiment


def test_the_benchmarks_own_data_do_not_warn():
    """bench/steady_state.py runs all 51 Monte Carlo runs of the paper preset."""
    for run in range(3):
        data, _, _ = mm.benchmarks.get("s2").sample_run(run_seed(0, "s2", run))
        assert steady_state(*_arrays(data)).verdict == "steady"
        data, _, _ = mm.benchmarks.get("s1-periodic").sample_run(run_seed(0, "s1-periodic", run))
        est, caught = _fit(data)
        assert caught == [] and est.steady_state_["verdict"] == "unknown"  # less than one pass: cannot tell
        assert est.steady_state_["reason"].startswith("cannot tell whether the data are at steady state")


def test_a_second_experiment_through_the_same_states_makes_short_data_testable():
    short = pendulum((10.0, 14.0), noise_variance=0.0)  # less than one period of 7 s
    assert steady_state(*_arrays(short)).verdict == "unknown"
    settled = pendulum((70.0, 74.0), noise_variance=0.0)
    shifted = mm.Dataset(settled.t - 60.0, settled.omega, settled.z)  # same states, t from 10
    both = mm.Dataset.concatenate([short, shifted], generator=DRIVE)
    assert steady_state(*_arrays(both)).verdict == "transient"


def test_warnings_share_one_base_class():
    for category in (mm.SteadyStateWarning, mm.ExtrapolationWarning, mm.GridBoundaryWarning):
        assert issubclass(category, mm.MomentMatchWarning) and issubclass(category, UserWarning)


def test_fit_on_arrays_has_no_times_to_test():
    data = pendulum((0.0, 21.0))
    est, _ = _fit(data)
    assert "steady_state_" in vars(est)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mm.SteadyStateWarning)
        est.fit(data.omega, data.z[:, 0])
    assert "steady_state_" not in vars(est)


def test_momentmatch_fit_prints_the_warning_on_one_line_and_a_note_when_it_cannot_tell(tmp_path):
    import os
    import subprocess
    import sys

    (tmp_path / "drive.py").write_text(
        "import numpy as np\nimport momentmatch as mm\n"
        f"generator = mm.SignalGenerator(lambda w: np.array([{FREQUENCY} * w[1], -{FREQUENCY} * w[0]]), "
        "lambda w: w[:1], np.array([0.0, 0.5]))\n")
    pendulum((10.0, 31.0)).to_csv(tmp_path / "early.csv")
    pendulum((10.0, 14.0)).to_csv(tmp_path / "short.csv")
    env = os.environ | {"PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}

    def fit(name):
        return subprocess.run([sys.executable, "-m", "momentmatch.cli", "fit", str(tmp_path / f"{name}.csv"),
                               "--generator", "drive:generator", "--method", "m1", "--out", str(tmp_path / name)],
                              capture_output=True, text=True, env=env, timeout=120)

    early = fit("early")
    assert early.returncode == 0, early.stderr
    assert early.stderr.startswith("momentmatch: warning: PolynomialMoment.fit: the data still hold a transient")
    assert early.stderr.count("\n") == 1  # one line
    short = fit("short")
    assert short.returncode == 0 and short.stderr == ""
    assert short.stdout.count("momentmatch: note: cannot tell whether the data are at steady state") == 1
