"""``JobRunner.for_jobs``: the one rule every command's ``--jobs`` follows (sweep, ablation, reproduce)."""
import pytest

from skatesim.train.jobs.units import JobRunner


@pytest.mark.parametrize("jobs, address, ray_address, in_process", [
    (1, None, None, True),  # one job, no cluster named: here, without Ray
    (2, None, None, False),  # more: a local Ray with that many CPUs
    (None, None, None, False),  # default: one per core, on Ray
    (1, "10.0.0.1:6379", None, False),  # a cluster named: on it, however many jobs
    (1, None, "10.0.0.1:6379", False),  # named through RAY_ADDRESS
])
def test_one_job_runs_here_unless_a_cluster_is_named(monkeypatch, jobs, address, ray_address, in_process):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    if ray_address:
        monkeypatch.setenv("RAY_ADDRESS", ray_address)
    runner = JobRunner.for_jobs(jobs, address, what="cells")
    assert (runner.in_process, runner.num_cpus, runner.what) == (in_process, jobs, "cells")
    assert runner.address == (address or ray_address)
