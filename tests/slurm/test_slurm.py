"""Studies on a real SLURM: the same records as a local run, jobs cancelled, Ctrl-C, bad input (wall time: test_walltime.py)."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from processes import done_tasks, interruptible

from momentmatch.cli import main
from momentmatch.study import SlurmSettings, StudyConfig, run_study

from .conftest import queued, wait_until

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("slurm")]  # one worker: one SLURM, one queue
BIN = Path(sys.executable).parent
METHODS = {"m1": {}, "m2": {"n_repeats": 2}}
BENCHMARKS = ("s1-periodic", "s2")
RUNS = 2
TASKS = RUNS * len(BENCHMARKS) * len(METHODS)


def study() -> StudyConfig:
    return StudyConfig(name="slurm", runs=RUNS, seed=3, benchmarks=BENCHMARKS, methods=METHODS)


def slurm(jobs: int = 2, **options) -> SlurmSettings:
    return SlurmSettings(jobs=jobs, memory="1GB", walltime=options.pop("walltime", "00:10:00"), start_timeout=120,
                         **options)


def fits(records) -> dict:
    return {(r.benchmark, r.method, r.run): (r.status, r.fit) for r in records}


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The study on one worker, in this process, under a worker's one-thread limits as SLURM's workers run it.

    Where a study runs does not change its Fits (tests/study/test_executor.py).
    """
    return fits(run_study(study(), tmp_path_factory.mktemp("local"), workers=1).records)


def test_a_study_on_two_slurm_jobs_has_the_records_of_a_local_run(empty_queue, local, tmp_path):
    result = run_study(study(), tmp_path / "out", cluster=slurm())
    assert len({r.worker for r in result.records}) == 2  # both jobs ran tasks
    got = fits(result.records)
    assert len(got) == TASKS and got == local  # every Fit, bit for bit
    assert {r.attempts for r in result.records} == {1}


def _cancel_a_job_running_m2(cancelled: dict):
    """An on_result callback: once the worker that sent a result starts an M2 task, scancel its job.

    Its next task has only just started, so it cannot finish before the job ends.
    Then it waits until a new job has taken the cancelled one's place.
    """
    from distributed import default_client

    def on_result(result):
        if cancelled:
            return
        client = default_client()
        worker = result.record.worker
        job, keys = client.run(lambda dask_worker: (os.environ.get("SLURM_JOB_ID"), [
            ts.key for ts in dask_worker.state.tasks.values() if ts.state == "executing"]), workers=[worker])[worker]
        if any("-m2-" in key for key in keys):
            subprocess.run(["scancel", job], check=True, timeout=30)
            cancelled.update(job=job, key=next(k for k in keys if "-m2-" in k))
            wait_until(lambda: job not in queued() and len(queued()) == 2, 60, "a job in place of the cancelled one")

    return on_result


def test_a_cancelled_job_loses_no_result_and_is_replaced(empty_queue, local, tmp_path):
    cancelled = {}
    result = run_study(study(), tmp_path / "out", cluster=slurm(), on_result=_cancel_a_job_running_m2(cancelled))
    assert cancelled, "no M2 task was seen running"
    got = fits(result.records)
    assert len(got) == TASKS and all(status == "done" for status, _ in got.values())
    assert got == local  # every Fit equals the local run's
    benchmark, method, run, _seed = cancelled["key"].rsplit("-", 3)
    record = next(r for r in result.records if (r.benchmark, r.method, r.run) == (benchmark, method, int(run)))
    assert record.attempts == 2
    assert sum(r.attempts for r in result.records) == TASKS + 1  # that task alone ran twice


@pytest.mark.parametrize("stop, status, said", [(signal.SIGINT, 130, "interrupted"),
                                                (signal.SIGTERM, 143, "terminated (SIGTERM)")], ids=["ctrl-c", "sigterm"])
def test_ctrl_c_and_sigterm_cancel_the_jobs(empty_queue, tmp_path, stop, status, said):
    """SIGTERM goes to the whole process group, as SLURM's time limit for the client's own job sends it."""
    config = tmp_path / "long.toml"
    config.write_text('runs = 200\nbenchmarks = ["s2"]\n[methods.m1]\n')  # short tasks, more than run in time
    out = tmp_path / "out"
    command = [str(BIN / "momentmatch"), "reproduce", "--config", str(config), "--out", str(out),
               "--cluster", "slurm", "--jobs", "2", "--slurm-memory", "1GB"]
    with subprocess.Popen(interruptible(command), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          start_new_session=True) as proc:
        try:
            wait_until(lambda: done_tasks(out) >= 1 and len(queued()) == 2, 120, "two jobs and a finished task")
            if stop == signal.SIGINT:
                proc.send_signal(stop)
            else:
                os.killpg(proc.pid, stop)
            output, _ = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == status and said in output and "Traceback" not in output, output
    assert 1 <= done_tasks(out) < 200
    wait_until(lambda: not queued(), 30, "the queue to empty")


def test_a_bad_partition_is_one_line_and_exit_2(empty_queue, tmp_path, capsys):
    config = tmp_path / "tiny.toml"
    config.write_text('runs = 1\nbenchmarks = ["s2"]\n[methods.m1]\n')
    code = main(["reproduce", "--config", str(config), "--out", str(tmp_path / "out"), "--cluster", "slurm",
                 "--slurm-partition", "nosuch"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert "invalid partition" in err[0] and err[0].startswith("momentmatch: error: --cluster: SLURM refused the job: sbatch: error:")
    assert not queued()
