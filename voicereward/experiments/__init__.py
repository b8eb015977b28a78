"""The paper's experiments and ours: the 30-run grid of Tables 4 and 5, the difficulty
sweep (:mod:`~.sweep`), the feedback-error study (:mod:`~.feedback_errors`). Runs are
planned, trained in batches on local processes or Ray, stored under their run key
(:mod:`~.store`) and reported with intervals and tests (:mod:`~.report`).

The names below are the grid's API (``from voicereward import experiments``)."""

from voicereward.experiments.grid import (
    BACKENDS,
    DEFAULT_BATCH_SIZE,
    EVAL_SPLITS,
    PAPER_GRID,
    PAPER_RUNS,
    ClipsNotCached,
    ExperimentRun,
    FeedbackSource,
    RunSpec,
    base_config,
    build_feedback_source,
    code_fingerprint,
    grid_keys,
    plan_grid,
    run_experiment,
    run_key,
    training_code_fingerprint,
)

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
