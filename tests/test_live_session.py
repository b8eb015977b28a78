"""The live session's stepping trainer and its session folder (no browser, no ASR models)."""

from __future__ import annotations

import json
import threading
import time

import pytest
import torch
from live_helpers import SMALL, ScriptedListener, wait_for, wav_bytes

from voicereward.errors import UserError
from voicereward.live.record import SessionRecord
from voicereward.live.session import (
    LiveOptions,
    LiveSession,
    NotAccepted,
    config_from_dict,
    resolve_config,
)
from voicereward.rl.dqn import train
from voicereward.rl.feedback import OracleTrainer
from voicereward.speech.audio import AudioError

FAST = LiveOptions(wait_seconds=0, checkpoint_seconds=0.05, eval_seconds=60)


def waiting_step(session: LiveSession) -> dict | None:
    return session.snapshot()["waiting"]


def answer_like_oracle(session: LiveSession, listener: ScriptedListener, count: int) -> int:
    """Give ``count`` feedbacks, each the value OracleTrainer gives for the step's outcome;
    returns the last step answered."""
    answered = -1
    for _ in range(count):
        step = next_waiting(session, answered)
        answered = step["step"]
        listener.reward = 1.0 if step["target_reached"] else -1.0
        result = session.give_feedback(step["step"], wav_bytes())
        assert result.applied, result.message
    return answered


def next_waiting(session: LiveSession, after: int) -> dict:
    """The first step after ``after`` that waits for feedback."""
    return wait_for(lambda: (w := waiting_step(session)) and w["step"] > after and w)


def finished(session: LiveSession) -> bool:
    return session.snapshot()["status"] == "finished"


def assert_same_weights(a: torch.nn.Module, b: torch.nn.Module) -> None:
    for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert torch.equal(x, y), name


@pytest.fixture
def open_session(tmp_path):
    """Opens sessions on ``tmp_path`` and stops them all when the test ends, pass or fail."""
    sessions = []

    def opener(listener, overrides=SMALL, options=FAST, start=True):
        session = LiveSession(str(tmp_path), listener, overrides, options)
        sessions.append(session)
        if start:
            session.start()
        return session

    yield opener
    for session in sessions:
        session.stop()


@pytest.fixture(scope="module")
def reference():
    """dqn.train with the Consec-VF schedule and exact +/-1 feedback."""
    return train(resolve_config(None, SMALL), OracleTrainer())


def test_live_session_with_oracle_answers_learns_exactly_what_dqn_train_learns(
    tmp_path, open_session, reference
):
    listener = ScriptedListener()
    session = open_session(listener)
    answer_like_oracle(session, listener, SMALL["voice_feedbacks"])
    wait_for(lambda: finished(session))
    session.stop()
    assert session.counters.steps == reference.steps
    assert session.counters.feedback_applied == reference.feedback_given == 12
    assert_same_weights(session.q_network, reference.q_network)
    snapshot = session.snapshot()
    assert snapshot["feedback_remaining"] == 0
    assert snapshot["episode"] == SMALL["episodes"]
    assert (tmp_path / "q_network.safetensors").is_file()


def test_stopping_and_resuming_midway_gives_the_same_run(tmp_path, open_session, reference):
    listener = ScriptedListener()
    first = open_session(listener)
    answered = answer_like_oracle(first, listener, 5)
    waiting = next_waiting(first, answered)
    first.stop()
    assert first.snapshot()["status"] == "stopped"

    second = open_session(listener, {}, start=False)  # settings come from the folder
    assert second.resumed and second.counters.pending["step"] == waiting["step"]
    assert second.counters.feedback_applied == 5
    second.start()
    answer_like_oracle(second, listener, SMALL["voice_feedbacks"] - 5)
    wait_for(lambda: finished(second))
    second.stop()
    assert_same_weights(second.q_network, reference.q_network)


def test_feedback_logged_before_a_crash_is_replayed_on_restart(tmp_path, open_session):
    listener = ScriptedListener()
    first = open_session(listener)
    step = wait_for(lambda: waiting_step(first))["step"]
    first.stop()  # as if the process died right after logging the feedback below
    first.record.append_event({"type": "feedback", "step": step, "applied": True, "reward": 0.7})

    second = open_session(listener, {})
    wait_for(lambda: second.counters.steps > step)
    second.stop()
    assert second.counters.feedback_applied == 1
    assert second.counters.feedback_sum == pytest.approx(0.7)
    assert listener.heard == 0  # replayed from the log, not heard again


def test_unheard_speech_keeps_the_step_waiting_and_is_recorded(tmp_path, open_session):
    listener = ScriptedListener()
    session = open_session(listener)
    step = wait_for(lambda: waiting_step(session))["step"]
    listener.reward = None
    result = session.give_feedback(step, wav_bytes())
    assert not result.applied and "not understood" in result.message
    time.sleep(0.1)
    assert waiting_step(session)["step"] == step
    assert session.counters.steps == step
    session.stop()
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert [e["applied"] for e in events] == [False]
    assert all((tmp_path / e["audio"]).is_file() for e in events)


def test_uploads_for_a_step_that_is_not_waiting_are_refused_unstored(tmp_path, open_session):
    listener = ScriptedListener()
    session = open_session(listener)
    step = wait_for(lambda: waiting_step(session))["step"]
    for other in (-1, 10**30, step + 99):
        with pytest.raises(
            NotAccepted, match=f"step {other} is not waiting for feedback; nothing was stored"
        ):
            session.give_feedback(other, wav_bytes())
    session.stop()
    assert listener.heard == 0
    assert not (tmp_path / "events.jsonl").exists() and not list((tmp_path / "audio").iterdir())


def test_stored_utterances_are_capped_per_step_and_per_session(tmp_path, open_session):
    listener = ScriptedListener()
    listener.reward = None  # not understood: the step keeps waiting for another try
    options = LiveOptions(
        wait_seconds=0, max_utterances_per_step=2, max_utterances=3, eval_seconds=60
    )
    session = open_session(listener, options=options)
    step = wait_for(lambda: waiting_step(session))["step"]
    for _ in range(2):
        assert not session.give_feedback(step, wav_bytes()).applied
    with pytest.raises(NotAccepted, match="already has 2 recordings"):
        session.give_feedback(step, wav_bytes())
    assert session.skip(step)
    step = wait_for(lambda: (w := waiting_step(session)) and w["step"] != step and w)["step"]
    session.give_feedback(step, wav_bytes())  # a new step may be spoken to again
    with pytest.raises(NotAccepted, match="holds 3 recordings"):
        session.give_feedback(step, wav_bytes())
    session.stop()
    assert listener.heard == 3 and len(list((tmp_path / "audio").iterdir())) == 3
    reopened = open_session(listener, options=options)
    step = wait_for(lambda: waiting_step(reopened))["step"]
    with pytest.raises(NotAccepted, match="holds 3 recordings"):  # counted from the folder
        reopened.give_feedback(step, wav_bytes())
    reopened.stop()


def test_skip_and_timeout_go_on_without_feedback_and_keep_the_budget(tmp_path, open_session):
    listener = ScriptedListener()
    options = LiveOptions(wait_seconds=0.2, checkpoint_seconds=60, eval_seconds=60)
    session = open_session(listener, options=options)
    step = wait_for(lambda: waiting_step(session))["step"]
    assert session.skip(step)
    assert not session.skip(step)  # no longer waiting
    wait_for(lambda: any(e["type"] == "timeout" for e in session.record.events()))
    session.stop()
    kinds = [e["type"] for e in session.record.events()]
    assert kinds[0] == "skip" and "timeout" in kinds
    assert session.counters.feedback_applied == 0
    assert session.snapshot()["feedback_remaining"] == SMALL["voice_feedbacks"]
    assert session.counters.steps > step


def test_pause_stops_training_and_the_wait_clock(tmp_path, open_session):
    listener = ScriptedListener()
    options = LiveOptions(wait_seconds=0.3, checkpoint_seconds=60, eval_seconds=60)
    session = open_session(listener, options=options)
    step = wait_for(lambda: waiting_step(session))["step"]
    session.pause()
    time.sleep(0.6)  # twice the wait: a running clock would have timed out
    assert session.snapshot()["status"] == "paused"
    assert waiting_step(session)["step"] == step
    session.pause(False)
    wait_for(lambda: session.counters.steps > step)
    session.stop()


def test_uploads_that_are_not_usable_audio_are_refused(tmp_path, open_session):
    listener = ScriptedListener()
    options = LiveOptions(wait_seconds=0, max_utterance_seconds=1.0)
    session = open_session(listener, options=options)
    step = wait_for(lambda: waiting_step(session))["step"]
    with pytest.raises(AudioError, match="the upload is not audio"):
        session.give_feedback(step, b"<html>not audio</html>")
    with pytest.raises(AudioError, match="limit is 1 s"):
        session.give_feedback(step, wav_bytes(seconds=2.0))
    session.stop()
    assert listener.heard == 0
    assert not list((tmp_path / "audio").iterdir())


def test_a_stored_session_refuses_contradicting_settings(tmp_path, open_session):
    open_session(ScriptedListener(), start=False)
    with pytest.raises(UserError, match="optimizer='sgd'"):
        open_session(ScriptedListener(), {"optimizer": "sgd"}, start=False)
    stored = json.loads((tmp_path / "session.json").read_text())
    assert config_from_dict(stored["dqn"]) == resolve_config(None, SMALL)


def test_feedbacks_given_from_many_threads_apply_once(tmp_path, open_session):
    listener = ScriptedListener()
    session = open_session(listener)
    step = wait_for(lambda: waiting_step(session))["step"]
    results, refused = [], []

    def upload() -> None:
        try:
            results.append(session.give_feedback(step, wav_bytes()))
        except NotAccepted:  # arrived after another thread's feedback resolved the step
            refused.append(step)

    threads = [threading.Thread(target=upload) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    session.stop()
    assert sum(r.applied for r in results) == 1 and len(results) + len(refused) == 4
    assert session.counters.feedback_applied == 1


def test_pressing_push_to_talk_holds_the_wait_clock(tmp_path, open_session):
    options = LiveOptions(
        wait_seconds=0.3, hold_seconds=5.0, checkpoint_seconds=60, eval_seconds=60
    )
    session = open_session(ScriptedListener(), options=options)
    step = wait_for(lambda: waiting_step(session))["step"]
    assert session.hold(step)
    assert not session.hold(step + 1)
    time.sleep(0.6)  # twice the wait: without the hold it would have timed out
    assert waiting_step(session)["step"] == step
    assert session.give_feedback(step, wav_bytes()).applied


def test_settings_that_fail_leave_no_session_behind(tmp_path):
    for seed in (-1, 2**70):  # the command line refuses these; a library caller may not
        with pytest.raises((ValueError, RuntimeError)):
            LiveSession(str(tmp_path), ScriptedListener(), SMALL | {"seed": seed}, FAST)
        assert not (tmp_path / "session.json").exists()
    session = LiveSession(str(tmp_path), ScriptedListener(), SMALL, FAST)  # the folder opens
    assert session.config.seed == SMALL["seed"] and (tmp_path / "session.json").is_file()


def test_a_torn_last_event_line_is_kept_aside_and_the_next_event_is_readable(tmp_path):
    good = json.dumps({"type": "skip", "step": 0, "episode": 0})
    torn = '{"time": "2026-12-16T10:00:00", "type": "feedback", "step": 4, "tran'
    (tmp_path / "events.jsonl").write_text(f"{good}\n{torn}", encoding="utf-8")
    record = SessionRecord(tmp_path)  # what reopening a session does first
    record.append_event({"type": "timeout", "step": 4, "episode": 1})
    assert [e["type"] for e in record.events()] == ["skip", "timeout"]
    lines = (tmp_path / "events.jsonl").read_text(encoding="utf-8").splitlines()
    assert len(lines) == 2 and all(json.loads(line) for line in lines)
    assert (tmp_path / "events.jsonl.torn").read_text(encoding="utf-8") == torn + "\n"


def test_a_complete_last_event_without_its_newline_is_kept(tmp_path):
    last = json.dumps({"type": "skip", "step": 7, "episode": 2})
    (tmp_path / "events.jsonl").write_text(last, encoding="utf-8")  # cut before the newline
    record = SessionRecord(tmp_path)
    record.append_event({"type": "timeout", "step": 8, "episode": 3})
    assert [e["step"] for e in record.events()] == [7, 8]
    assert not (tmp_path / "events.jsonl.torn").exists()
