import signal

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.study.config import load_preset
from momentmatch.methods import METHODS, Method
from momentmatch.interrupts import Terminated, terminate_as_interrupt
from momentmatch.study.runner import Task, plan, run_seed, run_task
from stops import reworded_stop


def test_run_seeds_are_deterministic_and_distinct():
    assert run_seed(0, "s2", 3) == run_seed(0, "s2", 3)
    seeds = {run_seed(s, b, r) for s in (0, 1) for b in ("s1", "s2") for r in range(20)}
    assert len(seeds) == 80
    tasks = plan(load_preset("quick").with_overrides(runs=2))
    assert len(tasks) == 3 * 4 * 2 and len({t.key for t in tasks}) == len(tasks)
    assert [t.method for t in tasks[:12]] == ["m3", "m3", "m4", "m4"] * 3  # the long tasks first


def _task(method, params=None, run=0, bench="s2"):
    return Task(bench, method, run, run_seed(0, bench, run), params or {})


def test_run_task_is_reproducible_and_every_method_sees_the_same_data():
    m2 = _task("m2", {"n_folds": 5, "n_repeats": 1})
    first, second = run_task(m2), run_task(m2)
    assert first.record.status == "done" and first.record.fit == second.record.fit
    np.testing.assert_array_equal(first.y_hat, second.y_hat)
    assert first.record.rom_attractive is False  # F2
    assert set(first.record.hyperparameters) == {"sigma", "gamma"}
    assert first.y_test.shape == (10_000, 1) and first.t_test[0] == 600.0
    assert first.record.wall_seconds > 0 and first.record.cpu_seconds > 0 and first.record.worker
    m1 = run_task(_task("m1"))
    np.testing.assert_array_equal(m1.y_test, first.y_test)
    assert 0.9 < m1.record.fit <= 1.0
    assert run_task(_task("m1", run=1)).record.fit != m1.record.fit  # another run: other x0 and noise


def test_the_record_holds_the_degree_m1_chose_not_the_one_asked_for():
    """The moment x1 + 0.2 x2^2 of the user's LTI benchmark is quadratic on its orbit: BIC stops below 5."""
    task = Task("user_benchmark:lti", "m1", 0, run_seed(0, "user_benchmark:lti", 0), {"degree": 5})
    record = run_task(task).record
    data, _, _ = mm.benchmarks.get(task.benchmark).sample_run(task.seed)
    chosen = mm.PolynomialMoment(degree=5).fit(data)
    assert record.hyperparameters == chosen.best_params_
    assert record.hyperparameters["degree"] == chosen.degree_ < 5


@pytest.mark.parametrize("bench, share", [("s1", 1.0), ("s2", 0.0)])
def test_the_record_keeps_the_share_of_test_states_outside_the_data(bench, share):
    """S1 as printed is tested on an arc the data never visit (F1); S2's orbit is covered."""
    record = run_task(_task("m1", bench=bench)).record
    assert record.status == "done" and record.outside_share == share
    assert ("ExtrapolationWarning" in record.warnings or "extrapolated" in record.warnings) == (share == 1.0)


def test_a_failing_method_is_a_row_with_its_message():
    record = run_task(_task("m1", {"degree": 60, "selection": None})).record
    assert record.status == "failed" and record.fit is None and "needs at least 1890" in record.error
    assert record.tuner == ""  # M1 has none


def test_the_record_names_the_neural_tuner_even_when_the_fit_fails():
    record = run_task(_task("m3", {"search": {"kind": "fast", "n_trainings": 5, "n_random": 2}, "max_iter": 0})).record
    assert record.status == "failed" and "max_iter: expected an integer >= 1" in record.error
    assert record.tuner == "fast"


def test_non_finite_prediction_is_never_stored(monkeypatch):
    class Broken(mm.PolynomialMoment):
        def _predict(self, q):
            return np.full((q.shape[0], 1), np.nan)

        def _predict_std(self, q):
            return self._predict(q), np.ones((q.shape[0], 1))

    monkeypatch.setitem(METHODS, "m1", Method("m1", "M1", "always NaN", Broken))
    record = run_task(_task("m1")).record
    assert record.status == "failed" and record.fit is None
    assert "ValidationError: y_hat: expected finite values" in record.error


def test_a_stop_during_a_fit_is_never_recorded_as_the_methods_failure(monkeypatch):
    """A SIGTERM that numpy rewords as a TypeError still stops the study; no failed record is made."""
    class Stopped(mm.PolynomialMoment):
        def fit(self, data):
            reworded_stop(signal.SIGTERM)

    monkeypatch.setitem(METHODS, "m1", Method("m1", "M1", "stopped mid-fit", Stopped))
    with pytest.raises(Terminated):
        with terminate_as_interrupt():
            run_task(_task("m1"))


def test_a_failed_simulation_fails_the_task(monkeypatch):
    def explode(self, seed):
        raise mm.SimulationError("solver 'LSODA' failed at t=3 of 710: boom", 3.0)

    monkeypatch.setattr(mm.Benchmark, "sample_run", explode)
    record = run_task(_task("m2")).record
    assert record.status == "failed" and record.error.startswith("simulation: SimulationError: solver 'LSODA' failed")


def test_the_record_keeps_the_observed_coverage_of_the_bands():
    result = run_task(_task("m1"))
    record, y_hat = result.record, result.y_hat
    mean, std = mm.PolynomialMoment().fit(mm.benchmarks.get("s2").sample_run(result.task.seed).data).predict(
        mm.benchmarks.get("s2").sample_run(result.task.seed).test.omega, return_std=True)
    np.testing.assert_array_equal(mean, y_hat)  # the Fit is the band's mean, bit for bit
    error = np.abs(result.y_test - y_hat)
    assert record.band_coverage == np.mean(error <= 1.96 * std)
    levels = [record.band_reliability[k] for k in sorted(record.band_reliability, key=float)]
    assert list(map(float, sorted(record.band_reliability, key=float))) == [0.5, 0.68, 0.8, 0.9, 0.95, 0.99]
    assert levels == sorted(levels) and record.band_reliability["0.95"] == pytest.approx(record.band_coverage, abs=1e-3)
    assert record.std_per_error == np.median(std / error)


def test_a_std_that_is_not_finite_records_no_band_and_says_so(monkeypatch):
    class NoBand(mm.PolynomialMoment):
        def _predict_std(self, q):
            mean, std = super()._predict_std(q)
            return mean, np.full_like(std, np.nan)

    monkeypatch.setitem(METHODS, "m1", Method("m1", "M1", "NaN std", NoBand))
    record = run_task(_task("m1")).record
    assert record.status == "done" and record.band_coverage is None and record.std_per_error is None
    assert "std is not finite" in record.warnings


def test_a_network_without_spread_records_no_band_and_still_its_fit():
    params = {"max_iter": 20, "search": {"kind": "fixed", "L": 2, "n1": 8, "rho": 1.0, "lam": 1e-6,
                                          "learning_rate": 1e-3}}
    record = run_task(_task("m3", params)).record
    assert record.status == "done" and record.fit is not None
    assert record.band_coverage is None and record.band_reliability == {} and record.std_per_error is None
