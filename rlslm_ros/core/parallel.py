"""Where independent jobs run: in this process, in a process pool, or on a Ray cluster.

:class:`JobRunner` is the one place that knows how: training's oracle stages (demonstrations and
DAgger labels) keep one open for the whole run, and :func:`map_jobs`, one batch on a runner of its
own, serves the benchmark runner. Results come back in job order.
Process pools use the ``spawn`` start method (torch and numba are not fork-safe) and give each
worker one torch thread, so two workers share two cores without oversubscription.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

__all__ = ["JobRunner", "map_jobs", "require_ray", "RayMissingError", "RAY_REQUIREMENT", "worker_init"]

# Pinned version of the optional extra (named in the error when it is missing).
RAY_REQUIREMENT = "ray[default]==2.60.0"


class RayMissingError(ValueError):
    """A Ray address was given but Ray is not installed."""


def require_ray() -> None:
    """Check that the optional Ray extra is importable.

    :raises RayMissingError: with a one-line message naming the pinned requirement
    """
    try:
        import ray  # noqa: F401  (the optional extra)
    except ImportError:
        raise RayMissingError(
            f"--ray-address needs Ray, an optional extra that is not installed: pip install '{RAY_REQUIREMENT}'"
        ) from None


def worker_init() -> None:
    """Per-worker set-up: one torch thread (the workers share the machine's cores)."""
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # torch is a pinned dependency; the guard only keeps planners usable
        pass


class JobRunner:
    """Where jobs run, kept open across batches: in this process, in a process pool, or on a Ray
    cluster.

    Jobs start as they are submitted, so a pool or cluster works on the first while the caller
    prepares the next (DAgger's rollouts beside the oracle's labels); :meth:`gather` returns a
    batch's results in submission order. One pool serves every batch: its workers are spawned,
    and their imports and compiled kernels loaded, once. Use it as a context manager; leaving it
    shuts the pool down (and a Ray cluster it started).

    :param workers: process-pool size; 1 runs each job in this process as it is submitted
    :param ray_address: run on this Ray cluster instead (``"local"`` starts a local one)
    :raises RayMissingError: when ``ray_address`` is given and Ray is not installed
    :raises ValueError: on ``workers < 1``
    """

    def __init__(self, workers: int = 1, ray_address: str | None = None) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        if ray_address is not None:
            require_ray()
        self.workers = workers
        self.ray_address = ray_address
        self._pool: ProcessPoolExecutor | None = None
        self._remote: Any = None
        self._ray_started = False
        self._pending: list[Any] = []  # futures, Ray refs, or (in this process) the results

    def __enter__(self) -> JobRunner:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def submit(self, fn: Callable[[Any], Any], job: Any) -> None:
        """Start ``fn(job)``; its result joins the next :meth:`gather`.

        :param fn: a picklable module-level function of one job (or a picklable callable object)
        :param job: a picklable job
        """
        if self.ray_address is not None:
            self._pending.append(self._ray().remote(fn, job))
        elif self.workers == 1:
            self._pending.append(fn(job))
        else:
            if self._pool is None:
                ctx = multiprocessing.get_context("spawn")
                self._pool = ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=worker_init)
            self._pending.append(self._pool.submit(fn, job))

    def gather(self, on_result: Callable[[int, Any], None] | None = None) -> list[Any]:
        """Wait for the jobs submitted since the last gather.

        :param on_result: called as ``on_result(position, result)`` as each job finishes, in this
            process (``position`` counts submissions since the last gather)
        :return: their results in submission order
        :raises Exception: the first failing job's own exception
        """
        pending, self._pending = self._pending, []
        results: list[Any] = [None] * len(pending)

        def done(k: int, result: Any) -> None:
            results[k] = result
            if on_result is not None:
                on_result(k, result)

        if self.ray_address is not None:
            import ray

            position = {ref: k for k, ref in enumerate(pending)}
            waiting = list(pending)
            while waiting:
                ready, waiting = ray.wait(waiting, num_returns=1)
                for ref in ready:
                    done(position[ref], ray.get(ref))
        elif self.workers == 1:
            for k, result in enumerate(pending):
                done(k, result)
        else:
            position = {fut: k for k, fut in enumerate(pending)}
            for fut in as_completed(position):
                done(position[fut], fut.result())
        return results

    def close(self) -> None:
        """Shut the pool down (unfinished jobs are cancelled), and a Ray cluster started here."""
        self._pending = []
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._ray_started:
            import ray

            ray.shutdown()
            self._ray_started = False
        self._remote = None

    def _ray(self) -> Any:
        if self._remote is None:
            import ray

            if not ray.is_initialized():
                ray.init(address=None if self.ray_address == "local" else self.ray_address,
                         ignore_reinit_error=True, log_to_driver=False)
                self._ray_started = True
            self._remote = ray.remote(num_cpus=1)(_call)
        return self._remote


def map_jobs(
    fn: Callable[[Any], Any],
    jobs: Sequence[Any],
    workers: int = 1,
    ray_address: str | None = None,
    order: Sequence[int] | None = None,
    on_result: Callable[[int, Any], None] | None = None,
) -> list[Any]:
    """``[fn(job) for job in jobs]``, run where asked (one :class:`JobRunner` batch).

    :param fn: a picklable module-level function of one job
    :param jobs: picklable jobs
    :param workers: process-pool size; 1 runs in this process
    :param ray_address: run on this Ray cluster instead (``"local"`` starts a local one; a
        cluster started here is shut down at the end)
    :param order: the order to submit the jobs in (default: as given), e.g. the longest first
    :param on_result: called as ``on_result(index, result)`` as each job finishes, in this process
        (for progress bars and incremental writes)
    :return: the results in job order
    :raises RayMissingError: when ``ray_address`` is given and Ray is not installed
    :raises ValueError: on ``workers < 1``
    """
    runner = JobRunner(workers, ray_address)  # checks the arguments
    indices = list(range(len(jobs))) if order is None else [int(i) for i in order]
    if sorted(indices) != list(range(len(jobs))):
        raise ValueError("order must be a permutation of the job indices")
    if len(jobs) <= 1 and ray_address is None:
        runner = JobRunner(1)  # one job: not worth a pool
    results: list[Any] = [None] * len(jobs)

    def done(k: int, result: Any) -> None:
        results[indices[k]] = result
        if on_result is not None:
            on_result(indices[k], result)

    with runner:
        for i in indices:
            runner.submit(fn, jobs[i])
        runner.gather(done)
    return results


def _call(fn: Callable[[Any], Any], job: Any) -> Any:
    """``fn(job)``: one remote function serves any picklable callable (a function or an object)."""
    return fn(job)
