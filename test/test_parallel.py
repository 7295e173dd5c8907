"""map_jobs and JobRunner: the same results in job order, in process, in a pool and on a local Ray cluster."""

import functools
import operator
import os

import pytest

from rlslm_ros.core.parallel import JobRunner, map_jobs


def square(x: int) -> int:
    return x * x


class Scaled:
    def __init__(self, factor: int) -> None:
        self.factor = factor

    def __call__(self, x: int) -> int:
        return self.factor * x


def test_results_come_back_in_job_order_wherever_they_run():
    jobs = list(range(12))
    seen = []
    serial = map_jobs(square, jobs, on_result=lambda i, r: seen.append(i))
    assert serial == [x * x for x in jobs] and sorted(seen) == jobs
    assert map_jobs(square, jobs, workers=2, order=list(reversed(jobs))) == serial
    assert map_jobs(Scaled(3), jobs, workers=2) == [3 * x for x in jobs]


def worker_pid(x: int) -> tuple[int, int]:
    return x, os.getpid()


def fails_on_three(x: int) -> int:
    if x == 3:
        raise KeyError("job three")
    return x


def test_a_runner_keeps_one_pool_across_batches_in_submission_order():
    with JobRunner(workers=2) as runner:
        batches = []
        for first in (0, 10):
            for x in range(first, first + 8):
                runner.submit(worker_pid, x)
            seen: list[int] = []
            batches.append(runner.gather(on_result=lambda k, r, seen=seen: seen.append(k)))
            assert sorted(seen) == list(range(8))
    assert [x for x, _ in batches[0]] == list(range(8)) and [x for x, _ in batches[1]] == list(range(10, 18))
    pids = {pid for batch in batches for _, pid in batch}
    # the second batch ran on the first one's workers, none of them this process
    assert len(pids) <= 2 and os.getpid() not in pids
    with JobRunner() as runner:  # in process: each job runs as it is submitted
        runner.submit(worker_pid, 5)
        assert runner.gather() == [(5, os.getpid())] and runner.gather() == []


def test_a_failing_job_raises_its_own_error():
    for workers in (1, 2):
        with pytest.raises(KeyError, match="job three"), JobRunner(workers=workers) as runner:
            for x in range(6):
                runner.submit(fails_on_three, x)
            runner.gather()


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="workers"):
        map_jobs(square, [1], workers=0)
    with pytest.raises(ValueError, match="workers"):
        JobRunner(workers=True)
    with pytest.raises(ValueError, match="permutation"):
        map_jobs(square, [1, 2], order=[0, 0])


@pytest.mark.slow
def test_a_local_ray_cluster_gives_the_same_results():
    pytest.importorskip("ray")
    # Ray's workers import what they run: a library callable, not this test module's
    double = functools.partial(operator.mul, 2)
    assert map_jobs(double, list(range(6)), ray_address="local", order=[5, 4, 3, 2, 1, 0]) == [0, 2, 4, 6, 8, 10]
