"""What a worker does: train a batch of runs as one ensemble and judge each run on both splits.

Runs of one optimizer are trained together by :func:`voicereward.rl.ensemble.train_ensemble`
(same results as one by one, many times faster). Each trained network is judged on both
:data:`~voicereward.experiments.grid.EVAL_SPLITS`, and every run counts the feedbacks its
trainer gave by sign (``feedback_signs``). A :class:`BatchJob` is shipped to a worker process
(:mod:`~voicereward.experiments.backends`), so it holds everything the runs need.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from voicereward.experiments.grid import RunSpec
from voicereward.experiments.sources import FeedbackSource
from voicereward.experiments.store import RunRecord
from voicereward.rl.dqn import DQNConfig, is_converged
from voicereward.rl.env import ImageConfig
from voicereward.rl.feedback import FeedbackTrainer


@dataclass
class BatchJob:
    """A batch of compatible runs for one worker; ``keys`` holds each run's key per split."""

    base: DQNConfig
    specs: list[RunSpec]
    keys: list[dict[str, str]]
    source: FeedbackSource
    code_fingerprint: str
    threads: int = 1


class _Tally:
    """A trainer that counts what it told the agent: feedback of the right sign (positive
    when the target was reached, negative otherwise), of the wrong sign, zero, or none."""

    def __init__(self, trainer: FeedbackTrainer) -> None:
        self.trainer, self.label = trainer, trainer.label
        self.counts = {"right_sign": 0, "wrong_sign": 0, "zero": 0, "none": 0}

    def __call__(self, target_reached: bool) -> float | None:
        value = self.trainer(target_reached)
        if value is None:
            self.counts["none"] += 1
        elif value == 0:
            self.counts["zero"] += 1
        else:
            self.counts["right_sign" if (value > 0) == target_reached else "wrong_sign"] += 1
        return value


class _Throttled:
    """Sends accumulated episode counts to a queue at most every ``interval`` seconds."""

    def __init__(self, sink: Any, interval: float = 1.0) -> None:
        self.sink, self.interval = sink, interval
        self.pending, self.last = 0, time.monotonic()

    def __call__(self, episodes: int) -> None:
        self.pending += episodes
        if time.monotonic() - self.last >= self.interval:
            self.flush()

    def flush(self) -> None:
        if self.pending and self.sink is not None:
            self.sink.put(self.pending)
        self.pending, self.last = 0, time.monotonic()


_IMAGES: dict[ImageConfig, Any] = {}


def worker_images(config: ImageConfig) -> Any:
    """A worker's images of one configuration, loaded once per process: a sweep's batches
    each need every nuisance level, more banks than the renderer's own cache keeps (the
    teaching study's workers use it too)."""
    from voicereward.rl.env import load_images

    if config not in _IMAGES:
        _IMAGES[config] = load_images(config)
    return _IMAGES[config]


def train_batch(job: BatchJob, progress: Any = None) -> list[RunRecord]:
    """Train a batch as one ensemble; return one record per run.

    :param job: the runs and what they need
    :param progress: a queue-like object (``put(n)``) that receives finished episode counts
    """
    from voicereward.rl.ensemble import held_out_accuracy, train_ensemble

    configs = [spec.config(job.base) for spec in job.specs]
    trainers = [
        None if spec.feedback == "none" else _Tally(job.source.trainer(spec.seed))
        for spec in job.specs
    ]
    images = {c.task.images: worker_images(c.task.images) for c in configs}
    report = _Throttled(progress)
    results = train_ensemble(configs, trainers, images, on_episodes=report, threads=job.threads)
    report.flush()
    train_inputs = {
        image_config: results[0].q_network.preprocess(torch.from_numpy(np.array(s.train.images)))
        for image_config, s in images.items()
    }
    records = []
    for keys, spec, result, trainer in zip(job.keys, job.specs, results, trainers, strict=True):
        config = result.config
        train = images[config.task.images].train
        accuracy = {
            "test": result.per_state_accuracy,
            "train": held_out_accuracy(
                result.q_network, train_inputs[config.task.images], train.labels, config.task
            ),
        }
        signs = {} if trainer is None else {"feedback_signs": trainer.counts}
        for split, key in keys.items():
            judged = dataclasses.replace(
                result,
                per_state_accuracy=accuracy[split],
                converged=is_converged(accuracy[split], config.convergence_threshold),
            )
            record = RunRecord.from_result(key, spec.trainer, judged, job.code_fingerprint)
            record.summary |= {"eval_split": split, "accuracy_by_split": accuracy, **signs}
            records.append(record)
    return records
