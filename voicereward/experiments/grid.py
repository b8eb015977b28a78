"""The paper's experiments (section 4.2) in one call: the grid, its runs, where they go.

**The grid.** Tables 4 and 5 of the paper: feedback {none, consec, prdc} x optimizer
{sgd, adam} and {none, consec} x {adagrad, adadelta}, 30 runs per setting
(:data:`PAPER_GRID`), each run a :func:`voicereward.rl.dqn.train` with Table 3's defaults and
its own seed (network, environment stream, exploration, trainer's phrase and voice draws).
Every run sees the same rendered image set (``ImageConfig`` seed 0), as the paper's 30 runs
shared one dataset.

**Feedback sources.** A :class:`FeedbackSource` holds what a trainer kind needs, computed once
in the parent process and shipped to the workers: nothing for ``oracle``; the sentiment score
of each phrase text for ``text``; the full ``audio -> ASR -> sentiment`` output (``to_reward``)
of every (voice, phrase) clip for ``voice``. The pipeline is deterministic, so computing each
clip once and reusing it is exactly what a :class:`~voicereward.rl.feedback.VoiceTrainer` does
inside one run; the clip values are also cached on disk (:func:`clip_cache_dir`) under a
hash of the pipeline's configuration (sentiment model and head file, dataset, voices, speech
settings). The run keys include a hash of the values themselves, so runs are reused only
when they would hear exactly the same feedback. The cache is not keyed by the pipeline's
code (it changes often while it is developed); a warning says when the code differs from
the code that filled the cache, and deleting the cache recomputes it.

**Runs and batches.** Runs of one optimizer are trained together by
:func:`voicereward.rl.ensemble.train_ensemble` (same results as one by one, many times faster);
batches run on a local process pool (default) or a Ray cluster. Each finished run is stored
at once in an :class:`~voicereward.experiments.store.ResultStore` under :func:`run_key`, a hash
of its full configuration; a rerun skips what is stored, so a crashed or interrupted grid
resumes where it was. Scripts that use the local backend need the usual
``if __name__ == "__main__":`` guard: its workers are spawned processes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import json
import logging
import math
import os
import queue
import threading
import time
import zlib
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from voicereward.errors import UserError
from voicereward.experiments.store import ResultStore, RunRecord
from voicereward.files import files_sha256, write_atomic
from voicereward.rl.dqn import OPTIMIZERS, DQNConfig, is_converged
from voicereward.rl.env import ImageConfig
from voicereward.rl.feedback import FEEDBACK_KINDS, TRAINER_KINDS, FeedbackTrainer

log = logging.getLogger(__name__)

PAPER_GRID: dict[str, tuple[str, ...]] = {
    "sgd": ("none", "consec", "prdc"),
    "adam": ("none", "consec", "prdc"),
    "adagrad": ("none", "consec"),
    "adadelta": ("none", "consec"),
}
"""Settings of Tables 4 and 5: the feedback schedules run with each optimizer."""

PAPER_RUNS = 30
"""Runs per setting in the paper."""

BACKENDS = ("local", "ray")

EVAL_SPLITS = ("test", "train")
"""Image splits a trained network is judged on: ``test`` (held-out images, our definition)
and ``train`` (the images it trained on; most likely the paper's). Every run is evaluated on
both, and each split's verdict is stored under its own key."""

# Modules whose code decides a run's outcome (their hash is stored with each run, for audit)
# and the voice pipeline's modules (their hash is stored with the clip cache). Named as
# modules, so a moved or renamed one fails loudly (code_fingerprint) instead of silently
# dropping out of the hash.
TRAINING_MODULES = (
    "voicereward.rl.dqn",
    "voicereward.rl.env",
    "voicereward.rl.images",
    "voicereward.rl.feedback",
    "voicereward.rl.ensemble",
    "voicereward.rl.fused_adadelta",
)
PIPELINE_MODULES = (
    "voicereward.reward.pipeline",
    "voicereward.reward.calibration",
    "voicereward.language.base",
    "voicereward.language.load",
    "voicereward.language.student",
    "voicereward.speech",
)


# --- the grid --------------------------------------------------------------------------------


class ClipsNotCached(UserError):
    """A voice trainer's clips were asked for without computing them (``--report-only``),
    and some are not in the cache: no run of that trainer can be in the store either."""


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
    """

    optimizer: str
    feedback: str
    seed: int
    episodes: int
    trainer: str
    images: ImageConfig | None = None

    @property
    def setting(self) -> tuple[str, str]:
        """(optimizer, feedback): the cell of Tables 4 and 5 this run belongs to."""
        return self.optimizer, self.feedback

    def config(self, base: DQNConfig) -> DQNConfig:
        """The run's full training configuration."""
        task = (
            base.task if self.images is None else dataclasses.replace(base.task, images=self.images)
        )
        return dataclasses.replace(
            base,
            optimizer=self.optimizer,
            feedback=self.feedback,
            seed=self.seed,
            episodes=self.episodes,
            task=task,
        )


def plan_grid(
    runs: int = PAPER_RUNS,
    episodes: int = 20_000,
    optimizers: Sequence[str] | None = None,
    feedbacks: Sequence[str] | None = None,
    trainer: str = "voice",
) -> list[RunSpec]:
    """The runs of the paper's grid, narrowed to some optimizers and schedules.

    Seeds are ``0 .. runs - 1`` in every setting, so settings differ only in what they test.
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
    specs = [
        RunSpec(optimizer, feedback, seed, episodes, "none" if feedback == "none" else trainer)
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
    fields: dict[str, Any] = {"config": asdict(config), "feedback_source": source_fingerprint}
    if eval_split != "test":
        fields["eval_split"] = eval_split
    canonical = json.dumps(fields, sort_keys=True, default=str)
    return hashlib.sha256(canonical.encode()).hexdigest()


# Runs per ensemble: big enough for the whole of one optimizer's share of the paper's grid
# (90 runs) and of the difficulty sweep (70), so each trains as one ensemble.
DEFAULT_BATCH_SIZE = 150


def split_batches(specs: Sequence[RunSpec], batch_size: int, workers: int) -> list[list[RunSpec]]:
    """Group runs of one optimizer into ensembles of at most ``batch_size`` runs.

    Each optimizer's runs are cut into equal parts, at least ``workers`` of them when there
    are that many runs, so the workers stay busy until the end. Within an optimizer the runs
    are ordered by seed first, so every batch holds each setting's share of the seeds, and
    the optimizers take turns (first batches of each, then second ones): the batches finished
    by the time of an interruption still give balanced settings of every optimizer.
    """
    if batch_size < 1:
        raise UserError("--batch-size must be at least 1")
    batches = []
    by_optimizer: dict[str, list[RunSpec]] = {}
    for spec in specs:
        by_optimizer.setdefault(spec.optimizer, []).append(spec)
    for group in by_optimizer.values():
        group = sorted(group, key=lambda s: (s.seed, FEEDBACK_KINDS.index(s.feedback)))
        parts = max(math.ceil(len(group) / batch_size), min(workers, len(group)))
        size = math.ceil(len(group) / parts)
        batches += [
            (turn, group[i : i + size]) for turn, i in enumerate(range(0, len(group), size))
        ]
    # Longest first (less idle time at the end), then taking turns; sorted() is stable.
    return [batch for _, batch in sorted(batches, key=lambda b: (-len(b[1]), b[0]))]


# --- feedback sources ------------------------------------------------------------------------


def _not_precomputed(*_: Any) -> None:
    raise RuntimeError("a clip was not precomputed; build the source with build_feedback_source")


@dataclass
class FeedbackSource:
    """What a trainer kind needs, precomputed once; makes each run's own trainer.

    :param kind: ``oracle``, ``text`` or ``voice``
    :param phrases: the feedback dataset as (text, label) pairs
    :param voices: the synthetic voices (``voice`` only)
    :param values: ``text``: phrase -> sentiment score; ``voice``: ``"voice\\ttext"`` ->
        the pipeline's feedback value, or None when the pipeline understood nothing
    :param fingerprint: what the values depend on (part of every run's key)
    :param flip_fraction: share of feedbacks whose sign is flipped (adversarial; 0: none)
    """

    kind: str
    phrases: list[tuple[str, int]] = field(default_factory=list)
    voices: list[str] = field(default_factory=list)
    values: dict[str, float | None] = field(default_factory=dict)
    fingerprint: dict[str, Any] = field(default_factory=dict)
    flip_fraction: float = 0.0

    def trainer(self, seed: int) -> FeedbackTrainer:
        """The run's trainer: the same draws as ``feedback.make_trainer(kind, seed)``, its
        signs flipped by a :class:`~voicereward.rl.feedback.SignFlipTrainer` when asked."""
        from voicereward.rl.feedback import (
            OracleTrainer,
            SignFlipTrainer,
            TextTrainer,
            VoiceTrainer,
        )

        phrases = [_Phrase(text, label) for text, label in self.phrases]
        if self.kind == "oracle":
            trainer: FeedbackTrainer = OracleTrainer()
        elif self.kind == "text":
            trainer = TextTrainer(self.values.__getitem__, phrases, seed)
        else:
            cache = {tuple(key.split("\t", 1)): value for key, value in self.values.items()}
            trainer = VoiceTrainer(
                _not_precomputed, _not_precomputed, phrases, self.voices, seed, cache
            )
        return SignFlipTrainer(trainer, self.flip_fraction, seed) if self.flip_fraction else trainer


@dataclass(frozen=True)
class _Phrase:
    text: str
    label: int


def code_fingerprint(modules: Iterable[str]) -> str:
    """Hash of the source of ``modules`` (a package: every ``.py`` file below it), each file
    with its module name. A module that cannot be found raises: a fingerprint that silently
    left out a moved file would vouch for code it never read."""
    digest = hashlib.sha256()
    for name, path in sorted(_module_files(modules)):
        digest.update(name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _module_files(modules: Iterable[str]) -> list[tuple[str, Path]]:
    files = []
    for module in modules:
        spec = importlib.util.find_spec(module)
        if spec is None or spec.origin is None or not Path(spec.origin).is_file():
            raise RuntimeError(f"code fingerprint: module {module} not found (moved or renamed?)")
        if spec.submodule_search_locations:  # a package: all of it
            folder = Path(spec.origin).parent
            for path in sorted(folder.rglob("*.py")):
                relative = path.relative_to(folder).with_suffix("").parts
                parts = relative[:-1] if relative[-1] == "__init__" else relative
                files.append((".".join((module, *parts)), path))
        else:
            files.append((module, Path(spec.origin)))
    return files


def training_code_fingerprint() -> str:
    """Hash of the modules that train and evaluate a run (stored with each run)."""
    return code_fingerprint(TRAINING_MODULES)


def clip_cache_dir() -> Path:
    """Where precomputed pipeline outputs are cached: ``$VOICEREWARD_CACHE`` or
    ``$XDG_CACHE_HOME/voicereward`` (default ``~/.cache/voicereward``), sub-folder ``clips``."""
    root = os.environ.get("VOICEREWARD_CACHE") or (
        Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "voicereward"
    )
    return Path(root) / "clips"


def _pipeline_config(
    kind: str, snr_db: float | None = None, min_confidence: float | str | None = None
) -> dict[str, Any]:
    """The configuration a trainer kind's values come from (file hashes, no model loaded).

    The speech conditions appear only when set, so the clean, ungated pipeline keeps the
    cache file and run keys it had before they were options."""
    if kind != "voice" and (snr_db is not None or min_confidence is not None):
        raise UserError("--snr and --min-confidence are speech conditions: use --trainer voice")
    if isinstance(min_confidence, str) and min_confidence != "calibrated":
        raise UserError(
            f"min_confidence is a number in 0-1, 'calibrated' or None, not {min_confidence!r}"
        )
    if kind == "oracle":
        return {"trainer": "oracle", "value": 1.0}
    from voicereward.corpora import DATASET_PATH
    from voicereward.language.base import DEFAULT_MODEL, MODEL_FILES

    config = {
        "trainer": kind,
        "sentiment": DEFAULT_MODEL,
        "sentiment_head": files_sha256([MODEL_FILES[DEFAULT_MODEL]]),
        "dataset": files_sha256([DATASET_PATH]),
    }
    if kind == "text":
        return config
    if kind == "voice":
        from voicereward.speech import tts

        speech: dict[str, Any] = {} if snr_db is None else {"snr_db": snr_db}
        if min_confidence is not None:
            speech["min_confidence"] = min_confidence
        if min_confidence == "calibrated":  # a refit changes the gate: a new cache and keys
            from voicereward.reward.calibration import CALIBRATOR_PATH

            speech["calibrator"] = files_sha256([CALIBRATOR_PATH])
        return config | {
            "pipeline": "tts.synthesize -> reward.to_reward (default ASR: whisper)",
            "voices": list(tts.DEFAULT_VOICES),
            "tts": {"rate": tts.DEFAULT_RATE, "pitch": tts.DEFAULT_PITCH},
            **speech,
        }
    raise UserError(f"unknown trainer {kind!r}; use one of {', '.join(TRAINER_KINDS)}")


def build_feedback_source(
    kind: str,
    cache_dir: Path | None = None,
    on_clip: Callable[[int, int], None] | None = None,
    compute: bool = True,
    snr_db: float | None = None,
    min_confidence: float | str | None = None,
    flip_fraction: float = 0.0,
) -> FeedbackSource:
    """Precompute a trainer kind's feedback values (voice: every clip, cached on disk).

    The source's fingerprint (part of every run key) is the pipeline's configuration plus a
    hash of the values themselves, so runs are reused exactly when they would hear the same
    feedback.

    :param kind: ``oracle``, ``text`` or ``voice``
    :param cache_dir: clip cache folder (default :func:`clip_cache_dir`)
    :param on_clip: progress, called with (clips done, clips in all) while computing clips
    :param compute: ``False``: use cached clips only, raise if some are missing
    :param snr_db: voice: mix white noise into every clip at this SNR (``None``: clean). Each
        clip gets its own fixed noise (seeded by voice, phrase and SNR), so a clip drawn twice
        sounds the same, as in the clean pipeline
    :param min_confidence: voice: the pipeline's confidence gate (``VoiceFeedback``'s
        ``min_confidence``): below it no feedback is given; ``"calibrated"``: the committed
        calibrator's confidence and threshold (its file hash joins the configuration)
    :param flip_fraction: flip the sign of this share of feedbacks (an adversarial trainer)
    """
    if not 0.0 <= flip_fraction <= 1.0:
        raise UserError(f"--flip-fraction is a share in [0, 1], got {flip_fraction}")
    config = _pipeline_config(kind, snr_db, min_confidence)
    flip = {"flip_fraction": flip_fraction} if flip_fraction else {}
    if kind == "oracle":
        return FeedbackSource("oracle", fingerprint=config | flip, flip_fraction=flip_fraction)
    from voicereward.corpora import load_dataset

    phrases = [(p.text, p.label) for p in load_dataset()]
    if kind == "text":
        from voicereward.language import load_sentiment

        texts = sorted({text for text, _ in phrases})
        scores = load_sentiment().score_batch(texts)
        values = dict(zip(texts, (float(v) for v in scores), strict=True))
        voices = []
    else:
        voices = config["voices"]
        cache = cache_dir or clip_cache_dir()
        values = _clip_values(phrases, config, cache, on_clip, compute)
        if all(v is None for v in values.values()):
            raise UserError(
                "the voice pipeline understood none of the clips (no feedback at all); check "
                "`voicereward reward` on a clip, or use --trainer text or oracle"
            )
    values_hash = hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()
    fingerprint = config | {"values": values_hash} | flip
    return FeedbackSource(kind, phrases, voices, values, fingerprint, flip_fraction)


def _clip_values(
    phrases: list[tuple[str, int]],
    config: dict[str, Any],
    cache_dir: Path,
    on_clip: Callable[[int, int], None] | None,
    compute: bool,
) -> dict[str, float | None]:
    """Every (voice, phrase) clip through tts.synthesize -> reward.to_reward, once.

    The cache file is named by a hash of the pipeline's configuration; it also records a
    hash of the pipeline's code, and a warning is logged when that code has changed since
    (delete the cache to recompute).
    """
    from voicereward.speech import tts

    digest = hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]
    cache_path = cache_dir / f"{digest}.json"
    code = code_fingerprint(PIPELINE_MODULES)
    cached: dict[str, Any] = {"values": {}, "pipeline_code": code}
    if cache_path.is_file():
        cached = json.loads(cache_path.read_text())
        if cached.get("pipeline_code") != code:
            log.warning(
                "the clip cache %s was computed by other pipeline code; delete it to recompute",
                cache_path,
            )
    values = cached["values"]
    wanted = [f"{voice}\t{text}" for voice in config["voices"] for text, _ in phrases]
    missing = [key for key in wanted if key not in values]
    if missing and not compute:
        raise ClipsNotCached(
            f"{len(missing)} voice clips are not in the cache {cache_path}; "
            "run the experiment without --report-only to compute them"
        )
    if missing:
        from voicereward.reward.pipeline import to_reward
        from voicereward.speech.audio import SAMPLE_RATE, add_noise

        snr_db, gate = config.get("snr_db"), config.get("min_confidence")
        # No gate means the trainer always answers, as in the committed grids (the library's
        # default now abstains below its calibrated confidence).
        options = {"min_confidence": gate}
        for done, key in enumerate(missing, 1):
            voice, text = key.split("\t", 1)
            audio = tts.synthesize(text, voice)
            if snr_db is not None:  # a stable per-clip noise seed (str hash() is not)
                audio = add_noise(audio, snr_db, zlib.crc32(f"{key}\t{snr_db:g}".encode()))
            value = to_reward(audio, SAMPLE_RATE, **options)
            values[key] = None if value is None else float(value)
            if done % 20 == 0 or done == len(missing):  # keep progress if interrupted
                payload = {"config": config, "pipeline_code": cached["pipeline_code"]}
                _write_json_atomic(cache_path, payload | {"values": values})
            if on_clip is not None:
                on_clip(done, len(missing))
    return {key: values[key] for key in wanted}


def _write_json_atomic(path: Path, payload: Any) -> None:
    write_atomic(path, json.dumps(payload, indent=1, sort_keys=True))


# --- one batch: what a worker does -----------------------------------------------------------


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


def _worker_images(config: ImageConfig) -> Any:
    """A worker's images of one configuration, loaded once per process: a sweep's batches
    each need every nuisance level, more banks than the renderer's own cache keeps."""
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
    images = {c.task.images: _worker_images(c.task.images) for c in configs}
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


# --- backends --------------------------------------------------------------------------------


class _Progress:
    """The queue interface ``train_batch`` reports to, calling back at once (one process)."""

    def __init__(self, on_episodes: Callable[[int], None]) -> None:
        self.put = on_episodes


def _run_in_process(jobs: list[BatchJob], on_records: Callable, on_episodes: Callable) -> None:
    """One worker: the batches one after another in this process. Starting a pool costs
    each spawned process the imports of torch and the project (seconds), for nothing."""
    for job in jobs:
        on_records(train_batch(job, _Progress(on_episodes)))


def _run_local(
    jobs: list[BatchJob], workers: int, on_records: Callable, on_episodes: Callable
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
        pending = {pool.submit(train_batch, job, progress) for job in jobs}
        while pending:
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            _drain(progress, on_episodes)
            for future in done:
                on_records(future.result())
        _drain(progress, on_episodes)


def _run_ray(
    jobs: list[BatchJob], address: str | None, on_records: Callable, on_episodes: Callable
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
        task = ray.remote(num_cpus=1)(train_batch)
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


# --- the whole experiment --------------------------------------------------------------------


@dataclass
class ExperimentRun:
    """What :func:`run_experiment` did: the grid's records, and how many it computed now."""

    specs: list[RunSpec]
    keys: list[str]
    records: list[RunRecord]
    computed: int
    reused: int
    seconds: float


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

    Every trained run is judged on both :data:`EVAL_SPLITS` and stored once per split; the
    records returned are those of ``eval_split``.

    :param specs: the grid (:func:`plan_grid`)
    :param store: where finished runs go, one transaction each, as they finish
    :param base: hyperparameters shared by every run (default: Table 3)
    :param backend: ``local`` (process pool) or ``ray``
    :param workers: local processes (default: one per two cores); each trains with
        ``cores // workers`` torch threads. On 2 cores one process with two threads trained
        the grid faster than two one-thread processes, which compete for the shared cache
    :param batch_size: at most this many runs per ensemble (default
        :data:`DEFAULT_BATCH_SIZE`; per-run cost falls with the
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
            _run_in_process(jobs, on_records, on_episodes)
        elif backend == "local":
            _run_local(jobs, workers, on_records, on_episodes)
        else:
            _run_ray(jobs, address, on_records, on_episodes)
    records = store.get(keys)
    return ExperimentRun(
        list(specs),
        keys,
        records,
        computed=len(todo),
        reused=len(specs) - len(todo),
        seconds=time.perf_counter() - started,
    )
