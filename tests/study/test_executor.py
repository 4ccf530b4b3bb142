"""Real processes on loopback: a Dask scheduler with two workers, and kill-and-resume."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from processes import done_tasks, interruptible

from momentmatch.study.config import StudyConfig
from momentmatch.study import load_config, run_study
from momentmatch.study.store import ResultStore

pytestmark = pytest.mark.slow
BIN = Path(sys.executable).parent
TESTS = Path(__file__).parents[1]
#: A study to stop: the paper's S2, whose M2 tasks take seconds, or the user's small LTI benchmark,
#: whose tasks take a fraction of one (a study of many of them stops long before its end).
CONFIG = """name = "kill"
runs = {runs}
seed = 5
benchmarks = ["{benchmark}"]
[methods.m1]
degree = 5
[methods.m2]
n_folds = 10
n_repeats = {repeats}
"""


def test_one_worker_and_two_give_the_same_bits(tmp_path):
    """Where a study runs does not change its results: --workers 1 runs each task under a worker's limits."""
    small_m3 = {"tuner": "fast", "layers": [2], "widths": [8], "n_trainings": 4, "n_random": 3, "ensemble": 1,
                "splits": 1, "max_iter": 60}
    cfg = StudyConfig(name="t", runs=1, seed=2, benchmarks=("user_benchmark:dense",),
                      methods={"m1": {"degree": 3}, "m2": {"n_repeats": 1}, "m3": small_m3})
    fits = {}
    for workers in (1, 2):
        result = run_study(cfg, tmp_path / str(workers), workers=workers)
        fits[workers] = {r.key: (r.fit, r.floquet_radius, r.designed_floquet_radius) for r in result.records}
    assert len(fits[1]) == 3 and all(None not in v for v in fits[1].values())
    assert fits[1] == fits[2]  # bit for bit, M2 and M3 too, and the Floquet radii


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(TESTS), env.get("PYTHONPATH")]))
    return env


def _wait(predicate, timeout, what):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if value := predicate():
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def _scheduler_address(scheduler_file: Path) -> str | None:
    """The scheduler's address once its file is whole: the scheduler creates the file before it writes it."""
    try:
        return json.loads(scheduler_file.read_text())["address"]
    except (FileNotFoundError, json.JSONDecodeError, KeyError):
        return None


def _fits(out: Path) -> dict:
    with ResultStore(out) as store:
        rows = store.rows()
    keys = [(r.benchmark, r.method, r.run) for r in rows]
    assert len(keys) == len(set(keys))
    return {(r.benchmark, r.method, r.run): (r.status, r.fit) for r in rows}


def _reproduce(config: Path, out: Path, *extra):
    return [str(BIN / "momentmatch"), "reproduce", "--config", str(config), "--out", str(out), *extra]


def test_a_killed_worker_is_replaced_and_its_task_rerun(tmp_path):
    from distributed import Client

    config = tmp_path / "kill.toml"
    config.write_text(CONFIG.format(benchmark="s2", runs=1, repeats=2))  # its M2 task runs long enough to be killed
    scheduler_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(scheduler_file)],
                              env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        _wait(lambda: _scheduler_address(scheduler_file), 30, "the scheduler")
        address = _scheduler_address(scheduler_file)
        for _ in range(2):
            procs.append(subprocess.Popen([str(BIN / "dask"), "worker", address, "--nthreads", "1", "--nworkers", "1",
                                           "--no-dashboard", "--host", "127.0.0.1"],
                                          env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        client = Client(address, timeout="30s")
        client.wait_for_workers(2, timeout=60)
        out = tmp_path / "out"
        study = subprocess.Popen(_reproduce(config, out, "--scheduler", address), env=_env(),
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

        def running_m2():
            running = client.run(lambda dask_worker: [ts.key for ts in dask_worker.state.tasks.values()
                                                      if ts.state == "executing" and "-m2-" in ts.key])
            return next(((w, keys[0]) for w, keys in running.items() if keys), None)

        victim, key = _wait(running_m2, 60, "a worker running the M2 task")
        pid = client.run(os.getpid, workers=[victim])[victim]
        os.kill(pid, signal.SIGKILL)  # the nanny replaces the worker; the scheduler reruns its task
        output, _ = study.communicate(timeout=300)
        assert study.returncode == 0, output
        client.wait_for_workers(2, timeout=60)
        assert victim not in client.scheduler_info()["workers"]
        fits = _fits(out)
        assert len(fits) == 2 and all(status == "done" for status, _ in fits.values())
        with ResultStore(out) as store:
            attempts = {f"{r.benchmark}-{r.method}-{r.run}-{r.seed}": r.attempts for r in store.rows()}
        assert attempts.pop(key) == 2 and set(attempts.values()) == {1}  # the killed task ran twice
        client.close()
    finally:
        # The workers first: a worker whose scheduler has gone tries to reconnect before it stops.
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_sigkill_then_resume_equals_an_uninterrupted_run(tmp_path):
    config = tmp_path / "kill.toml"
    config.write_text(CONFIG.format(benchmark="user_benchmark:lti", runs=5, repeats=2))
    clean = tmp_path / "clean"
    run_study(load_config(config), clean, workers=1)  # in this process: the same bits as on two workers

    out = tmp_path / "killed"
    study = subprocess.Popen(_reproduce(config, out, "--workers", "2"), env=_env(), start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait(lambda: done_tasks(out) >= 2, 120, "two finished tasks")
    finally:
        os.killpg(study.pid, signal.SIGKILL)  # the client and its local cluster, at once
        study.wait()
    partial = _fits(out)
    assert 2 <= sum(status == "done" for status, _ in partial.values()) < 10
    resumed = subprocess.run(_reproduce(config, out, "--workers", "2"), env=_env(), capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert "already done" in resumed.stdout
    assert _fits(out) == _fits(clean)


def test_sigterm_to_the_process_group_stops_as_ctrl_c_does(tmp_path):
    """A scheduler's time limit, a CI timeout and `timeout` send SIGTERM, often to the whole process group.

    The study's benchmark is the user's own module in the working folder, with no
    PYTHONPATH: the client, and the local workers, import it from there.
    """
    (tmp_path / "my_bench.py").write_text((TESTS / "user_benchmark.py").read_text())
    (tmp_path / "term.toml").write_text('runs = 40\nseed = 5\nbenchmarks = ["my_bench:lti"]\n[methods.m1]\ndegree = 3\n')
    out = tmp_path / "out"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    study = subprocess.Popen(_reproduce(Path("term.toml"), Path("out"), "--workers", "2"), cwd=tmp_path, env=env,
                             start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    _wait(lambda: done_tasks(out) >= 1, 120, "a finished task")
    os.killpg(study.pid, signal.SIGTERM)
    output, _ = study.communicate(timeout=120)
    assert study.returncode == 143, output
    assert "terminated (SIGTERM): finished tasks are stored" in output
    assert "Traceback" not in output and "distributed" not in output and "WARNING" not in output, output
    with ResultStore(out) as store:
        counts = store.counts()
    assert 1 <= counts["done"] < 40 and counts["running"] == 0 and counts["failed"] == 0
    assert (out / "report" / "index.html").exists()


def test_ctrl_c_stops_cleanly_and_keeps_what_finished(tmp_path):
    config = tmp_path / "kill.toml"
    config.write_text(CONFIG.format(benchmark="user_benchmark:lti", runs=100, repeats=5))
    out = tmp_path / "out"
    study = subprocess.Popen(interruptible(_reproduce(config, out, "--workers", "2")), env=_env(),
                             start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    _wait(lambda: done_tasks(out) >= 1, 120, "a finished task")
    os.killpg(study.pid, signal.SIGINT)  # as a terminal's Ctrl-C does: the client and its workers
    output, _ = study.communicate(timeout=120)
    assert study.returncode == 130, output
    assert "interrupted" in output
    assert "Traceback" not in output and "distributed" not in output and "WARNING" not in output, output
    fits = _fits(out)
    done = [key for key, (status, fit) in fits.items() if status == "done"]
    assert 1 <= len(done) < 200 and all(fits[k][1] is not None for k in done)
    assert (out / "report" / "index.html").exists()
