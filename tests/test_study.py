import csv
import json

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.cli import main
from momentmatch.study import runner
from momentmatch.study.config import StudyConfig, load_config, load_preset, preset_names
from momentmatch.study.executor import run_dask, run_serial
from momentmatch.study.methods import build_estimator
from momentmatch.study.report import summarize
from momentmatch.study.runner import Task, plan, run_seed, run_task
from momentmatch.study.store import ResultStore

USER = "user_benchmark:lti"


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
    assert cfg.hash != load_preset("quick").hash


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


@pytest.mark.parametrize(
    "text, message",
    [
        ('runs = 2\nbenchmarks = ["s2"]\nrusn = 3\n[methods.m1]\n', r"unknown key\(s\) \['rusn'\]"),
        ('runs = "two"\nbenchmarks = ["s2"]\n[methods.m1]\n', "runs: expected an integer >= 1, got 'two'"),
        ('runs = 2\nbenchmarks = ["s2"]\n[methods.m1]\ndegre = 3\n', "methods.m1.degre: not a parameter of PolynomialMoment"),
        ('runs = 2\nbenchmarks = ["s2"]\n[methods.m1]\ndegree = 0\n', "methods.m1.degree: expected an integer >= 1"),
        ('runs = 2\nbenchmarks = ["s2"]\n[methods.m3]\nbudget = 5\nn_initial = 5\n', "methods.m3.n_initial: expected fewer than budget=5"),
        ('runs = 2\nbenchmarks = ["s2"]\n[methods.m3]\nactivation = "relu"\n', "methods.m3.activation: fixed to 'gelu'"),
        ('runs = 2\nbenchmarks = "s2"\n[methods.m1]\n', "benchmarks: expected a list of names"),
        ('benchmarks = ["s2"]\n[methods.m1]\n', r"missing key\(s\) \['runs'\]"),
        ('runs = 2\nbenchmarks = ["nomodule:x"]\n[methods.m1]\n', "cannot import module 'nomodule'"),
        ('runs = 2\nbenchmarks = ["user_benchmark:not_a_benchmark"]\n[methods.m1]\n', "is a int, expected a momentmatch.Benchmark"),
        ('runs = 2\nname = 3\nbenchmarks = ["s2"]\n[methods.m1]\n', "name: expected a string"),
        ("runs = [\n", "not valid TOML"),
    ],
)
def test_config_file_validation(tmp_path, text, message):
    path = tmp_path / "study.toml"
    path.write_text(text)
    with pytest.raises(mm.ValidationError, match=message):
        load_config(path)


def test_config_file_with_a_user_benchmark(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(f'runs = 2\nseed = 3\nbenchmarks = ["{USER}"]\n[methods.m1]\ndegree = 2\n')
    cfg = load_config(path)
    assert cfg.name == "mine" and cfg.benchmarks == (USER,) and cfg.methods == {"m1": {"degree": 2}}
    assert mm.benchmarks.get(USER).n_samples == 200


def test_run_seeds_are_deterministic_and_distinct():
    assert run_seed(0, "s2", 3) == run_seed(0, "s2", 3)
    seeds = {run_seed(s, b, r) for s in (0, 1) for b in ("s1", "s2") for r in range(20)}
    assert len(seeds) == 80
    tasks = plan(load_preset("quick").with_overrides(runs=2))
    assert len(tasks) == 3 * 4 * 2 and len({t.key for t in tasks}) == len(tasks)
    assert [t.method for t in tasks[:12]] == ["m3", "m3", "m4", "m4"] * 3  # the long tasks first


def test_build_estimator_passes_the_run_seed():
    assert build_estimator("m2", {}, seed=17).seed == 17
    assert build_estimator("m2", {"seed": 3}, seed=17).seed == 3
    assert build_estimator("m4", {}, seed=1).activation == "tanh"


def _task(method, params=None, run=0, bench="s2"):
    return Task(bench, method, run, run_seed(0, bench, run), params or {})


def test_run_task_is_reproducible_and_every_method_sees_the_same_data():
    m2 = _task("m2", {"n_folds": 5, "n_repeats": 1})
    first, second = run_task(m2), run_task(m2)
    assert first.result.status == "ok" and first.result.fit == second.result.fit
    np.testing.assert_array_equal(first.result.y_hat, second.result.y_hat)
    assert first.result.rom_attractive is False  # F2
    assert set(first.result.hyperparameters) == {"sigma", "gamma"}
    assert first.y_test.shape == (10_000, 1) and first.t_test[0] == 600.0
    assert first.result.seconds > 0 and first.result.cpu_seconds > 0 and first.result.worker
    m1 = run_task(_task("m1"))
    np.testing.assert_array_equal(m1.y_test, first.y_test)
    assert 0.9 < m1.result.fit <= 1.0
    assert run_task(_task("m1", run=1)).result.fit != m1.result.fit  # another run: other x0 and noise


def test_a_failing_method_is_a_row_with_its_message():
    result = run_task(_task("m1", {"degree": 60})).result
    assert result.status == "failed" and result.fit is None and "needs at least 1890" in result.error


def test_non_finite_prediction_is_never_stored(monkeypatch):
    class Broken(mm.PolynomialMoment):
        def _predict(self, q):
            return np.full((q.shape[0], 1), np.nan)

    monkeypatch.setattr(runner, "build_estimator", lambda name, params, seed: Broken())
    result = run_task(_task("m1")).result
    assert result.status == "failed" and result.fit is None
    assert "ValidationError: y_hat: expected finite values" in result.error


def test_a_failed_simulation_fails_the_task(monkeypatch):
    def explode(*args, **kwargs):
        raise mm.SimulationError("solver 'LSODA' failed at t=3 of 710: boom", 3.0)

    monkeypatch.setattr(runner, "simulate", explode)
    result = run_task(_task("m2")).result
    assert result.status == "failed" and result.error.startswith("simulation: SimulationError: solver 'LSODA' failed")


def test_dask_equals_serial():
    """Results do not depend on where or in which order the tasks run."""
    cfg = StudyConfig(name="t", runs=3, seed=2, benchmarks=(USER,), methods={"m1": {"degree": 3}, "m2": {"n_repeats": 1}})
    serial, dask = {}, {}
    run_serial(plan(cfg), lambda r: serial.__setitem__(r.task.key, r.result.fit))
    run_dask(plan(cfg), lambda r: dask.__setitem__(r.task.key, r.result.fit), workers=2)
    # Equal up to rounding: this process's BLAS uses every core, a worker's one thread.
    assert serial.keys() == dask.keys() and len(serial) == 6 and all(v is not None for v in serial.values())
    for key, fit in serial.items():
        assert dask[key] == pytest.approx(fit, rel=1e-9, abs=1e-12)


def _reproduce(out, *extra):
    return main(["reproduce", "--config", str(out.parent / "study.toml"), "--out", str(out), "--workers", "1", *extra])


@pytest.fixture
def study_file(tmp_path):
    (tmp_path / "study.toml").write_text(
        f'name = "small"\nruns = 3\nseed = 1\nbenchmarks = ["{USER}"]\n[methods.m1]\ndegree = 3\n[methods.m2]\nn_repeats = 1\n'
    )
    return tmp_path / "out"


def test_reproduce_stores_exports_and_reports(study_file, capsys):
    out = study_file
    assert _reproduce(out) == 0
    printed = capsys.readouterr().out
    assert "Fit index (17)" in printed and "M1" in printed and "6 tasks" in printed
    assert "[6/6] failed 0, elapsed" in printed  # not a terminal: plain progress lines
    with open(out / "fits.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["method"], r["run"]) for r in rows] == [("m1", "0"), ("m1", "1"), ("m1", "2"), ("m2", "0"), ("m2", "1"), ("m2", "2")]
    assert all(r["status"] == "done" and 0.9 < float(r["fit"]) <= 1.0 for r in rows)
    assert {r["seed"] for r in rows} == {str(run_seed(1, USER, k)) for k in range(3)}
    for name in ("index.html", "boxplots.png", "boxplots.svg", "time_histories.png", "time_histories.svg",
                 "fit_table.md", "fit_table.csv"):
        assert (out / "report" / name).stat().st_size > 0
    assert (out / "boxplots.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # The report's table matches the store.
    with ResultStore(out) as store:
        stored = store.rows()
        versions = json.loads(store.meta("versions"))
    assert versions["numpy"] == np.__version__
    fits = {m: np.median([r.fit for r in stored if r.method == m]) for m in ("m1", "m2")}
    with open(out / "report" / "fit_table.csv") as fh:
        table = {r["method"]: r for r in csv.DictReader(fh)}
    for m in ("m1", "m2"):
        assert float(table[m]["median"]) == pytest.approx(fits[m])
    best = max(fits, key=fits.get)
    assert table[best]["best"] == "true" and f"**{float(table[best]['median']):.4f}**" in (out / "report" / "fit_table.md").read_text()

    # status, export, report
    assert main(["status", str(out), "--json"]) == 0
    status = json.loads(capsys.readouterr().out.strip())
    assert {k: status[k] for k in ("planned", "done", "failed", "running")} == {"planned": 6, "done": 6, "failed": 0, "running": 0}
    assert main(["export", str(out), "--csv", str(out / "again.csv")]) == 0
    assert (out / "again.csv").read_text() == (out / "fits.csv").read_text()
    assert main(["report", str(out)]) == 0


def test_rerun_resumes_and_retries_failures(study_file, capsys):
    out = study_file
    assert _reproduce(out) == 0
    with ResultStore(out) as store:
        before = {(r.method, r.run): r.fit for r in store.rows()}
        store._db.execute("UPDATE runs SET status = 'failed', fit = NULL WHERE method = 'm1' AND run = 2")
    capsys.readouterr()
    assert _reproduce(out) == 0
    assert "6 tasks, 5 already done" in capsys.readouterr().out
    with ResultStore(out) as store:
        rows = store.rows()
    assert len(rows) == 6 and {(r.method, r.run): r.fit for r in rows} == before
    assert {r.attempts for r in rows if (r.method, r.run) == ("m1", 2)} == {2}


def test_another_config_is_refused_unless_new(study_file, capsys):
    out = study_file
    assert _reproduce(out) == 0
    capsys.readouterr()
    assert _reproduce(out, "--runs", "2") == 2
    assert "holds a study with another configuration" in capsys.readouterr().err
    assert _reproduce(out, "--runs", "2", "--new") == 0
    assert list(out.glob("study.sqlite.*.bak"))
    with ResultStore(out) as store:
        assert store.counts()["planned"] == 4


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["reproduce", "--methods", "m9", "--runs", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("momentmatch: error: methods: unknown method 'm9'") and "Traceback" not in err
    assert main(["status", str(tmp_path / "nothing")]) == 2
    assert "holds no study" in capsys.readouterr().err


def test_cli_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "s1-periodic" in out and "m4" in out and "quick" in out


def test_summary_counts():
    from momentmatch.study.store import Row

    rows = [Row("b", "m1", k, k, "done" if k < 2 else "failed", 0.5 + k / 10 if k < 2 else None,
                               k == 0, {}, 1.0, 1.0, "w", None if k < 2 else "boom", None, 1) for k in range(3)]
    (s,) = summarize(rows, ["b"], ["m1"])
    assert (s.median, s.minimum, s.maximum, s.done, s.failed, s.attractive) == (0.55, 0.5, 0.6, 2, 1, 1)
