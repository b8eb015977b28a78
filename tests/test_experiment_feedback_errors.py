"""The feedback-error comparison: trainers that err in known ways, their errors counted."""

from voicereward.experiments.feedback_errors import (
    BASELINE,
    TRAINER_CONDITIONS,
    TrainerCondition,
    run_feedback_errors,
    summarise_conditions,
    write_feedback_errors_report,
)
from voicereward.experiments.grid import base_config
from voicereward.experiments.sources import build_feedback_source
from voicereward.experiments.store import ResultStore

TINY = base_config(None, None, 3, 2)
CONDITIONS = (
    TrainerCondition("oracle", "oracle"),
    TrainerCondition("always flipped", "oracle", flip_fraction=1.0),
)


def test_the_conditions_are_the_issues_trainers_with_distinct_keys():
    names = [c.name for c in TRAINER_CONDITIONS]
    assert len(names) == 6 and len(set(names)) == 6
    fingerprints = [
        build_feedback_source("oracle", flip_fraction=c.flip_fraction).fingerprint
        for c in TRAINER_CONDITIONS
        if c.kind == "oracle"
    ]
    assert len({str(f) for f in fingerprints}) == 3


def test_wrong_sign_feedbacks_are_counted_per_trainer_and_runs_are_reused(tmp_path):
    with ResultStore(tmp_path / "runs.sqlite") as store:
        records, trained = run_feedback_errors(
            store, TINY, CONDITIONS, runs=2, episodes=8, optimizers=("adam",), workers=1
        )
        assert trained == 6 and list(records) == [BASELINE, "oracle", "always flipped"]
        again, retrained = run_feedback_errors(
            store, TINY, CONDITIONS, runs=2, episodes=8, optimizers=("adam",), compute=False
        )
        assert retrained == 0 and {k: len(v) for k, v in again.items()} == {k: 2 for k in records}
    rows = {row["condition"]: row for row in summarise_conditions(records)}
    assert rows["oracle"]["wrong_sign_per_run"] == 0
    assert rows["oracle"]["feedback_signs"]["right_sign"] == 2 * 8  # consec: every episode
    assert rows["always flipped"]["wrong_sign_per_run"] == 8
    assert rows["always flipped"]["feedback_signs"]["wrong_sign"] == 16
    assert "vs_baseline" in rows["oracle"] and "vs_baseline" not in rows[BASELINE]
    report = write_feedback_errors_report(records, tmp_path / "out", {"runs": "2"})
    text = report.read_text()
    assert "| always flipped | adam |" in text and "| 16 |" in text
    assert len(list((tmp_path / "out" / "runs").glob("*.json"))) == 6
    assert (tmp_path / "out" / "conditions.png").stat().st_size > 10_000


def test_a_partly_run_comparison_reports_the_trainers_not_run_yet(tmp_path, monkeypatch):
    monkeypatch.setenv("VOICEREWARD_CACHE", str(tmp_path / "empty-cache"))
    conditions = (*CONDITIONS, TrainerCondition("voice, 10 dB", "voice", snr_db=10.0))
    with ResultStore(tmp_path / "runs.sqlite") as store:
        run_feedback_errors(
            store, TINY, CONDITIONS, runs=2, episodes=8, optimizers=("adam",), workers=1
        )
        # the voice trainer's clips were never computed, so none of its runs can be stored
        records, _ = run_feedback_errors(
            store, TINY, conditions, runs=2, episodes=8, optimizers=("adam",), compute=False
        )
    assert {k: len(v) for k, v in records.items()} == {
        BASELINE: 2,
        "oracle": 2,
        "always flipped": 2,
        "voice, 10 dB": 0,
    }
    text = write_feedback_errors_report(records, tmp_path / "out", {}, missing=2).read_text()
    assert "**not run yet**: voice, 10 dB" in text and "(**2 missing**)" in text


def test_the_report_of_an_empty_store_is_written_not_a_crash(tmp_path):
    """``experiment feedback-errors --report-only`` before any run: nothing stored yet."""
    with ResultStore(tmp_path / "runs.sqlite") as store:
        records, computed = run_feedback_errors(
            store, TINY, CONDITIONS, runs=2, episodes=8, optimizers=("adam",), compute=False
        )
    assert computed == 0 and all(not runs for runs in records.values())
    report = write_feedback_errors_report(records, tmp_path / "out", {}, missing=6)
    assert "**not run yet**" in report.read_text()
    assert (tmp_path / "out" / "conditions.png").is_file()
