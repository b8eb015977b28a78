"""The whole experiment in one call: train a grid's missing runs, return all of its records.

Batches (:func:`~voicereward.experiments.grid.split_batches`) run on a local process pool
(default) or a Ray cluster (:mod:`~voicereward.experiments.backends`). Each finished run is
stored at once in an :class:`~voicereward.experiments.store.ResultStore` under its run key
(:func:`~voicereward.experiments.grid.run_key`), one transaction per training (its verdicts
on both splits together); a rerun skips what is stored, so a crashed or interrupted grid
resumes where it was.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from voicereward.errors import UserError
from voicereward.experiments import backends
from voicereward.experiments.backends import BACKENDS
from voicereward.experiments.batch import BatchJob
from voicereward.experiments.fingerprint import training_code_fingerprint
from voicereward.experiments.grid import (
    DEFAULT_BATCH_SIZE,
    EVAL_SPLITS,
    RunSpec,
    grid_keys,
    split_batches,
)
from voicereward.experiments.sources import FeedbackSource, build_feedback_source
from voicereward.experiments.store import ResultStore, RunRecord
from voicereward.rl.dqn import DQNConfig


@dataclass
class ExperimentRun:
    """What :func:`run_experiment` did: the grid's records, and how many it computed now."""

    specs: list[RunSpec]
    keys: list[str]
    records: list[RunRecord]
    computed: int
    reused: int
    seconds: float


def run_experiment(
    specs: Sequence[RunSpec],
    store: ResultStore,
    base: DQNConfig | None = None,
    backend: str = "local",
    workers: int | None = None,
    batch_size: int | None = None,
    address: str | None = None,
    source: FeedbackSource | None = None,
    on_progress: Callable[[int, int, int], None] | None = None,
    eval_split: str = "test",
) -> ExperimentRun:
    """Run the grid's missing runs and return all of its records from the store.

    Every trained run is judged on both :data:`~.grid.EVAL_SPLITS` and stored once per split; the
    records returned are those of ``eval_split``.

    :param specs: the grid (:func:`~.grid.plan_grid`)
    :param store: where finished runs go, one transaction each, as they finish
    :param base: hyperparameters shared by every run (default: Table 3)
    :param backend: ``local`` (process pool) or ``ray``
    :param workers: local processes (default: one per two cores); each trains with
        ``cores // workers`` torch threads. On 2 cores one process with two threads trained
        the grid faster than two one-thread processes, which compete for the shared cache
    :param batch_size: at most this many runs per ensemble (default
        :data:`~.grid.DEFAULT_BATCH_SIZE`; per-run cost falls with the
        ensemble's size up to ~150 runs on 2 cores, then rises as the stacks outgrow the cache)
    :param address: Ray cluster address (``ray`` backend; default: start a local instance)
    :param source: the feedback source of the grid's trainer kind (built if not given)
    :param on_progress: called with (runs done, runs in all, episodes done since last call)
    :param eval_split: the split whose verdicts are returned (``test``: held-out images)
    """
    if backend not in BACKENDS:
        raise UserError(f"unknown backend {backend!r}; use one of {', '.join(BACKENDS)}")
    base = base or DQNConfig()
    kinds = {spec.trainer for spec in specs} - {"none"}
    if len(kinds) > 1:
        raise UserError("one experiment uses one trainer kind")
    kind = next(iter(kinds), "oracle")
    source = source or build_feedback_source(kind)
    split_keys = [
        dict(zip(EVAL_SPLITS, ks, strict=True))
        for ks in zip(
            *(grid_keys(specs, base, source.fingerprint, split) for split in EVAL_SPLITS),
            strict=True,
        )
    ]
    keys = [k[eval_split] for k in split_keys]
    stored = store.keys()
    todo = [(s, k) for s, k in zip(specs, split_keys, strict=True) if not set(k.values()) <= stored]
    total, done = len(specs), len(specs) - len(todo)
    started = time.perf_counter()
    if on_progress is not None:
        on_progress(done, total, 0)
    lock = threading.Lock()

    def on_records(records: list[RunRecord]) -> None:
        nonlocal done
        with lock:
            for start in range(0, len(records), len(EVAL_SPLITS)):  # one training's verdicts
                store.add_together(records[start : start + len(EVAL_SPLITS)])
            done += len(records) // len(EVAL_SPLITS)
            if on_progress is not None:
                on_progress(done, total, 0)

    def on_episodes(episodes: int) -> None:
        if on_progress is not None:
            on_progress(done, total, episodes)

    if todo:
        cores = os.cpu_count() or 1
        workers = workers or max(1, cores // 2)
        threads = max(1, cores // workers) if backend == "local" else 1
        key_of = dict(todo)
        code = training_code_fingerprint()
        jobs = [
            BatchJob(base, batch, [key_of[s] for s in batch], source, code, threads)
            for batch in split_batches(
                [s for s, _ in todo], batch_size or DEFAULT_BATCH_SIZE, workers
            )
        ]
        if backend == "local" and workers == 1:
            backends.run_in_process(jobs, on_records, on_episodes)
        elif backend == "local":
            backends.run_local(jobs, workers, on_records, on_episodes)
        else:
            backends.run_ray(jobs, address, on_records, on_episodes)
    records = store.get(keys)
    return ExperimentRun(
        list(specs),
        keys,
        records,
        computed=len(todo),
        reused=len(specs) - len(todo),
        seconds=time.perf_counter() - started,
    )
