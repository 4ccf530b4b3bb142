"""A study resumed on another machine from its committed fits.csv (``import_records``)."""

import csv
import json
import shutil

import pytest

import momentmatch as mm
from momentmatch.cli import main
from momentmatch.study import StudyConfig, run_study
from momentmatch.study.records import COLUMNS, read_fits_csv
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
    for name in ("fits.csv", "study.json"):
        shutil.copy(out / name, committed / name)
    return result, committed / "fits.csv"


def _rewrite(path, change):
    """fits.csv with ``change(rows)`` applied to its rows (dicts), written back."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    rows = change(rows)
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


def test_the_provenance_names_the_study_the_machine_and_the_versions(finished):
    result, fits = finished
    provenance = json.loads(fits.with_name("study.json").read_text())
    assert provenance["config_hash"] == _config().hash and provenance["config"]["name"] == "small"
    assert provenance["machine"]["cores"] >= 1 and provenance["machine"]["cpu"]
    assert {"numpy", "scipy", "jax", "momentmatch"} <= set(provenance["versions"])


def test_fits_csv_reads_back_as_the_records_bit_for_bit(finished):
    result, fits = finished
    assert [r for _, r in read_fits_csv(fits)] == result.records
    assert [line for line, _ in read_fits_csv(fits)] == list(range(2, 2 + len(result.records)))


def test_imported_records_are_finished_tasks_and_only_the_rest_runs(finished, tmp_path, monkeypatch):
    result, fits = finished
    partial = tmp_path / "committed"
    partial.mkdir()
    shutil.copy(fits.with_name("study.json"), partial / "study.json")
    shutil.copy(fits, partial / "fits.csv")
    _rewrite(partial / "fits.csv", lambda rows: [r for r in rows if not (r["method"] == "m1" and r["run"] == "2")])
    plans, ran = [], []
    resumed = run_study(_config(), tmp_path / "here", workers=1, import_records=partial / "fits.csv",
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
    changed = tmp_path / "committed"
    changed.mkdir()
    shutil.copy(fits.with_name("study.json"), changed / "study.json")
    shutil.copy(fits, changed / "fits.csv")
    _rewrite(changed / "fits.csv", lambda rows: [dict(r, fit="0.5") for r in rows])
    with ResultStore(out) as store:
        assert store.import_records(read_fits_csv(changed / "fits.csv"), "x") == (0, 6)
        assert [r.fit for r in store.rows()] == [r.fit for r in result.records]


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda rows: [dict(rows[0], seed="12345")] + rows[1:], r"line 2: user_benchmark:lti m1 run 0 has seed 12345"),
        (lambda rows: [dict(rows[0], run="7")] + rows[1:], "line 2: user_benchmark:lti m1 run 7 is not a task of this study"),
        (lambda rows: [dict(rows[0], fit="")] + rows[1:], "line 2: user_benchmark:lti m1 run 0 is done but has no Fit"),
        (lambda rows: [dict(rows[0], fit="nan")] + rows[1:], "line 2, column fit: expected a finite number, got 'nan'"),
        (lambda rows: [dict(rows[0], rom_attractive="yes")] + rows[1:], "line 2, column rom_attractive: expected true or false"),
        (lambda rows: [dict(rows[0], status="finished")] + rows[1:], "line 2, column status: expected one of planned"),
    ],
)
def test_a_record_that_cannot_be_this_studys_is_refused_and_nothing_is_taken(finished, tmp_path, change, message):
    _, fits = finished
    bad = tmp_path / "bad"
    bad.mkdir()
    shutil.copy(fits.with_name("study.json"), bad / "study.json")
    shutil.copy(fits, bad / "fits.csv")
    _rewrite(bad / "fits.csv", change)
    out = tmp_path / "here"
    with pytest.raises(mm.ValidationError, match=message) as info:
        run_study(_config(), out, workers=1, import_records=bad / "fits.csv")
    assert info.value.field == "records"
    with ResultStore.open_existing(out) as store:
        assert store.counts()["done"] == 0


def test_records_of_another_study_or_without_their_provenance_are_refused(finished, tmp_path):
    _, fits = finished
    with pytest.raises(mm.ValidationError, match=r"import_records: .* holds records of another study") as info:
        run_study(_config(runs=4), tmp_path / "a", workers=1, import_records=fits)
    assert info.value.field == "import_records"
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(fits, alone / "fits.csv")
    with pytest.raises(mm.ValidationError, match="import_records: expected .*study.json beside"):
        run_study(_config(), tmp_path / "b", workers=1, import_records=alone / "fits.csv")
    header = tmp_path / "header"
    header.mkdir()
    shutil.copy(fits.with_name("study.json"), header / "study.json")
    (header / "fits.csv").write_text("benchmark,method,run\n")
    with pytest.raises(mm.ValidationError, match="is not a fits.csv of this version: .* missing seed"):
        run_study(_config(), tmp_path / "c", workers=1, import_records=header / "fits.csv")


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
    assert "study.json" in capsys.readouterr().out
    assert (tmp_path / "commit" / "fits.csv").read_text() == fits.read_text()
    elsewhere = ["reproduce", "--config", str(config), "--out", str(tmp_path / "p"), "--workers", "1"]
    assert main([*elsewhere, "--import-records", str(tmp_path / "commit" / "fits.csv")]) == 0
    assert "took 6 record(s)" in capsys.readouterr().out
    assert main([*args, str(tmp_path / "missing.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("momentmatch: error: --import-records: expected") and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_the_time_histories_recompute_the_drawn_runs_an_import_has_no_outputs_for(finished, tmp_path):
    from momentmatch.study.figure_runs import chosen_runs

    result, fits = finished
    out = tmp_path / "here"
    run_study(_config(), out, workers=1, import_records=fits)  # nothing runs: every task was imported
    with open(out / "report" / "recomputed.csv", newline="") as fh:
        recomputed = list(csv.DictReader(fh))
    expected = [(r.method, str(r.run), role) for method in ("m1", "m1-printed")
                for role, r in chosen_runs([x for x in result.records if x.method == method])]
    assert [(row["method"], row["run"], row["role"]) for row in recomputed] == expected
    assert all(row["identical"] == "true" and row["recomputed_fit"] == row["recorded_fit"] for row in recomputed)
    assert "identical" in (out / "report" / "report.md").read_text()
    with ResultStore.open_existing(out) as store:  # the outputs are stored now: the next report runs nothing
        assert all(store.output(USER, m, int(run)) is not None for m, run, _ in expected)
        assert store.truth(USER) is not None
        from momentmatch.study.report import write_report

        write_report(out, store)
    with open(out / "report" / "recomputed.csv", newline="") as fh:
        assert list(csv.DictReader(fh)) == []
