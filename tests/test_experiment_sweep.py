"""The difficulty sweep: its plan, its table on a tiny configuration, the paper-matched choice."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from voicereward.cli import main
from voicereward.errors import UserError
from voicereward.experiments.grid import base_config
from voicereward.experiments.store import ResultStore, RunRecord
from voicereward.experiments.sweep import (
    PAPER_BASELINE,
    conditions,
    nuisance_of,
    paper_distance,
    paper_matched,
    plan_sweep,
    run_sweep,
    sweep_table,
)

TINY = base_config(None, None, 3, 2)
OPTIMIZERS = tuple(PAPER_BASELINE)


def fixture(optimizer: str, nuisance: float, seed: int, converged: bool) -> RunRecord:
    """A stored baseline run (not trained)."""
    config = {"task": {"images": {"nuisance": nuisance}}}
    return RunRecord(
        key=f"{optimizer}-{nuisance}-{seed}-{converged}",
        optimizer=optimizer,
        feedback="none",
        trainer="none",
        seed=seed,
        episodes=4,
        converged=converged,
        summary={"config": config},
        episode_losses=np.zeros(4, dtype=np.float32),
        code_fingerprint="abc",
    )


def test_the_sweep_plans_every_optimizer_at_every_level():
    specs = plan_sweep((0.3, 0.0, 0.3), runs=2, episodes=5, base=TINY)
    assert len(specs) == 2 * 4 * 2  # repeated levels count once
    assert {s.images.nuisance for s in specs} == {0.0, 0.3}
    assert {s.feedback for s in specs} == {"none"} and {s.trainer for s in specs} == {"none"}
    assert all(s.images.train_per_class == 3 for s in specs)
    with pytest.raises(UserError, match="nuisance levels"):
        plan_sweep((0.5, 2.0), base=TINY)


def test_the_distance_to_the_paper_and_the_matched_condition():
    assert paper_distance(PAPER_BASELINE) == 0.0
    assert paper_distance({"sgd": 0.8, "adam": 0.73}) is None  # not all four optimizers
    assert paper_distance({o: 0.0 for o in OPTIMIZERS}) == pytest.approx(
        0.8**2 + 0.73**2 + 0.43**2 + 0.63**2
    )
    # Level 0.1 converges 1 of 2 runs everywhere (distance 0.1263), level 0.0 always,
    # level 1.0 never; the held-out and the training split tie at 0.1 (same records).
    records = [
        fixture(o, level, seed, converged)
        for o in OPTIMIZERS
        for level, verdicts in [(0.0, (1, 1)), (0.1, (1, 0)), (1.0, (0, 0))]
        for seed, converged in enumerate(verdicts)
    ]
    cells = sweep_table({"test": records, "train": records})
    assert len(cells) == 3 * 2 * 4
    best = paper_matched(cells)
    assert (best["nuisance"], best["eval_split"]) == (0.1, "test")
    assert best["distance"] == pytest.approx(sum((0.5 - p) ** 2 for p in PAPER_BASELINE.values()))
    assert [(r["nuisance"], r["eval_split"]) for r in conditions(cells)][:2] == [
        (0.1, "test"),
        (0.1, "train"),
    ]


def test_the_sweep_table_on_a_tiny_configuration(tmp_path):
    specs = plan_sweep((0.0, 1.0), runs=2, episodes=6, base=TINY)
    with ResultStore(tmp_path / "runs.sqlite") as store:
        records, computed = run_sweep(specs, store, TINY, workers=1)
        assert computed == 16
        again, recomputed = run_sweep(specs, store, TINY, workers=1)
        assert recomputed == 0
    assert {split: len(r) for split, r in records.items()} == {"test": 16, "train": 16}
    cells = sweep_table(records)
    assert [(c.nuisance, c.eval_split) for c in cells[::4]] == [
        (0.0, "test"),
        (0.0, "train"),
        (1.0, "test"),
        (1.0, "train"),
    ]
    for cell in cells:
        runs = [
            r
            for r in records[cell.eval_split]
            if r.optimizer == cell.optimizer and nuisance_of(r) == cell.nuisance
        ]
        assert cell.runs == 2 and cell.converged == sum(r.converged for r in runs)
        for run in runs:  # each split's verdict is its own accuracy against the threshold
            accuracy = run.summary["accuracy_by_split"][cell.eval_split]
            assert run.converged == all(v >= 0.95 for v in accuracy.values())
    assert paper_matched(cells) is not None


def test_cli_sweep_writes_the_report_and_figure(tmp_path):
    out = tmp_path / "sweep"
    args = ["experiment", "sweep", "--levels", "0,0.5", "--runs", "1", "--episodes", "4"]
    args += ["--train-images", "3", "--test-images", "2", "--workers", "1", "--out", str(out)]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert "nuisance 0.5 on test: distance to the paper" in result.output
    report = (out / "report.md").read_text()
    assert report.count(" 1/1 (") + report.count(" 0/1 (") == 2 * 2 * 4  # one cell per run
    assert "(best)" in report and "training images" in report
    assert (out / "sweep.png").stat().st_size > 0
    assert len(json.loads((out / "sweep.json").read_text())["cells"]) == 2 * 2 * 4
    assert len(list((out / "runs").glob("*.json"))) == 2 * 4
    again = CliRunner().invoke(main, [*args, "--report-only"])
    assert again.exit_code == 0 and "not stored" not in again.output
    bad = CliRunner().invoke(main, ["experiment", "sweep", "--levels", "0,x"])
    assert bad.exit_code == 2
