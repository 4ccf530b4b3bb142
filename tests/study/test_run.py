"""run_study: a study driven from Python, interrupted and resumed, with no command line."""

import signal

import numpy as np
import pytest
from stops import reworded_stop

import momentmatch as mm
from momentmatch.interrupts import Terminated, terminate_as_interrupt
from momentmatch.study import StudyConfig, run_study
from momentmatch.study.store import ResultStore, StudyMismatchError

USER = "user_benchmark:lti"


def _config(runs=3):
    return StudyConfig(name="small", runs=runs, seed=1, benchmarks=(USER,), methods={"m1": {"degree": 3}})


def test_a_stop_reworded_in_a_simulation_stops_the_study_and_keeps_what_finished(tmp_path, monkeypatch):
    """SIGTERM in the second task's simulation, turned into a SimulationError there: the study stops as by Ctrl-C.

    Inside a caller's own block (the command line's), where run_study's is nested and does nothing.
    """
    sample_run, calls = mm.Benchmark.sample_run, []

    def stopped_in_the_second(self, seed):
        calls.append(seed)
        if len(calls) < 2:
            return sample_run(self, seed)
        try:
            reworded_stop(signal.SIGTERM)
        except TypeError as exc:
            raise mm.SimulationError(f"solver failed: {exc}", 0.0) from exc

    monkeypatch.setattr(mm.Benchmark, "sample_run", stopped_in_the_second)
    out = tmp_path / "study"
    with pytest.raises(Terminated):
        with terminate_as_interrupt():
            run_study(_config(), out, workers=1)
    with ResultStore.open_existing(out) as store:
        counts = store.counts()
    assert (counts["done"], counts["failed"], counts["running"], counts["pending"]) == (1, 0, 0, 2)
    assert (out / "fits.csv").is_file() and (out / "report" / "index.html").is_file()


def test_a_study_from_python_is_interrupted_and_resumed(tmp_path):
    out = tmp_path / "study"
    seen = []

    def stop_after_one(result):
        seen.append(result.record.key)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(_config(), out, workers=1, on_result=stop_after_one)
    with ResultStore.open_existing(out) as store:
        counts = store.counts()
        done = [r.key for r in store.rows() if r.status == "done"]
    assert (counts["done"], counts["running"], counts["pending"]) == (1, 0, 2)
    assert done == seen
    assert (out / "fits.csv").is_file() and (out / "report" / "index.html").is_file()

    plans, results = [], []
    result = run_study(_config(), out, workers=1, on_result=results.append, on_begin=plans.append)
    assert [(p.total, p.done) for p in plans] == [(3, 1)]
    assert len(results) == 2 and seen[0] not in {r.record.key for r in results}  # only what was left
    assert [r.status for r in result.records] == ["done"] * 3
    assert result.session.tasks == 2 and result.failed == []
    (row,) = result.summary
    fits = [r.fit for r in result.records]
    assert (row.benchmark, row.method, row.done) == (USER, "m1", 3)
    assert row.median == np.median(fits) and row.minimum == min(fits)
    assert result.report == out / "report" / "index.html" and result.report.is_file()
    assert result.store == out / "study.sqlite" and result.store.is_file()

    again = run_study(_config(), out, workers=1)  # nothing left to run
    assert again.session is None and [r.fit for r in again.records] == fits


def test_another_study_in_the_folder_needs_new(tmp_path):
    out = tmp_path / "study"
    run_study(_config(runs=1), out, workers=1)
    with pytest.raises(StudyMismatchError, match="new=True starts over") as info:
        run_study(_config(runs=2), out, workers=1)
    assert info.value.loc == ('out',)
    result = run_study(_config(runs=2), out, workers=1, new=True)
    assert len(result.records) == 2
    assert len(list(out.glob("study.sqlite.*.bak"))) == 1


def test_config_may_be_a_preset_name_or_a_toml_file(tmp_path):
    from momentmatch.study.run import resolve_config

    assert resolve_config("quick").name == "quick"
    path = tmp_path / "mine.toml"
    path.write_text(f'runs = 2\nbenchmarks = ["{USER}"]\n[methods.m1]\n')
    assert resolve_config(path).runs == 2 and resolve_config(str(path)).name == "mine"
    with pytest.raises(mm.ValidationError, match="config: expected a StudyConfig, a preset name") as info:
        resolve_config("no-such-preset")
    assert info.value.loc == ('config',)
    with pytest.raises(mm.ValidationError) as info:
        run_study(_config(), tmp_path / "x", workers=0)
    assert info.value.loc == ('workers',)


def test_a_missing_study_is_study_not_found(tmp_path):
    with pytest.raises(mm.StudyNotFound) as info:
        ResultStore.open_existing(tmp_path / "none")
    assert isinstance(info.value, mm.MomentMatchError) and info.value.folder == str(tmp_path / "none")
