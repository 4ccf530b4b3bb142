import csv
import json

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.cli import main
from momentmatch.study import runner
from momentmatch.study.config import StudyConfig, load_preset, preset_names
from momentmatch.study.methods import build_estimator
from momentmatch.study.report import summarize
from momentmatch.study.runner import Task, plan, run_local, run_seed, run_task


def test_presets():
    assert preset_names() == ["paper", "quick"]
    quick, paper = load_preset("quick"), load_preset("paper")
    assert quick.runs == 5 and paper.runs == 51
    assert quick.benchmarks == ("s1", "s1-periodic", "s2")
    assert set(quick.methods) == set(paper.methods) == {"m1", "m2", "m3", "m4"}
    assert paper.methods["m3"] == {} and quick.methods["m3"]["budget"] == 10


def test_overrides():
    cfg = load_preset("quick").with_overrides(runs=2, benchmarks=["s2"], methods=["m1"], seed=9)
    assert (cfg.runs, cfg.benchmarks, list(cfg.methods), cfg.seed) == (2, ("s2",), ["m1"], 9)
    assert cfg.methods["m1"] == {"degree": 5}  # the preset's parameters are kept


@pytest.mark.parametrize(
    "change, message",
    [
        ({"runs": 0}, "runs: expected an integer >= 1"),
        ({"benchmarks": ["s9"]}, "benchmark: unknown name 's9'"),
        ({"methods": ["m9"]}, "methods: unknown method 'm9'"),
        ({"seed": -1}, "seed: expected an integer >= 0"),
        ({"benchmarks": []}, "benchmarks: expected at least one"),
    ],
)
def test_override_validation(change, message):
    with pytest.raises(mm.ValidationError, match=message):
        load_preset("quick").with_overrides(**change)


def test_config_table_validation():
    base = {"runs": 1, "benchmarks": ["s2"], "methods": {"m1": {}}}
    with pytest.raises(mm.ValidationError, match=r"unknown key\(s\) \['rusn'\]"):
        StudyConfig.from_dict(base | {"rusn": 3})
    with pytest.raises(mm.ValidationError, match="methods.m1.degre: not a parameter of PolynomialMoment"):
        StudyConfig.from_dict(base | {"methods": {"m1": {"degre": 3}}})
    with pytest.raises(mm.ValidationError, match="benchmarks: expected a list of names"):
        StudyConfig.from_dict(base | {"benchmarks": "s2"})
    with pytest.raises(mm.ValidationError, match=r"missing key\(s\) \['runs'\]"):
        StudyConfig.from_dict({k: v for k, v in base.items() if k != "runs"})
    with pytest.raises(mm.ValidationError, match="preset: unknown preset 'fast'"):
        load_preset("fast")


def test_run_seeds_are_deterministic_and_distinct():
    assert run_seed(0, "s2", 3) == run_seed(0, "s2", 3)
    seeds = {run_seed(s, b, r) for s in (0, 1) for b in ("s1", "s2") for r in range(20)}
    assert len(seeds) == 80
    tasks = plan(load_preset("quick").with_overrides(runs=2))
    assert [(t.benchmark, t.run) for t in tasks][:3] == [("s1", 0), ("s1", 1), ("s1-periodic", 0)]


def test_build_estimator_passes_the_run_seed():
    assert build_estimator("m2", {}, seed=17).seed == 17
    assert build_estimator("m2", {"seed": 3}, seed=17).seed == 3


def _task(methods, run=0, seed=None):
    return Task("s2", run, run_seed(0, "s2", run) if seed is None else seed, methods)


def test_run_task_is_reproducible_and_scores_every_method():
    task = _task({"m1": {"degree": 5}, "m2": {"n_folds": 5, "n_repeats": 1}})
    first, second = run_task(task), run_task(task)
    for a, b in zip(first.methods, second.methods):
        assert a.status == b.status == "ok"
        assert a.fit == b.fit and np.array_equal(a.y_hat, b.y_hat)
        assert a.rom_attractive is False  # F2
    m1, m2 = first.methods
    assert m1.fit > 0.9 and m2.fit > 0.9
    assert set(json.loads(m2.row()["hyperparameters"])) == {"sigma", "gamma"}
    assert first.y_test.shape == (10_000, 1) and first.t_test[0] == 600.0
    other = run_task(_task({"m1": {}}, run=1))
    assert other.methods[0].fit != m1.fit  # another run: other x0 and noise


def test_a_failing_method_is_a_row_with_its_message():
    result = run_task(_task({"m1": {"degree": 60}, "m2": {"n_folds": 5, "n_repeats": 1}}))
    failed, ok = result.methods
    assert failed.status == "failed" and failed.fit is None
    assert "needs at least 1890" in failed.error
    assert failed.row()["fit"] == ""
    assert ok.status == "ok"


def test_non_finite_prediction_is_never_stored(monkeypatch):
    class Broken(mm.PolynomialMoment):
        def _predict(self, q):
            return np.full((q.shape[0], 1), np.nan)

    monkeypatch.setattr(runner, "build_estimator", lambda name, params, seed: Broken())
    (row,) = run_task(_task({"m1": {}})).methods
    assert row.status == "failed" and row.fit is None
    assert "ValidationError: y_hat: expected finite values" in row.error


def test_a_failed_simulation_fails_every_method(monkeypatch):
    def explode(*args, **kwargs):
        raise mm.SimulationError("solver 'LSODA' failed at t=3 of 710: boom", 3.0)

    monkeypatch.setattr(runner, "simulate", explode)
    result = run_task(_task({"m1": {}, "m2": {}}))
    assert [m.status for m in result.methods] == ["failed", "failed"]
    assert all(m.error.startswith("simulation: SimulationError: solver 'LSODA' failed at t=3") for m in result.methods)


def test_parallel_equals_serial():
    tasks = plan(load_preset("quick").with_overrides(runs=2, benchmarks=["s2"], methods=["m1"]))
    serial = run_local(tasks, workers=1)
    parallel = run_local(tasks, workers=2)
    assert [m.fit for r in serial for m in r.methods] == [m.fit for r in parallel for m in r.methods]


def test_reproduce_cli_writes_table_csv_and_figures(tmp_path, capsys):
    out = tmp_path / "study"
    code = main(["reproduce", "--runs", "2", "--benchmarks", "s2", "--methods", "m1", "--seed", "4",
                 "--workers", "1", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "Fit index (17)" in printed and "s2" in printed and "M1" in printed
    with open(out / "fits.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["benchmark"], r["method"], r["run"]) for r in rows] == [("s2", "m1", "0"), ("s2", "m1", "1")]
    assert all(r["status"] == "ok" and 0.9 < float(r["fit"]) <= 1.0 for r in rows)
    assert {r["seed"] for r in rows} == {str(run_seed(4, "s2", 0)), str(run_seed(4, "s2", 1))}
    assert all(r["rom_attractive"] == "false" for r in rows)
    for name in ("boxplots.png", "time_histories.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = summarize(
        [runner.MethodResult("s2", "m1", int(r["run"]), int(r["seed"]), r["status"], fit=float(r["fit"])) for r in rows],
        ["s2"], ["m1"],
    )[0]
    assert summary.median == pytest.approx(np.median([float(r["fit"]) for r in rows]))


def test_cli_errors_are_one_line(capsys):
    assert main(["reproduce", "--methods", "m9", "--runs", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("momentmatch: error: methods: unknown method 'm9'") and "Traceback" not in err


def test_cli_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "s1-periodic" in out and "m2" in out and "quick" in out
