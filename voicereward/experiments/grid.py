"""The paper's grid (section 4.2): which runs, under which configuration, stored under which key.

**The grid.** Tables 4 and 5 of the paper: feedback {none, consec, prdc} x optimizer
{sgd, adam} and {none, consec} x {adagrad, adadelta}, 30 runs per setting
(:data:`PAPER_GRID`), each run a :func:`voicereward.rl.dqn.train` with Table 3's defaults and
its own seed (network, environment stream, exploration, trainer's phrase and voice draws).
Every run sees the same rendered image set (``ImageConfig`` seed 0), as the paper's 30 runs
shared one dataset.

**Run keys.** Each run is stored under :func:`run_key`, a hash of its full configuration and
of its feedback source's fingerprint (:mod:`~voicereward.experiments.sources`); a rerun skips
what is stored, so a crashed or interrupted grid resumes where it was. The keys of the
committed results are pinned by ``tests/test_run_keys.py``.

**Batches.** Runs of one optimizer are grouped into ensembles (:func:`split_batches`), each
trained as one by :mod:`~voicereward.experiments.batch`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from voicereward.errors import UserError
from voicereward.rl.dqn import OPTIMIZERS, DQNConfig
from voicereward.rl.env import ImageConfig
from voicereward.rl.feedback import FEEDBACK_KINDS, TRAINER_KINDS

PAPER_GRID: dict[str, tuple[str, ...]] = {
    "sgd": ("none", "consec", "prdc"),
    "adam": ("none", "consec", "prdc"),
    "adagrad": ("none", "consec"),
    "adadelta": ("none", "consec"),
}
"""Settings of Tables 4 and 5: the feedback schedules run with each optimizer."""

PAPER_RUNS = 30
"""Runs per setting in the paper."""

EVAL_SPLITS = ("test", "train")
"""Image splits a trained network is judged on: ``test`` (held-out images, our definition)
and ``train`` (the images it trained on; most likely the paper's). Every run is evaluated on
both, and each split's verdict is stored under its own key."""


@dataclass(frozen=True)
class RunSpec:
    """One run of the grid.

    :param optimizer: one of :data:`voicereward.rl.dqn.OPTIMIZERS`
    :param feedback: schedule ``none``, ``consec`` or ``prdc``
    :param seed: the run's seed
    :param episodes: training episodes
    :param trainer: who gives feedback (``oracle``, ``text``, ``voice``); recorded as
        ``none`` for the baseline, which hears nobody
    :param images: the run's images, when not the base configuration's (e.g. one nuisance
        level of a difficulty sweep)
    :param learning_rate: the optimizer's rate, when not the base configuration's (Table 3's
        0.001). ``None`` keeps the base's, and so the run keys the grids had before rates
        could be chosen
    """

    optimizer: str
    feedback: str
    seed: int
    episodes: int
    trainer: str
    images: ImageConfig | None = None
    learning_rate: float | None = None

    @property
    def setting(self) -> tuple[str, str]:
        """(optimizer, feedback): the cell of Tables 4 and 5 this run belongs to."""
        return self.optimizer, self.feedback

    def config(self, base: DQNConfig) -> DQNConfig:
        """The run's full training configuration."""
        task = (
            base.task if self.images is None else dataclasses.replace(base.task, images=self.images)
        )
        rate = base.learning_rate if self.learning_rate is None else self.learning_rate
        return dataclasses.replace(
            base,
            optimizer=self.optimizer,
            feedback=self.feedback,
            seed=self.seed,
            episodes=self.episodes,
            task=task,
            learning_rate=rate,
        )


def plan_grid(
    runs: int = PAPER_RUNS,
    episodes: int = 20_000,
    optimizers: Sequence[str] | None = None,
    feedbacks: Sequence[str] | None = None,
    trainer: str = "voice",
    learning_rates: Mapping[str, float] | None = None,
) -> list[RunSpec]:
    """The runs of the paper's grid, narrowed to some optimizers and schedules.

    Seeds are ``0 .. runs - 1`` in every setting, so settings differ only in what they test.

    :param learning_rates: ``{optimizer: rate}`` overrides of the base configuration's rate
        (Table 3: 0.001 for every optimizer); the key ``"*"`` stands for every optimizer
        not named. Torch's ``Adadelta(lr=...)`` multiplies Zeiler's update, which has no
        rate (1.0 is his formulation; 0.001 is Table 3's text read literally).
    """
    optimizers = list(optimizers or PAPER_GRID)
    feedbacks = list(feedbacks or FEEDBACK_KINDS)
    for name in optimizers:
        if name not in OPTIMIZERS:
            raise UserError(f"unknown optimizer {name!r}; use some of {', '.join(OPTIMIZERS)}")
    for name in feedbacks:
        if name not in FEEDBACK_KINDS:
            raise UserError(f"unknown feedback {name!r}; use some of {', '.join(FEEDBACK_KINDS)}")
    if trainer not in TRAINER_KINDS:
        raise UserError(f"unknown trainer {trainer!r}; use one of {', '.join(TRAINER_KINDS)}")
    if runs < 1 or episodes < 1:
        raise UserError("--runs and --episodes must be at least 1")
    rates = check_learning_rates(learning_rates or {})
    specs = [
        RunSpec(
            optimizer,
            feedback,
            seed,
            episodes,
            "none" if feedback == "none" else trainer,
            learning_rate=rates.get(optimizer, rates.get("*")),
        )
        for optimizer in optimizers
        for feedback in PAPER_GRID[optimizer]
        if feedback in feedbacks
        for seed in range(runs)
    ]
    if not specs:
        raise UserError(
            "that selection has no setting of the paper's grid (Prdc-VF was only run with "
            "sgd and adam)"
        )
    return specs


def check_learning_rates(rates: Mapping[str, float]) -> dict[str, float]:
    """``rates`` as a plain dict, each key an optimizer or ``"*"`` and each rate finite and
    positive (a :class:`UserError` otherwise)."""
    for name, rate in rates.items():
        if name != "*" and name not in OPTIMIZERS:
            raise UserError(f"unknown optimizer {name!r} in the learning rates")
        if not (isinstance(rate, int | float) and math.isfinite(rate) and rate > 0):
            raise UserError(f"a learning rate is a positive finite number, not {rate!r}")
    return {name: float(rate) for name, rate in rates.items()}


def base_config(
    nuisance: float | None = None,
    images: str | None = None,
    train_images: int = 200,
    test_images: int = 100,
    threshold: float = 0.95,
) -> DQNConfig:
    """Table 3's configuration under an experiment's task conditions.

    :param nuisance: rendered images' nuisance level in [0, 1] (default: ``ImageConfig``'s)
    :param images: a folder of real images (one sub-folder per state) instead of rendered ones
    :param train_images: rendered training images per state
    :param test_images: rendered held-out images per state
    :param threshold: share of each state's images that must get the optimal action
    """
    from voicereward.rl.env import TableTaskConfig

    if images is not None and nuisance is not None:
        raise UserError("--nuisance varies rendered images; leave it out with --images")
    if nuisance is not None and not 0.0 <= nuisance <= 1.0:
        raise UserError(f"--nuisance lies in [0, 1], got {nuisance}")
    if not 0.0 < threshold <= 1.0:
        raise UserError(f"--threshold is a share in (0, 1], got {threshold}")
    if train_images < 1 or test_images < 1:
        raise UserError("--train-images and --test-images must be at least 1")
    image_config = ImageConfig(
        folder=images, train_per_class=train_images, test_per_class=test_images
    )
    if nuisance is not None:
        image_config = dataclasses.replace(image_config, nuisance=nuisance)
    return DQNConfig(convergence_threshold=threshold, task=TableTaskConfig(images=image_config))


def run_key(config: DQNConfig, source_fingerprint: dict[str, Any], eval_split: str = "test") -> str:
    """SHA-256 of a run's full configuration: every DQNConfig field (task, images, network,
    convergence threshold included), the feedback source's fingerprint (trainer kind,
    pipeline, speech conditions) and the split the verdict is judged on (``test`` adds
    nothing, so stores made before the split was an option keep their keys)."""
    if eval_split not in EVAL_SPLITS:
        raise UserError(f"unknown eval split {eval_split!r}; use one of {', '.join(EVAL_SPLITS)}")
    config_fields = asdict(config)
    # The task's reward mode came after the committed runs: its default ("table1", the
    # paper's task, which those runs trained on) stays out of the hash, so their keys hold.
    if config_fields["task"].get("reward_mode") == "table1":
        del config_fields["task"]["reward_mode"]
    fields: dict[str, Any] = {"config": config_fields, "feedback_source": source_fingerprint}
    if eval_split != "test":
        fields["eval_split"] = eval_split
    canonical = json.dumps(fields, sort_keys=True, default=str)
    return hashlib.sha256(canonical.encode()).hexdigest()


def grid_keys(
    specs: Sequence[RunSpec],
    base: DQNConfig,
    fingerprint: dict[str, Any],
    eval_split: str = "test",
) -> list[str]:
    """Each run's store key for the verdict on ``eval_split``. A baseline run hears nobody:
    its key leaves the trainer out, so grids with different trainer kinds share their
    baseline runs."""
    return [
        run_key(
            spec.config(base),
            {"trainer": "none"} if spec.trainer == "none" else fingerprint,
            eval_split,
        )
        for spec in specs
    ]


# Runs per ensemble: big enough for the whole of one optimizer's share of the paper's grid
# (90 runs) and of the difficulty sweep (70), so each trains as one ensemble.
DEFAULT_BATCH_SIZE = 150


def split_batches(specs: Sequence[RunSpec], batch_size: int, workers: int) -> list[list[RunSpec]]:
    """Group runs of one optimizer (and rate) into ensembles of at most ``batch_size`` runs.

    Each optimizer's runs are cut into equal parts, at least ``workers`` of them when there
    are that many runs, so the workers stay busy until the end. Within an optimizer the runs
    are ordered by seed first, so every batch holds each setting's share of the seeds, and
    the optimizers take turns (first batches of each, then second ones): the batches finished
    by the time of an interruption still give balanced settings of every optimizer.
    """
    if batch_size < 1:
        raise UserError("--batch-size must be at least 1")
    batches = []
    by_optimizer: dict[tuple[str, float | None], list[RunSpec]] = {}
    for spec in specs:  # an ensemble steps all its runs with one optimizer at one rate
        by_optimizer.setdefault((spec.optimizer, spec.learning_rate), []).append(spec)
    for group in by_optimizer.values():
        group = sorted(group, key=lambda s: (s.seed, FEEDBACK_KINDS.index(s.feedback)))
        parts = max(math.ceil(len(group) / batch_size), min(workers, len(group)))
        size = math.ceil(len(group) / parts)
        batches += [
            (turn, group[i : i + size]) for turn, i in enumerate(range(0, len(group), size))
        ]
    # Longest first (less idle time at the end), then taking turns; sorted() is stable.
    return [batch for _, batch in sorted(batches, key=lambda b: (-len(b[1]), b[0]))]
