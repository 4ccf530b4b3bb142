"""A one-node SLURM for the tests of this folder, started by start.sh and stopped by stop.sh.

The tests skip, with the reason, without root, without SLURM and munge (Debian's
slurm-wlm and munge; .ci/run installs them) or without dask-jobqueue; where
``MOMENTMATCH_REQUIRE_SLURM`` is set (.ci/run sets it once SLURM is installed)
they fail instead. A SLURM that is installed but does not start fails them.
"""

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
#: Run by name as .ci/run's own step (two to three minutes of SLURM's shortest wall time); a path given on
#: the command line is collected even so.
collect_ignore = ["test_walltime.py"]
COMMANDS = ("munged", "slurmctld", "slurmd", "sbatch", "squeue", "scancel", "sinfo")


def why_no_slurm():
    """Why the SLURM tests cannot run here, or None."""
    if os.geteuid() != 0:
        return "starting slurmctld and slurmd needs root"
    missing = [c for c in COMMANDS if shutil.which(c) is None]
    if missing:
        return (f"SLURM is not installed ({', '.join(missing)} not found; Debian packages slurm-wlm and munge, "
                "which .ci/run installs)")
    try:
        import dask_jobqueue  # noqa: F401
    except ImportError:
        return "dask-jobqueue is not installed (the slurm extra)"
    return None


@pytest.fixture(scope="session")
def slurm(tmp_path_factory):
    """The folder of a running one-node SLURM; SLURM_CONF points at its slurm.conf."""
    why = why_no_slurm()
    if why and os.environ.get("MOMENTMATCH_REQUIRE_SLURM"):
        pytest.fail(f"MOMENTMATCH_REQUIRE_SLURM is set (as .ci/run sets it), but {why}")
    if why:
        pytest.skip(why)
    folder = tmp_path_factory.mktemp("slurm")
    started = subprocess.run([str(HERE / "start.sh"), str(folder)], capture_output=True, text=True, timeout=120)
    if started.returncode:
        subprocess.run([str(HERE / "stop.sh"), str(folder)], timeout=60)
        pytest.fail(f"SLURM did not start: {started.stderr.strip()}")
    saved = os.environ.get("SLURM_CONF")
    os.environ["SLURM_CONF"] = started.stdout.strip().splitlines()[-1]
    try:
        yield folder
    finally:
        subprocess.run([str(HERE / "stop.sh"), str(folder)], timeout=60)
        if saved is None:
            os.environ.pop("SLURM_CONF", None)
        else:
            os.environ["SLURM_CONF"] = saved


def queued() -> list[str]:
    """The ids of the jobs in the queue (pending or running)."""
    out = subprocess.run(["squeue", "-h", "-o", "%i", "-t", "PENDING,RUNNING,CONFIGURING,COMPLETING"],
                         capture_output=True, text=True, timeout=30, check=True).stdout
    return out.split()


def wait_until(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.5)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture()
def empty_queue(slurm):
    """Each test starts and ends with no job in the queue."""
    wait_until(lambda: not queued(), 60, "an empty queue before the test")
    yield slurm
    wait_until(lambda: not queued(), 60, "the study's jobs to leave the queue")
