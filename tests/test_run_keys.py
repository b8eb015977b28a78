"""The committed results' run keys are the keys today's code gives the same runs.

A run key (:func:`voicereward.experiments.grid.run_key`) hashes a run's whole configuration
and its feedback source's fingerprint; the store finds a run by it, so a key that changed
silently would retrain (or, worse, never find) every committed run. Each grid below is
planned as the command that made it planned it (the commands are in the results' README.md
and report.md headers; defaults of ``voicereward experiment``: 30 runs, 20,000 episodes,
200 training and 100 held-out images per state, threshold 0.95), and every committed run's
key under ``eval/results/<grid>/runs/`` must be the one planned for that run (same
optimizer, schedule, seed, nuisance and trainer condition), and no run may be missing.

Checked: every run of ``difficulty-sweep`` (280, baseline); the baseline runs of
``full-grid`` (120), ``paper-matched`` (120) and ``runs3-episodes2000`` (12); the baseline
(60) and the three oracle trainers (exact, 10% and 30% of signs flipped: 60 each) of
``feedback-errors``. Not checked: the voice trainers' runs (the rest of those grids). Their
keys hold a hash of every clip's pipeline output, which takes the speech pipeline over
hundreds of clips (minutes), and the committed runs heard sentiment weights and calibrators
since replaced, so today's keys differ from theirs by design (see those READMEs). No
committed grid used the text trainer.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from voicereward.experiments.feedback_errors import BASELINE, TRAINER_CONDITIONS
from voicereward.experiments.grid import RunSpec, base_config, grid_keys, plan_grid
from voicereward.experiments.sources import build_feedback_source
from voicereward.experiments.sweep import plan_sweep
from voicereward.rl.dqn import DQNConfig

RESULTS = Path(__file__).parents[1] / "eval" / "results"

# A baseline run hears nobody: its key leaves the trainer's fingerprint out (grid_keys), so
# the voice grids' baselines need no clip values. Passing this one for them shows it.
NO_SOURCE: dict[str, Any] = {"trainer": "voice: not part of a baseline run's key"}

Identity = tuple[str | None, str, str, int, float]
"""What tells the runs of one committed grid apart: (trainer condition, optimizer,
feedback schedule, seed, nuisance)."""


def committed(grid: str, wanted: set[str | None] | None = None) -> dict[Identity, str]:
    """Each committed run's identity -> its key; ``wanted``: only these conditions (the
    feedback-error study's trainers) or, for the other grids, trainers (``{"none"}``)."""
    keys: dict[Identity, str] = {}
    for path in sorted((RESULTS / grid / "runs").glob("*.json")):
        run = json.loads(path.read_text())
        tag = run.get("condition", run["trainer"])
        if wanted is not None and tag not in wanted:
            continue
        identity = (
            run.get("condition"),
            run["optimizer"],
            run["feedback"],
            run["seed"],
            run["summary"]["config"]["task"]["images"]["nuisance"],
        )
        assert identity not in keys, f"{path.name}: two committed runs of {identity}"
        keys[identity] = run["key"]
    return keys


def planned(
    specs: list[RunSpec],
    base: DQNConfig,
    fingerprint: dict[str, Any],
    eval_split: str,
    condition: str | None = None,
) -> dict[Identity, str]:
    """Each planned run's identity -> the key today's code gives it."""
    keys = grid_keys(specs, base, fingerprint, eval_split)
    return {
        (condition, s.optimizer, s.feedback, s.seed, s.config(base).task.images.nuisance): key
        for s, key in zip(specs, keys, strict=True)
    }


def baselines(specs: list[RunSpec]) -> list[RunSpec]:
    return [spec for spec in specs if spec.feedback == "none"]


def sweep() -> dict[Identity, str]:
    # voicereward experiment sweep (defaults): 7 levels x 4 optimizers x 10 runs, held-out
    fingerprint = build_feedback_source("oracle").fingerprint
    return planned(plan_sweep(), DQNConfig(), fingerprint, "test")


def full_grid() -> dict[Identity, str]:
    # voicereward experiment (defaults: nuisance 0.5, judged on the held-out images)
    return planned(baselines(plan_grid()), base_config(), NO_SOURCE, "test")


def runs3_episodes2000() -> dict[Identity, str]:
    # voicereward experiment --runs 3 --episodes 2000
    return planned(baselines(plan_grid(3, 2000)), base_config(), NO_SOURCE, "test")


def paper_matched() -> dict[Identity, str]:
    # voicereward experiment --nuisance 0.2 --eval-split train
    return planned(baselines(plan_grid()), base_config(0.2), NO_SOURCE, "train")


FEEDBACK_ERRORS_ORACLES = [c for c in TRAINER_CONDITIONS if c.kind == "oracle"]


def feedback_errors() -> dict[Identity, str]:
    # voicereward experiment feedback-errors --nuisance 0.2 --eval-split train: adam and sgd,
    # 30 runs of 20,000 episodes, the baseline and Consec-VF per trainer (run_feedback_errors)
    base, optimizers = base_config(0.2), ("adam", "sgd")
    oracle = build_feedback_source("oracle").fingerprint
    specs = plan_grid(30, 20_000, optimizers, ["none"], "oracle")
    keys = planned(specs, base, oracle, "train", BASELINE)
    for condition in FEEDBACK_ERRORS_ORACLES:
        specs = plan_grid(30, 20_000, optimizers, ["consec"], condition.kind)
        keys |= planned(specs, base, condition.source().fingerprint, "train", condition.name)
    return keys


@pytest.mark.parametrize(
    ("grid", "plan", "wanted", "runs"),
    [
        ("difficulty-sweep", sweep, None, 280),
        ("full-grid", full_grid, {"none"}, 120),
        ("paper-matched", paper_matched, {"none"}, 120),
        ("runs3-episodes2000", runs3_episodes2000, {"none"}, 12),
        (
            "feedback-errors",
            feedback_errors,
            {BASELINE, *(c.name for c in FEEDBACK_ERRORS_ORACLES)},
            60 + 3 * 60,
        ),
    ],
)
def test_committed_run_keys_are_unchanged(grid, plan, wanted, runs):
    stored = committed(grid, wanted)
    assert len(stored) == runs, f"{grid}: {len(stored)} committed runs, expected {runs}"
    expected = plan()
    assert len(expected) == runs
    changed = sorted(
        str(identity) for identity in stored if stored[identity] != expected.get(identity)
    )
    assert not changed, f"{grid}: {len(changed)} run keys changed, e.g. {changed[:3]}"
