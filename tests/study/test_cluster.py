"""SLURM settings without a SLURM: checked keys, the [cluster] table, the flags, and the one-line errors."""

import sys

import pytest

from momentmatch import ValidationError
from momentmatch.cli import main
from momentmatch.study import SlurmSettings, StudyConfig, load_config, run_study
from momentmatch.study.store import ResultStore


@pytest.mark.parametrize("table, message", [
    ({"walltime": "2h"}, "cluster.walltime: expected HH:MM:SS or D-HH:MM:SS, longer than 0, got '2h'"),
    ({"walltime": "00:00:00"}, "cluster.walltime: expected HH:MM:SS or D-HH:MM:SS, longer than 0"),
    ({"memory": "1GB", "cores": 4}, "cluster.memory: 1GB for 4 worker processes is 238 MiB each; expected at least"),
    ({"walltime": "1-25:00:00"}, "cluster.walltime: expected HH:MM:SS or D-HH:MM:SS"),
    ({"memory": "2"}, "cluster.memory: expected a size with its unit"),
    ({"memory": "0GB"}, "cluster.memory: expected a size with its unit"),
    ({"jobs": 0}, "cluster.jobs: expected an integer >= 1, got 0"),
    ({"jobs": 1.5}, "cluster.jobs: expected an integer >= 1"),
    ({"cores": 4, "processes": 3}, "cluster.processes: expected a divisor of cores=4, got 3"),
    ({"partition": "a b"}, "cluster.partition: expected a SLURM partition name"),
    ({"kind": "pbs"}, 'cluster.kind: expected "slurm", got \'pbs\''),
    ({"queue": "debug"}, "cluster: unknown key(s) ['queue']"),
])
def test_a_bad_setting_names_its_key(table, message):
    with pytest.raises(ValidationError) as caught:
        SlurmSettings.from_table({"kind": "slurm", **table})
    assert str(caught.value).startswith(message)


def test_defaults_are_one_single_threaded_worker_per_job():
    settings = SlurmSettings.from_table({"kind": "slurm"})
    assert (settings.jobs, settings.cores, settings.worker_processes, settings.threads_per_worker) == (1, 1, 1, 1)
    assert settings.job_memory == "2GB"
    many = SlurmSettings(cores=32)
    assert (many.worker_processes, many.threads_per_worker, many.job_memory) == (32, 1, "64GB")
    assert SlurmSettings(cores=4, processes=2, memory="8G").threads_per_worker == 2  # SLURM's own unit spelling
    assert SlurmSettings.from_table(settings.to_table()) == settings
    assert "processes" not in settings.to_table() and "memory" not in settings.to_table()  # resolved, not stored


def test_sbatchs_own_line_is_kept_from_dask_jobqueues_error():
    from momentmatch.study.cluster import _sbatch_error

    error = RuntimeError("Command exited with non-zero exit code.\nExit code: 1\nCommand:\nsbatch /tmp/x.sh\n"
                         "stdout:\n\nstderr:\nsbatch: error: QOSMaxSubmitJobPerUserLimit\n"
                         "sbatch: error: Batch job submission failed: Job violates accounting/QOS policy\n")
    assert _sbatch_error(error) == "sbatch: error: Batch job submission failed: Job violates accounting/QOS policy"


def test_the_cluster_table_does_not_enter_the_hash(tmp_path):
    body = 'runs = 2\nbenchmarks = ["s2"]\n[methods.m1]\n'
    (tmp_path / "here.toml").write_text(body)
    (tmp_path / "there.toml").write_text(body + '[cluster]\nkind = "slurm"\njobs = 4\nwalltime = "01:00:00"\n')
    here, there = load_config(tmp_path / "here.toml"), load_config(tmp_path / "there.toml")
    assert there.cluster == SlurmSettings(jobs=4, walltime="01:00:00") and here.cluster is None
    assert here.hash == there.hash
    assert {**here.to_dict(), "name": ""} == {**there.to_dict(), "name": ""}  # the stored configuration too
    with pytest.raises(ValidationError, match=r"cluster.walltime"):
        (tmp_path / "bad.toml").write_text(body + '[cluster]\nkind = "slurm"\nwalltime = "soon"\n')
        load_config(tmp_path / "bad.toml")


def test_a_study_started_here_resumes_with_a_cluster_table(tmp_path):
    """The same store serves both: the hash is the same, so nothing runs again."""
    config = StudyConfig(name="t", runs=2, seed=0, benchmarks=("s2",), methods={"m1": {}})
    run_study(config, tmp_path / "out", workers=1)
    with_cluster = StudyConfig(**{**config.__dict__, "cluster": SlurmSettings(jobs=2)})
    assert run_study(with_cluster, tmp_path / "out", workers=1).session is None


def test_run_study_takes_a_cluster_or_workers_not_both(tmp_path):
    config = StudyConfig(name="t", runs=1, seed=0, benchmarks=("s2",), methods={"m1": {}})
    with pytest.raises(ValidationError, match="cluster: cannot be combined with workers or scheduler"):
        run_study(config, tmp_path / "out", workers=2, cluster=SlurmSettings())
    with pytest.raises(ValidationError, match="cluster.jobs"):
        run_study(config, tmp_path / "out", cluster={"kind": "slurm", "jobs": 0})
    with pytest.raises(ValidationError, match="cluster: expected SlurmSettings"):
        run_study(config, tmp_path / "out", cluster="slurm")


@pytest.fixture()
def tiny(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text('runs = 1\nbenchmarks = ["s2"]\n[methods.m1]\n')
    return ["reproduce", "--config", str(path), "--out", str(tmp_path / "out")]


@pytest.mark.parametrize("flags, message", [
    (["--cluster", "slurm", "--workers", "2"], "--cluster: excludes --workers and --scheduler"),
    (["--cluster", "slurm", "--scheduler", "tcp://127.0.0.1:1"], "--cluster: excludes --workers and --scheduler"),
    (["--cluster", "slurm", "--slurm-walltime", "90"], "--slurm-walltime: expected HH:MM:SS or D-HH:MM:SS"),
    (["--cluster", "slurm", "--slurm-memory", "lots"], "--slurm-memory: expected a size with its unit"),
    (["--cluster", "slurm", "--jobs", "0"], "--jobs: expected an integer >= 1, got 0"),
    (["--jobs", "2"], "--jobs: needs --cluster slurm, or a [cluster] table in the study file"),
    (["--workers", "2", "--slurm-partition", "debug"], "--slurm-partition: applies to --cluster slurm"),
    (["--cluster", "slurm", "--slurm-cores", "4", "--slurm-memory", "1GB"], "--slurm-memory: 1GB for 4 worker"),
])
def test_a_bad_flag_is_one_line_and_exit_2(tiny, flags, message, capsys):
    assert main([*tiny, *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


@pytest.mark.parametrize("missing", ["sbatch", "the slurm extra"])
def test_a_failed_start_says_so_in_one_line_and_leaves_no_folder(tiny, tmp_path, monkeypatch, capsys, missing):
    if missing == "sbatch":
        monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    else:
        monkeypatch.setitem(sys.modules, "dask_jobqueue", None)  # as if not installed
    assert main([*tiny, "--cluster", "slurm"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("momentmatch: error: --cluster:"), err
    assert "sbatch not found" in err[0] or "dask_jobqueue not installed" in err[0]
    assert missing == "sbatch" or err[0].endswith(
        "the slurm extra installs it (for a study on SLURM): pip install 'momentmatch[slurm]'")
    assert not (tmp_path / "out").exists()  # no study.sqlite of a study that never ran


def test_restarts_add_to_the_stored_attempts(tmp_path):
    from momentmatch.study.runner import plan, run_task

    config = StudyConfig(name="t", runs=1, seed=0, benchmarks=("s2",), methods={"m1": {}})
    (task,) = plan(config)
    with ResultStore(tmp_path) as store:
        store.begin_study(config.to_dict(), config.hash, [(task.benchmark, task.method, task.run, task.seed)])
        store.mark_running([task.key])
        result = run_task(task)
        store.record(result.record, restarts=1)
        (row,) = store.rows()
    assert (row.status, row.attempts) == ("done", 2)


def _fake_slurm(folder, processes):
    """A SLURMCluster whose ``sbatch`` prints the next job id, or fails while ``folder/fail`` exists, and whose
    ``scancel`` notes the job in ``folder/cancelled``."""
    from dask_jobqueue import SLURMCluster
    from dask_jobqueue.slurm import SLURMJob

    sbatch, scancel = folder / "sbatch", folder / "scancel"
    sbatch.write_text(f"""#!/bin/sh
if [ -e {folder}/fail ]; then echo "sbatch: error: invalid account" >&2; exit 1; fi
exec 9> {folder}/lock
flock 9  # the cluster submits its jobs at once: each takes its own id
echo x >> {folder}/ids
echo "Submitted batch job $(wc -l < {folder}/ids)"
""")
    scancel.write_text(f'#!/bin/sh\necho "$@" >> {folder}/cancelled\n')
    for script in (sbatch, scancel):
        script.chmod(0o755)

    class FakeJob(SLURMJob):
        submit_command, cancel_command = str(sbatch), str(scancel)

    return SLURMCluster(cores=processes, processes=processes, memory=f"{processes}GB", job_cls=FakeJob,
                        scheduler_options={"dashboard": False})


@pytest.mark.parametrize("processes", [1, 2], ids=["one-process-jobs", "two-process-jobs"])
def test_the_keeper_replaces_a_job_that_left_under_a_new_name_and_says_why_sbatch_failed(tmp_path, caplog,
                                                                                         processes):
    """On distributed's own SpecCluster, through its public scaling interface: no traceback, one line."""
    from momentmatch import MomentMatchError
    from momentmatch.study.cluster import JobKeeper

    def jobs():
        return {name: job.job_id for name, job in cluster.workers.items()}

    def cancelled():
        path = tmp_path / "cancelled"
        return path.read_text().split() if path.exists() else []

    cluster = _fake_slurm(tmp_path, processes)
    try:
        keeper = JobKeeper(cluster, SlurmSettings(jobs=2, cores=processes, memory=f"{processes}GB"))
        keeper.submit()
        first = jobs()
        assert sorted(first.values()) == ["1", "2"] and set(cluster.worker_spec) == set(first)
        # The job of the name handed out last leaves the queue (cancelled, pending or running, or out of
        # wall time): that is the name new_worker_spec proposes again.
        left, kept = sorted(first, key=lambda name: int(name.rsplit("-", 1)[1]), reverse=True)
        cluster.sync(keeper._reconcile, {first[kept]})
        now = jobs()
        assert sorted(now.values()) == sorted([first[kept], "3"]) and now[kept] == first[kept] and left not in now
        assert set(cluster.worker_spec) == set(now) and cancelled() == [first[left]]
        (tmp_path / "fail").touch()
        with pytest.raises(MomentMatchError, match=r"^cluster: sbatch failed: sbatch: error: invalid account$"):
            cluster.sync(keeper._reconcile, {"3"})  # the kept job left too; its replacement cannot be submitted
        assert list(jobs().values()) == ["3"] and set(cluster.worker_spec) == set(jobs())  # the next round retries
        assert cancelled() == [first[left], first[kept]]
        (tmp_path / "fail").unlink()
        cluster.sync(keeper._reconcile, {"3"})
        assert sorted(jobs().values()) == ["3", "4"] and not set(jobs()) & set(first)
    finally:
        cluster.close()
    assert not [r for r in caplog.records if r.levelname == "ERROR"], "a traceback in the cluster's event loop"
