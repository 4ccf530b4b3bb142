"""SteadyStateWarning: fit on data that still hold a transient (docs/design.md, "The steady-state test")."""

import dataclasses
import warnings

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.steady_state import steady_state
from momentmatch.study.runner import Task, run_seed, run_task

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
        assert [w.category for w in caught] == [mm.SteadyStateUnknownWarning]  # less than one pass: cannot tell
        assert est.steady_state_["verdict"] == "unknown"
        assert est.steady_state_["reason"].startswith("cannot tell whether the data are at steady state")
    # The paper's windows are known to be steady: a study does not record that it cannot tell.
    assert mm.benchmarks.get("s1-periodic").steady_data
    record = run_task(Task("s1-periodic", "m1", 0, run_seed(0, "s1-periodic", 0))).record
    assert record.status == "done" and "cannot tell" not in record.warnings


def test_a_second_experiment_through_the_same_states_makes_short_data_testable():
    short = pendulum((10.0, 14.0), noise_variance=0.0)  # less than one period of 7 s
    assert steady_state(*_arrays(short)).verdict == "unknown"
    settled = pendulum((70.0, 74.0), noise_variance=0.0)
    shifted = mm.Dataset(settled.t - 60.0, settled.omega, settled.z)  # same states, t from 10
    both = mm.Dataset.concatenate([short, shifted], generator=DRIVE)
    check = steady_state(*_arrays(both))
    assert check.verdict == "transient"
    assert [e.verdict for e in check.experiments] == ["transient", "transient"]  # a pair counts in both


# A lab Duffing oscillator driven at 0.7 rad/s (period 8.98 s), amplitude 1 and 1.5.
DUFFING = mm.NonlinearSystem(lambda x, u: np.array([x[1], -0.3 * x[1] - x[0] - x[0] ** 3 + u[0]]),
                             lambda x, u: x[:1], 2)
PERIOD = 2.0 * np.pi / 0.7


def _tone_s(w):
    return np.array([0.7 * w[1], -0.7 * w[0]])


def tone(amplitude):
    return mm.SignalGenerator(_tone_s, _drive_l, np.array([amplitude, 0.0]))


def _warned(data):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = mm.PolynomialMoment().fit(data)
    return est, [w for w in caught if issubclass(w.category, mm.SteadyStateWarning)]


def test_a_transient_second_experiment_is_not_called_steady():
    """Silent wrong answer 1: a steady experiment and a short one from t = 0 at another amplitude."""
    steady = mm.collect_data(DUFFING, tone(1.0), (60.0, 60.0 + 3 * PERIOD), 900, noise_variance=1e-6, rng=0)
    early = mm.collect_data(DUFFING, tone(1.5), (0.0, 0.9 * PERIOD), 300, noise_variance=1e-6, rng=1)
    est, caught = _warned(mm.Dataset.concatenate([steady, early]))
    verdict = est.steady_state_
    assert verdict["verdict"] == "unknown"
    assert [(e["experiment"], e["verdict"]) for e in verdict["experiments"]] == [(0, "steady"), (1, "unknown")]
    assert [w.category for w in caught] == [mm.SteadyStateUnknownWarning]
    message = str(caught[0].message)
    assert message.startswith(f"PolynomialMoment.fit: cannot tell whether experiment 1 (t from 0.0 to "
                              f"{float(early.t[-1])!r}) is at steady state: fewer than 20 of its samples lie on a "
                              "generator state that another pass visits too")
    assert message.endswith(f"; experiment 0 (t from 60.0 to {float(steady.t[-1])!r}) is at steady state")


def test_a_short_window_warns_in_python_too():
    """Silent wrong answer 2: one experiment on [0, 8] s, shorter than a period, from x0 = (2, 0)."""
    est, caught = _warned(mm.collect_data(DUFFING, tone(1.0), (0.0, 8.0), 400, x0=[2.0, 0.0]))
    assert est.steady_state_["verdict"] == "unknown"
    assert [w.category for w in caught] == [mm.SteadyStateUnknownWarning]
    assert str(caught[0].message).startswith("PolynomialMoment.fit: cannot tell whether the data are at steady "
                                             "state")
    assert caught[0].filename == __file__
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", mm.SteadyStateUnknownWarning)  # what a user with known-steady data does
        mm.PolynomialMoment().fit(mm.collect_data(DUFFING, tone(1.0), (60.0, 68.0), 400))


def test_experiments_on_the_same_clock_are_compared_with_each_other():
    """Two clocks have no common order: a pair across experiments counts whatever their times say."""
    settled_x0 = mm.simulate(DUFFING, tone(1.0), [10 * PERIOD]).x[-1]  # on the orbit, where w is back at w(0)
    t = np.linspace(0.0, 0.8 * PERIOD, 400)  # both recorded on [0, 7.2] s: each alone cannot tell

    def run(x0, noise=0.0):
        return mm.Dataset.from_trajectory(mm.simulate(DUFFING, tone(1.0), t, x0=x0), noise, rng=0)

    check = steady_state(*_arrays(mm.Dataset.concatenate([run(settled_x0), run([3.0, 0.0])])))
    assert [e.verdict for e in check.experiments] == ["transient", "transient"]
    calm = steady_state(*_arrays(mm.Dataset.concatenate([run(settled_x0, 1e-6), run(settled_x0, 1e-6)])))
    assert [e.verdict for e in calm.experiments] == ["steady", "steady"] and calm.pairs >= 300


def test_a_log_rounded_to_a_step_is_not_a_transient():
    """Most second differences of a dense rounded log are 0: its noise is the rounding's, q / sqrt(12)."""
    data = mm.collect_data(DUFFING, tone(1.0), (60.0, 60.0 + 3 * PERIOD), 6000)
    rounded = mm.Dataset(data.t, data.omega, np.round(0.2 * data.z, 2))  # a 0.01 step on an output of spread 0.14
    check = steady_state(*_arrays(rounded))
    assert check.verdict == "steady" and check.noise_ratio < 2.0


def test_s2_from_25_s_is_a_transient():
    """The miss of bench/data_choices.py: S2's window [25, 75] s, run 3, Fit 0.87 (docs/design.md)."""
    s2 = mm.benchmarks.get("s2")
    early = dataclasses.replace(s2, data_window=(25.0, 75.0), test_times=np.array([80.0]))
    check = steady_state(*_arrays(early.sample_run(3).data))
    assert check.verdict == "transient" and check.p_value < 1e-20 and check.first_time < 30.0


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


def test_momentmatch_fit_prints_each_warning_on_one_line(tmp_path):
    import os
    import subprocess
    import sys

    (tmp_path / "drive.py").write_text(
        "import numpy as np\nimport momentmatch as mm\n"
        f"generator = mm.SignalGenerator(lambda w: np.array([{FREQUENCY} * w[1], -{FREQUENCY} * w[0]]), "
        "lambda w: w[:1], np.array([0.0, 0.5]))\n")
    pendulum((10.0, 31.0)).to_csv(tmp_path / "early.csv")
    pendulum((60.0, 81.0)).to_csv(tmp_path / "exp1.csv")
    pendulum((10.0, 14.0)).to_csv(tmp_path / "exp2.csv")
    env = os.environ | {"PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}

    def fit(*names):
        return subprocess.run([sys.executable, "-m", "momentmatch.cli", "fit",
                               *[str(tmp_path / f"{name}.csv") for name in names],
                               "--generator", "drive:generator", "--method", "m1", "--out", str(tmp_path / names[0])],
                              capture_output=True, text=True, env=env, timeout=120)

    early = fit("early")
    assert early.returncode == 0, early.stderr
    assert early.stderr.startswith("momentmatch: warning: PolynomialMoment.fit: the data still hold a transient")
    assert early.stderr.count("\n") == 1  # one line
    two = fit("exp1", "exp2")  # the second file shares the first's states: testable, and transient
    assert two.returncode == 0, two.stderr
    assert two.stderr.startswith("momentmatch: warning: PolynomialMoment.fit: the data still hold a transient in "
                                 "experiment 0 (t from 60.0 to 81.0), experiment 1 (t from 10.0 to 14.0)")
    assert two.stderr.count("\n") == 1
    report = (tmp_path / "exp1" / "fit_report.html").read_text()
    assert "steady state per experiment:" in report and "experiment 1 (t from 10.0 to 14.0): transient" in report


def test_a_quasi_periodic_steady_state_is_unknown_not_a_transient():
    """Two incommensurate tones: the passes run beside each other, a third of a step apart, never through one state.

    On main the output's change across that gap read as a transient (16 times the noise,
    noise-free; 5.5 times at noise variance 1e-4). Under the benchmark's own noise the
    gap is hidden, and the test may judge.
    """
    bench = mm.benchmarks.get("duffing-two-tone")
    for window, variance in (((66.7, 266.7), 1e-4), ((1000.0, 1200.0), 0.0)):
        data = mm.collect_data(bench.system, bench.generator, window, 3000, variance, rng=0)
        verdict = steady_state(data.t, data.omega, data.z, data.experiment)
        assert verdict.verdict == "unknown" and "the passes of a quasi-periodic one never meet" in verdict.reason
    data = bench.sample_run(0).data
    assert steady_state(data.t, data.omega, data.z, data.experiment).verdict == "steady"
