"""A study resumed on another machine from its committed fits.csv (``import_records``)."""

import csv
import json
import shutil

import pytest

import momentmatch as mm
from momentmatch.cli import main
from momentmatch.study import StudyConfig, run_study
from momentmatch.study.records import COLUMNS, read_fits_csv
from momentmatch.study.report import file_sha256
from momentmatch.study.run import resolve_config
from momentmatch.study.store import ResultStore

USER = "user_benchmark:lti"


def _config(runs=3):
    return StudyConfig(name="small", runs=runs, seed=1, benchmarks=(USER,),
                       methods={"m1": {"degree": 3}, "m1-printed": {"degree": 3}})


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished study, and a copy of its fits.csv with its study.json as a repository would hold them."""
    out = tmp_path_factory.mktemp("elsewhere") / "study"
    result = run_study(_config(), out, workers=1)
    committed = tmp_path_factory.mktemp("committed")
    for name in ("fits.csv", "fits.study.json"):
        shutil.copy(out / name, committed / name)
    return result, committed / "fits.csv"


def _copy(fits, folder):
    """A copy of the committed fits.csv and its provenance in ``folder``; returns the CSV's path."""
    folder.mkdir()
    for name in ("fits.csv", "fits.study.json"):
        shutil.copy(fits.with_name(name), folder / name)
    return folder / "fits.csv"


def _rewrite(path, change, reseal=True):
    """fits.csv with ``change(rows)`` applied to its rows (dicts), written back; ``reseal``: its provenance follows."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    rows = change(rows)
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    if reseal:  # as if the study had written these records: the checks past the file's seal are what is tested
        provenance = path.with_name("fits.study.json")
        written = json.loads(provenance.read_text())
        provenance.write_text(json.dumps({**written, "fits_sha256": file_sha256(path)}))


def test_the_provenance_names_the_study_the_file_the_machines_and_the_versions(finished):
    result, fits = finished
    provenance = json.loads(fits.with_name("fits.study.json").read_text())
    assert provenance["config_hash"] == _config().hash and provenance["config"]["name"] == "small"
    assert provenance["fits_sha256"] == file_sha256(fits)
    (machine,) = provenance["machines"]
    assert machine["cores"] >= 1 and machine["cpu"] and {"numpy", "scipy", "jax", "momentmatch"} <= set(machine["versions"])


def test_fits_csv_reads_back_as_the_records_bit_for_bit(finished):
    result, fits = finished
    assert [r for _, r in read_fits_csv(fits)] == result.records
    assert [line for line, _ in read_fits_csv(fits)] == list(range(2, 2 + len(result.records)))


def test_imported_records_are_finished_tasks_and_only_the_rest_runs(finished, tmp_path, monkeypatch):
    result, fits = finished
    partial = _copy(fits, tmp_path / "committed")
    _rewrite(partial, lambda rows: [r for r in rows if not (r["method"] == "m1" and r["run"] == "2")])
    plans, ran = [], []
    resumed = run_study(_config(), tmp_path / "here", workers=1, import_records=partial,
                        on_begin=plans.append, on_result=lambda r: ran.append(r.record.key))
    assert [(p.total, p.done, p.imported) for p in plans] == [(6, 5, 5)]
    assert ran == [(USER, "m1", 2)]
    original = {r.key: r for r in result.records}
    for record in resumed.records:
        if record.key == (USER, "m1", 2):  # run again here, from its seed: the same Fit
            assert record.fit == original[record.key].fit and record.status == "done"
        else:
            assert record == original[record.key]  # every field, the Fit bit for bit


def test_a_task_done_here_keeps_its_own_record(finished, tmp_path):
    result, fits = finished
    out = tmp_path / "here"
    run_study(_config(), out, workers=1)
    changed = _copy(fits, tmp_path / "committed")
    _rewrite(changed, lambda rows: [dict(r, fit="0.5") for r in rows])
    with ResultStore(out) as store:
        assert store.import_records(read_fits_csv(changed), "x") == (0, 6)
        assert [r.fit for r in store.rows()] == [r.fit for r in result.records]


def _last(change):
    """``change`` applied to the last row only: the rows before it are good, and must not be taken either."""
    return lambda rows: rows[:-1] + [change(rows[-1])]


@pytest.mark.parametrize(
    "change, message",
    [
        (_last(lambda r: dict(r, seed="12345")), r"line 7: user_benchmark:lti m1-printed run 2 has seed 12345"),
        (_last(lambda r: dict(r, run="7")), "line 7: user_benchmark:lti m1-printed run 7 is not a task of this study"),
        (_last(lambda r: dict(r, fit="")), "line 7: user_benchmark:lti m1-printed run 2 is done but has no Fit"),
        (_last(lambda r: dict(r, fit="1.5")), r"line 7: .* has Fit 1.5; expected at most 1"),
        (_last(lambda r: dict(r, status="failed")), r"line 7: .* failed but has a Fit"),
        (_last(lambda r: dict(r, attempts="-1")), "line 7: .* has -1 attempts"),
        (lambda rows: rows + [rows[0]], r"line 8: user_benchmark:lti m1 run 0 is there twice, on lines 2 and 8"),
        (_last(lambda r: dict(r, fit="nan")), "line 7, column fit: expected a finite number, got 'nan'"),
        (_last(lambda r: dict(r, rom_attractive="yes")), "line 7, column rom_attractive: expected true or false"),
        (_last(lambda r: dict(r, status="finished")), "line 7, column status: expected one of planned"),
        # A quoted cell across lines: the next record's line is the one it starts on.
        (lambda rows: [dict(rows[0], error="two\nlines")] + rows[1:-1] + [dict(rows[-1], seed="1")],
         "line 8: user_benchmark:lti m1-printed run 2 has seed 1"),
    ],
)
def test_a_record_that_cannot_be_this_studys_is_refused_and_nothing_is_taken(finished, tmp_path, change, message):
    _, fits = finished
    bad = _copy(fits, tmp_path / "bad")
    _rewrite(bad, change)
    out = tmp_path / "here"
    with pytest.raises(mm.ValidationError, match=message) as info:
        run_study(_config(), out, workers=1, import_records=bad)
    assert info.value.loc == ('records',)
    assert not out.exists()  # nothing taken, and no new study folder left behind


def test_failed_and_planned_records_import_as_what_they_are(finished, tmp_path):
    _, fits = finished
    mixed = _copy(fits, tmp_path / "mixed")
    _rewrite(mixed, lambda rows: [dict(rows[0], status="failed", fit="", error="RuntimeError: x")]
             + [dict(rows[1], status="planned")] + rows[2:])
    with ResultStore(tmp_path / "here") as store:
        store.begin_study(_config().to_dict(), _config().hash,
                          [(r.benchmark, r.method, r.run, r.seed) for r in finished[0].records])
        assert store.import_records(read_fits_csv(mixed), "x") == (5, 0)
        counts = store.counts()
        assert (counts["done"], counts["failed"], counts["pending"]) == (4, 1, 1)
        assert store.rows()[0].error == "RuntimeError: x"


def test_records_of_another_study_another_file_or_without_their_provenance_are_refused(finished, tmp_path):
    _, fits = finished
    with pytest.raises(mm.ValidationError, match=r"import_records: .* holds records of another study") as info:
        run_study(_config(runs=4), tmp_path / "a", workers=1, import_records=fits)
    assert info.value.loc == ('import_records',)
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(fits, alone / "fits.csv")
    with pytest.raises(mm.ValidationError, match=r"import_records: expected .*fits.study.json beside"):
        run_study(_config(), tmp_path / "b", workers=1, import_records=alone / "fits.csv")
    edited = _copy(fits, tmp_path / "edited")
    _rewrite(edited, lambda rows: rows[1:], reseal=False)
    with pytest.raises(mm.ValidationError, match="is not the file .* was written with"):
        run_study(_config(), tmp_path / "c", workers=1, import_records=edited)
    header = _copy(fits, tmp_path / "header")
    header.write_text("benchmark,method,run\n")
    _rewrite_seal(header)
    with pytest.raises(mm.ValidationError, match="is not a fits.csv of this version: .* missing seed"):
        run_study(_config(), tmp_path / "d", workers=1, import_records=header)


def _rewrite_seal(path):
    provenance = path.with_name("fits.study.json")
    provenance.write_text(json.dumps({**json.loads(provenance.read_text()), "fits_sha256": file_sha256(path)}))


def test_export_never_replaces_a_file_it_did_not_write(finished, tmp_path, capsys):
    result, _ = finished
    (tmp_path / "mine.study.json").write_text("my notes")
    out = tmp_path / "here"
    run_study(_config(), out, workers=1)
    assert main(["export", str(out), "--csv", str(tmp_path / "mine.csv")]) == 2
    assert "mine.study.json exists and is not a study's provenance" in capsys.readouterr().err
    assert (tmp_path / "mine.study.json").read_text() == "my notes" and not (tmp_path / "mine.csv").exists()


def test_the_command_line_imports_and_says_so(finished, tmp_path, capsys):
    _, fits = finished
    config = tmp_path / "small.toml"
    config.write_text(f'name = "small"\nruns = 3\nseed = 1\nbenchmarks = ["{USER}"]\n\n[methods.m1]\ndegree = 3\n\n'
                      '[methods.m1-printed]\ndegree = 3\n')
    assert resolve_config(config).hash == _config().hash
    args = ["reproduce", "--config", str(config), "--out", str(tmp_path / "o"), "--workers", "1", "--import-records"]
    assert main([*args, str(fits)]) == 0
    assert "--import-records: took 6 record(s)" in capsys.readouterr().out
    # What a long study commits as it goes: export from the store, then import elsewhere.
    (tmp_path / "commit").mkdir()
    assert main(["export", str(tmp_path / "o"), "--csv", str(tmp_path / "commit" / "fits.csv")]) == 0
    assert "fits.study.json" in capsys.readouterr().out
    assert (tmp_path / "commit" / "fits.csv").read_text() == fits.read_text()
    elsewhere = ["reproduce", "--config", str(config), "--out", str(tmp_path / "p"), "--workers", "1"]
    assert main([*elsewhere, "--import-records", str(tmp_path / "commit" / "fits.csv")]) == 0
    assert "took 6 record(s)" in capsys.readouterr().out
    assert main([*args, str(tmp_path / "missing.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("momentmatch: error: --import-records: expected") and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_the_time_histories_recompute_the_drawn_runs_an_import_has_no_outputs_for(finished, tmp_path, capsys):
    from momentmatch.study.figure_runs import chosen_runs
    from momentmatch.study.report import write_report

    result, fits = finished
    out = tmp_path / "here"
    run_study(_config(), out, workers=1, import_records=fits)  # nothing runs but the drawn runs, again
    with open(out / "report" / "recomputed.csv", newline="") as fh:
        recomputed = list(csv.DictReader(fh))
    expected = sorted((r.method, r.run, role) for method in ("m1", "m1-printed")
                      for role, r in chosen_runs([x for x in result.records if x.method == method]))
    assert [(row["method"], int(row["run"]), row["role"]) for row in recomputed] == expected
    assert all(row["identical"] == "true" and row["recomputed_fit"] == row["recorded_fit"] and row["error"] == ""
               for row in recomputed)
    assert "identical" in (out / "report" / "report.md").read_text()
    with ResultStore.open_existing(out) as store:  # the outputs are stored now; the verdicts stay
        assert all(store.output(USER, m, run) is not None for m, run, _ in expected)
        assert store.truth(USER) is not None
        write_report(out, store)
    with open(out / "report" / "recomputed.csv", newline="") as fh:
        assert list(csv.DictReader(fh)) == recomputed
    # Without asking, a report computes nothing: the drawn runs without outputs are left out.
    bare = tmp_path / "bare"
    with ResultStore(bare) as store:
        store.begin_study(_config().to_dict(), _config().hash, [(r.benchmark, r.method, r.run, r.seed) for r in result.records])
        store.import_records(read_fits_csv(fits), "x")
        write_report(bare, store)
        assert store.recomputed() == {} and store.output(USER, "m1", 0) is None
    assert main(["report", str(bare), "--recompute"]) == 0
    with ResultStore.open_existing(bare) as store:
        assert len(store.recomputed()) == len(expected)


def test_a_drawn_run_that_fails_to_recompute_is_reported_and_left_out(finished, tmp_path, monkeypatch):
    from momentmatch.study import figure_runs
    from momentmatch.study.report import write_report
    from momentmatch.study.runner import TaskResult

    result, fits = finished
    out = tmp_path / "here"
    with ResultStore(out) as store:
        store.begin_study(_config().to_dict(), _config().hash, [(r.benchmark, r.method, r.run, r.seed) for r in result.records])
        store.import_records(read_fits_csv(fits), "x")
        monkeypatch.setattr(figure_runs, "run_task", lambda task: TaskResult(
            task, task.record(status="failed", error="SimulationError: solver stopped")))
        drawn = figure_runs.figure_runs(store, store.rows(), [USER], ["m1"], {}, recompute=True)
        assert drawn == {(USER, "m1"): []}
        verdicts = store.recomputed()
        assert len(verdicts) == 3 and all(v["recomputed_fit"] is None and not v["identical"]
                                          and v["error"] == "SimulationError: solver stopped" for v in verdicts.values())
        write_report(out, store)
    assert "failed when run again: SimulationError: solver stopped" in (out / "report" / "report.md").read_text()


def test_a_drawn_run_recomputes_with_the_blas_threads_of_a_worker(finished, tmp_path, monkeypatch):
    from threadpoolctl import threadpool_info, threadpool_limits

    from momentmatch.study import figure_runs
    from momentmatch.study.runner import TASK_BLAS_THREADS, TaskResult

    if not any(pool["user_api"] == "blas" for pool in threadpool_info()):
        pytest.skip("threadpoolctl sees no BLAS thread pool here")
    result, fits = finished
    seen = []

    def recording(task):
        seen.append({pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"})
        return TaskResult(task, task.record(status="failed", error="stopped here"))

    monkeypatch.setattr(figure_runs, "run_task", recording)
    with ResultStore(tmp_path / "here") as store, threadpool_limits(limits=2):
        store.begin_study(_config().to_dict(), _config().hash, [(r.benchmark, r.method, r.run, r.seed) for r in result.records])
        store.import_records(read_fits_csv(fits), "x")
        figure_runs.figure_runs(store, store.rows(), [USER], ["m1"], {}, recompute=True)
        after = {pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"}
    # Each run was recomputed with one BLAS thread, and the caller's limit came back after.
    assert seen == [{TASK_BLAS_THREADS}] * 3 and TASK_BLAS_THREADS == 1
    assert after == {2}
