import csv
import json

import numpy as np
import pytest

from momentmatch.cli import main
from momentmatch.study.runner import run_seed
from momentmatch.study.records import TaskRecord
from momentmatch.study.store import ResultStore

USER = "user_benchmark:lti"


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
    assert {k: status[k] for k in ("total", "done", "failed", "running", "pending")} == {
        "total": 6, "done": 6, "failed": 0, "running": 0, "pending": 0}
    assert main(["status", str(out)]) == 0
    text = capsys.readouterr().out
    for key in ("total", "done", "failed", "running", "pending"):  # the same words as --json
        assert f"{key} {status[key]}" in text
    assert main(["export", str(out), "--csv", str(out / "again.csv")]) == 0
    assert (out / "again.csv").read_text() == (out / "fits.csv").read_text()
    assert main(["report", str(out)]) == 0


def test_rerun_resumes_and_retries_failures(study_file, capsys):
    out = study_file
    assert _reproduce(out) == 0
    with ResultStore(out) as store:
        before = {(r.method, r.run): r.fit for r in store.rows()}
        lost = next(r for r in store.rows() if (r.method, r.run) == ("m1", 2))
        store.record(TaskRecord(lost.benchmark, lost.method, lost.run, lost.seed, status="failed", error="lost"))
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
    err = capsys.readouterr().err
    assert f"--out: {out} holds a study with another configuration" in err and "--new starts over" in err
    assert _reproduce(out, "--runs", "2", "--new") == 0
    assert list(out.glob("study.sqlite.*.bak"))
    with ResultStore(out) as store:
        assert store.counts()["total"] == 4


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["reproduce", "--methods", "m9", "--runs", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("momentmatch: error: --methods: unknown method 'm9'") and "Traceback" not in err
    assert main(["reproduce", "--runs", "0", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("momentmatch: error: --runs: expected an integer >= 1, got 0")
    assert main(["reproduce", "--config", str(tmp_path / "missing.toml")]) == 2
    assert capsys.readouterr().err.startswith("momentmatch: error: --config: no such study file")
    assert main(["status", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("momentmatch: error: DIR: ") and "holds no study" in err and "momentmatch reproduce" in err
    assert len(err.strip().splitlines()) == 1


def test_cli_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "s1-periodic" in out and "m4" in out and "quick" in out


def test_filesystem_problems_are_one_line_with_exit_code_2(study_file, tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("not a folder")
    assert _reproduce(a_file) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"momentmatch: error: --out: {a_file} is a file") and len(err.strip().splitlines()) == 1
    out = study_file
    assert _reproduce(out) == 0
    capsys.readouterr()
    assert main(["export", str(out), "--csv", str(tmp_path / "missing" / "fits.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"momentmatch: error: --csv: the folder {tmp_path / 'missing'} of ") and "does not exist" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_an_unreachable_scheduler_leaves_no_task_running(study_file, capsys, monkeypatch):
    import momentmatch.study.run as study_run
    from momentmatch.errors import MomentMatchError

    def unreachable(*args, **kwargs):
        raise MomentMatchError("scheduler", "cannot connect to tcp://127.0.0.1:1: refused")

    monkeypatch.setattr(study_run, "run_dask", unreachable)
    out = study_file
    command = ["reproduce", "--config", str(out.parent / "study.toml"), "--out", str(out),
               "--scheduler", "tcp://127.0.0.1:1"]
    assert main(command) == 2
    assert "--scheduler: cannot connect" in capsys.readouterr().err
    assert not out.exists()  # a failed start leaves no new study folder behind
    original = study_run.run_serial

    def one_task_then_ctrl_c(todo, on_result):
        original(todo[:1], on_result)
        raise KeyboardInterrupt

    monkeypatch.setattr(study_run, "run_serial", one_task_then_ctrl_c)
    assert _reproduce(out) == 130
    assert main(command) == 2  # a study that holds a result keeps it
    with ResultStore(out) as store:
        counts = store.counts()
    assert (counts["done"], counts["running"], counts["pending"]) == (1, 0, 5)


def test_an_interrupted_session_puts_its_unfinished_tasks_back(study_file, capsys, monkeypatch):
    import momentmatch.study.run as study_run

    original = study_run.run_serial

    def interrupted_after_one(todo, on_result):
        original(todo[:1], on_result)
        raise KeyboardInterrupt

    monkeypatch.setattr(study_run, "run_serial", interrupted_after_one)
    out = study_file
    assert _reproduce(out) == 130
    with ResultStore(out) as store:
        counts = store.counts()
    assert (counts["done"], counts["running"], counts["pending"]) == (1, 0, 5)


def test_list_imports_no_jax_matplotlib_or_distributed():
    import subprocess
    import sys

    code = ("import sys; from momentmatch.cli import main; main(['list']); "
            "print(sorted(m for m in ('jax', 'matplotlib', 'distributed', 'optuna') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_python_dash_m_runs_the_command_line():
    import subprocess
    import sys

    import momentmatch

    done = subprocess.run([sys.executable, "-m", "momentmatch", "--version"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == f"momentmatch {momentmatch.__version__}"
