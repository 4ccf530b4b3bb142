"""A SLURM job out of wall time, on a real SLURM: its own step of .ci/run, not part of make test.

SLURM's shortest wall time is a minute, and it is enforced within 30 s after it, so
this test takes two to three minutes: tests/slurm/conftest.py leaves it out of a
plain ``pytest``, and .ci/run runs it by name, where SLURM must run.
"""

import pytest

from momentmatch.study import StudyConfig, run_study

from .test_slurm import slurm

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("slurm")]


def test_a_job_out_of_wall_time_is_handled_like_a_cancelled_one(empty_queue, tmp_path):
    # SLURM's shortest wall time is a minute, enforced within 30 s after it: the study needs about 2 minutes.
    config = StudyConfig(name="walltime", runs=84, seed=4, benchmarks=("s2",), methods={"m2": {}})
    result = run_study(config, tmp_path / "out", cluster=slurm(walltime="00:01:00"))
    assert all(r.status == "done" for r in result.records) and len(result.records) == 84
    assert result.session.wall_seconds > 60  # so the first jobs ran out of time
    assert max(r.attempts for r in result.records) == 2  # the tasks they were running ran again
