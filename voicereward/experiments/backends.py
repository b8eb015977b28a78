"""Where batches are trained: in this process, on a local process pool, or on a Ray cluster.

Each backend takes the batches (:class:`~voicereward.experiments.batch.BatchJob`) and two
callbacks: ``on_records`` with each finished batch's records (the caller stores them at
once) and ``on_episodes`` with episode counts as training goes (progress). The local pool's
workers are spawned processes, so scripts that use it need the usual
``if __name__ == "__main__":`` guard.
"""

from __future__ import annotations

import os
import queue
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from voicereward.errors import UserError
from voicereward.experiments.batch import train_batch

BACKENDS = ("local", "ray")


class _Progress:
    """The queue interface ``train_batch`` reports to, calling back at once (one process)."""

    def __init__(self, on_episodes: Callable[[int], None]) -> None:
        self.put = on_episodes


def run_in_process(
    jobs: list[Any], on_records: Callable, on_episodes: Callable, work: Callable = train_batch
) -> None:
    """One worker: the batches one after another in this process. Starting a pool costs
    each spawned process the imports of torch and the project (seconds), for nothing.

    ``work(job, progress)`` trains one job (every backend takes it: the grid's
    :func:`~voicereward.experiments.batch.train_batch` by default, or the teaching study's
    :func:`~voicereward.experiments.teach.train_teach_job`)."""
    for job in jobs:
        on_records(work(job, _Progress(on_episodes)))


def run_local(
    jobs: list[Any],
    workers: int,
    on_records: Callable,
    on_episodes: Callable,
    work: Callable = train_batch,
) -> None:
    """A process pool (spawned, so no thread state of the parent is forked) whose processes
    end with this one, even when it is killed
    (:func:`voicereward.experiments.children.die_with_parent`)."""
    import multiprocessing
    from multiprocessing.managers import SyncManager

    from voicereward.experiments.children import die_with_parent

    context = multiprocessing.get_context("spawn")
    orphan_guard = {"initializer": die_with_parent, "initargs": (os.getpid(),)}
    manager = SyncManager(ctx=context)
    manager.start(**orphan_guard)
    with manager, ProcessPoolExecutor(workers, mp_context=context, **orphan_guard) as pool:
        progress = manager.Queue()
        pending = {pool.submit(work, job, progress) for job in jobs}
        while pending:
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            _drain(progress, on_episodes)
            for future in done:
                on_records(future.result())
        _drain(progress, on_episodes)


def run_ray(
    jobs: list[Any],
    address: str | None,
    on_records: Callable,
    on_episodes: Callable,
    work: Callable = train_batch,
) -> None:
    """One Ray task per batch on a cluster (``address``) or a local Ray instance."""
    try:
        import ray
        from ray.util.queue import Queue
    except ImportError as exc:
        raise UserError(
            "the Ray backend needs Ray: pip install 'voicereward[ray]' (or use --backend local)"
        ) from exc
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address, log_to_driver=False)
    try:
        progress = Queue()
        task = ray.remote(num_cpus=1)(work)
        pending = [task.remote(job, progress) for job in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1, timeout=0.5)
            _drain(progress, on_episodes)
            for ref in done:
                on_records(ray.get(ref))
        _drain(progress, on_episodes)
        progress.shutdown()
    finally:
        if started_here:
            ray.shutdown()


def _drain(progress: Any, on_episodes: Callable[[int], None]) -> None:
    while True:
        try:
            on_episodes(progress.get_nowait())
        except (queue.Empty, Exception) as exc:  # ray's queue raises its own Empty
            if type(exc).__name__ == "Empty":
                return
            raise
