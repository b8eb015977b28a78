"""The paper's experiments and ours: the 30-run grid of Tables 4 and 5, the difficulty
sweep (:mod:`~.sweep`), the feedback-error study (:mod:`~.feedback_errors`). Runs are
planned (:mod:`~.grid`), hear a precomputed feedback source (:mod:`~.sources`, voice clips
cached by :mod:`~.clips`), are trained in batches (:mod:`~.batch`) on local processes or
Ray (:mod:`~.backends`) by :func:`run_experiment` (:mod:`~.run`), stored under their run key
(:mod:`~.store`, with the code's fingerprint, :mod:`~.fingerprint`) and reported with
intervals and tests (:mod:`~.report`).

Each module imports only modules before it in this order (no import circles): ``children``,
``fingerprint``, ``store``, ``grid``, ``clips``, ``sources``, ``batch``, ``backends``, ``run``,
``report``, ``sweep``, ``feedback_errors``.

The names below are the grid's API (``from voicereward import experiments``)."""

from voicereward.experiments.backends import BACKENDS
from voicereward.experiments.clips import ClipsNotCached
from voicereward.experiments.fingerprint import code_fingerprint, training_code_fingerprint
from voicereward.experiments.grid import (
    DEFAULT_BATCH_SIZE,
    EVAL_SPLITS,
    PAPER_GRID,
    PAPER_RUNS,
    RunSpec,
    base_config,
    grid_keys,
    plan_grid,
    run_key,
)
from voicereward.experiments.run import ExperimentRun, run_experiment
from voicereward.experiments.sources import FeedbackSource, build_feedback_source

__all__ = [
    "BACKENDS",
    "DEFAULT_BATCH_SIZE",
    "EVAL_SPLITS",
    "PAPER_GRID",
    "PAPER_RUNS",
    "ClipsNotCached",
    "ExperimentRun",
    "FeedbackSource",
    "RunSpec",
    "base_config",
    "build_feedback_source",
    "code_fingerprint",
    "grid_keys",
    "plan_grid",
    "run_experiment",
    "run_key",
    "training_code_fingerprint",
]
