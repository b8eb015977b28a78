"""``voicereward session export``: a live session folder's utterances as a manifest that
``voicereward eval`` reads, labelled by the task's outcome the session now logs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from live_helpers import SMALL, ScriptedListener, wait_for, wav_bytes

from voicereward.cli.recordings import export_command, session_group
from voicereward.errors import UserError
from voicereward.live.export import export_session
from voicereward.live.record import SessionRecord
from voicereward.live.session import LiveOptions, LiveSession
from voicereward.reward.evaluation import ManifestError, read_manifest

TONE = 0.3 * np.sin(np.linspace(0, 400, 8000)).astype(np.float32)


def _feedback(record: SessionRecord, transcript: str, reward: float | None, **fields) -> str:
    audio = record.save_utterance(TONE, 16000)
    record.append_event(
        {"type": "feedback", "step": record.utterances, "applied": reward is not None}
        | {"audio": audio, "transcript": transcript, "reward": reward}
        | fields
    )
    return audio


@pytest.fixture
def session_dir(tmp_path):
    """A session folder: two feedbacks with the task's outcome, one of an older session
    (none logged), one unheard, one whose audio is gone, and a skip."""
    folder = tmp_path / "session"
    record = SessionRecord(folder)
    _feedback(record, "well done", 0.9, target_reached=True)
    _feedback(record, "no that is bad", -0.8, target_reached=False)
    _feedback(record, "great job", 0.7)  # logged before target_reached was
    _feedback(record, "", None, target_reached=True, reason="no speech")
    (folder / _feedback(record, "oops", -0.5, target_reached=False)).unlink()
    record.append_event({"type": "skip", "step": 9, "episode": 3})
    return folder


def test_export_writes_one_row_per_labelled_utterance(session_dir, tmp_path):
    out = tmp_path / "elsewhere" / "manifest.csv"
    summary = export_session(session_dir, out)
    assert out.read_text(encoding="utf-8").splitlines() == [
        "path,text,label,voice,condition",
        "../session/audio/000001.wav,well done,1,me,live",
        "../session/audio/000002.wav,no that is bad,-1,me,live",
    ]
    assert summary.to_dict() == {
        "manifest": str(out),
        "rows": 2,
        "labelled_by_outcome": 2,
        "labelled_by_reward": 0,
        "without_outcome": 1,
        "unheard": 1,
        "unheard_kept": 0,
        "missing_audio": 1,
    }
    clips = read_manifest(out)
    assert [(c.path.resolve(), c.text, c.label, c.voice, c.condition) for c in clips] == [
        ((session_dir / "audio" / "000001.wav").resolve(), "well done", 1, "me", "live"),
        ((session_dir / "audio" / "000002.wav").resolve(), "no that is bad", -1, "me", "live"),
    ]


def test_guessed_labels_and_unheard_utterances_only_when_asked(session_dir):
    summary = export_session(session_dir, guess_labels=True, keep_unheard=True)
    manifest = session_dir / "manifest.csv"
    assert manifest.read_text(encoding="utf-8").splitlines()[1:] == [
        "audio/000001.wav,well done,1,me,live",
        "audio/000002.wav,no that is bad,-1,me,live",
        "audio/000003.wav,great job,1,me,live",  # the pipeline's own sign
        "audio/000004.wav,,1,me,live",  # to be filled in by hand
    ]
    assert (summary.labelled_by_reward, summary.unheard_kept, summary.rows) == (1, 1, 4)
    with pytest.raises(ManifestError, match="line 5: empty text"):
        read_manifest(manifest)  # eval refuses it until the text is written in
    with pytest.raises(UserError, match="exists .* --force"):
        export_session(session_dir)  # the hand corrections are not overwritten
    assert export_session(session_dir, overwrite=True).rows == 2


def test_folders_that_are_no_session_or_give_no_row_are_refused(tmp_path):
    with pytest.raises(UserError, match="not found"):
        export_session(tmp_path / "nothing")
    assert not (tmp_path / "nothing").exists()
    record = SessionRecord(tmp_path / "old")
    _feedback(record, "well done", 1.0)
    with pytest.raises(UserError, match="1 without the task's outcome .*--guess-labels"):
        export_session(tmp_path / "old")
    assert not (tmp_path / "old" / "manifest.csv").exists()


def test_the_command_says_the_texts_must_be_corrected_and_what_it_left_out(session_dir):
    runner = CliRunner()
    result = runner.invoke(export_command, [str(session_dir)])
    assert result.exit_code == 0, result.output
    out = session_dir / "manifest.csv"
    assert f"wrote 2 clips to {out}" in result.output
    assert "left out 1 utterances without the task's outcome" in result.output
    assert "left out 1 utterances in which nothing was heard" in result.output
    assert "left out 1 utterances whose audio file is missing" in result.output
    assert "check and correct every text" in result.output
    assert "measure nothing" not in result.output
    again = runner.invoke(session_group, ["export", str(session_dir)])
    assert again.exit_code == 2 and "error:" in again.output and "--force" in again.output
    guessed = runner.invoke(
        session_group, ["export", str(session_dir), "--force", "--guess-labels", "--json"]
    )
    assert guessed.exit_code == 0, guessed.output
    assert json.loads(guessed.output)["labelled_by_reward"] == 1
    warned = runner.invoke(export_command, [str(session_dir), "--force", "--guess-labels"])
    assert "1 labels are the pipeline's own reward sign" in warned.output
    assert "measure nothing" in warned.output


def test_a_live_session_logs_the_outcome_and_exports_it_as_the_label(tmp_path):
    """The feedback event holds the waiting step's target_reached; the export labels the
    clip by it, whatever the pipeline heard (here the listener always praises)."""
    listener = ScriptedListener()
    options = LiveOptions(wait_seconds=0, eval_seconds=60)
    session = LiveSession(str(tmp_path / "session"), listener, SMALL, options)
    session.start()
    try:
        outcomes, answered = [], -1
        for _ in range(3):
            step = wait_for(
                lambda after=answered: (
                    (w := session.snapshot()["waiting"]) and w["step"] > after and w
                )
            )
            answered = step["step"]
            outcomes.append(step["target_reached"])
            assert session.give_feedback(answered, wav_bytes()).applied
    finally:
        session.stop()
    events = [e for e in session.record.events() if e["type"] == "feedback"]
    assert [e["target_reached"] for e in events] == outcomes
    assert all(isinstance(e["target_reached"], bool) for e in events)
    summary = export_session(tmp_path / "session", tmp_path / "manifest.csv")
    assert summary.rows == 3 and summary.labelled_by_outcome == 3
    clips = read_manifest(tmp_path / "manifest.csv")
    assert [c.label for c in clips] == [1 if reached else -1 for reached in outcomes]
    assert {c.text for c in clips} == {"scripted"} and {c.condition for c in clips} == {"live"}
