"""A live session trained by voice alone (``--learner shaping --reward none``): a scripted
listener stands in for the person, and the session's clock is the test's, so that when each
step is shown and each utterance begins are known (voicereward.live.teacher). No browser."""

from __future__ import annotations

import json
import socket
import time

import numpy as np
import pytest
import torch
from live_helpers import SMALL, ScriptedListener, wait_for, wav_bytes

from voicereward.errors import UserError
from voicereward.live.session import LiveOptions, LiveSession
from voicereward.live.teacher import UploadTiming, resolve_learner, speech_onset
from voicereward.rl.credit import DEFAULT_SPEECH_WINDOW
from voicereward.rl.env import ImageConfig, TableTaskConfig

FAST = LiveOptions(wait_seconds=0, checkpoint_seconds=0.05, eval_seconds=60)
CLEAN = TableTaskConfig(
    images=ImageConfig(train_per_class=4, test_per_class=2, nuisance=0.0), reward_mode="none"
)
TAUGHT = SMALL | {"voice_feedbacks": 150, "episodes": 5000, "task": CLEAN}
CLIP_SECONDS = 0.5  # wav_bytes()
REACTION, ONSET = 0.5, 0.2  # the person presses after REACTION s; speech starts ONSET s in
SPEAKS_AFTER = REACTION + ONSET  # the delay the session should measure


class Clock:
    """The session's clock, moved by the test only."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def open_session(tmp_path):
    sessions = []

    def opener(listener, learner="shaping", overrides=TAUGHT, start=True):
        session = LiveSession(str(tmp_path), listener, overrides, FAST, learner)
        session.speech.clock = Clock()
        session.speech.onset = lambda samples: ONSET
        sessions.append(session)
        if start:
            session.start()
        return session

    yield opener
    for session in sessions:
        session.stop()


def next_waiting(session: LiveSession, after: int) -> dict:
    return wait_for(lambda: (w := session.snapshot()["waiting"]) and w["step"] > after and w)


def speak(session: LiveSession, listener: ScriptedListener, step: dict, page: bool = True):
    """The person judges the waiting step exactly (+1 if it balanced the table, i.e. its
    action was the optimal one, else -1), and begins to speak SPEAKS_AFTER s after it was
    shown; the upload arrives at the end of the clip."""
    clock = session.speech.clock
    shown = next(s.end for s in session.speech.shown if s.step == step["step"])
    clock.now = shown + REACTION + CLIP_SECONDS
    listener.reward = 1.0 if step["target_reached"] else -1.0
    timing = UploadTiming(clock.now, recorded_ago=CLIP_SECONDS) if page else None
    result = session.give_feedback(step["step"], wav_bytes(CLIP_SECONDS), timing)
    assert result.applied, result.message
    return result


def converged(session: LiveSession) -> bool:
    evaluations = session.counters.evaluations
    return bool(evaluations) and evaluations[-1]["converged"]


def test_a_person_trains_policy_shaping_by_voice_alone(open_session, tmp_path):
    listener = ScriptedListener()
    session = open_session(listener)
    started = time.perf_counter()
    answered, given = -1, 0
    while given < TAUGHT["voice_feedbacks"]:
        step = next_waiting(session, answered)
        # the session graded the policy taught so far before it showed this step
        if converged(session):
            break
        speak(session, listener, step)
        answered, given = step["step"], given + 1
    seconds = time.perf_counter() - started
    accuracy = session.counters.evaluations[-1]["per_state"]
    print(f"\nconverged after {given} feedbacks in {seconds:.1f} s: {accuracy}")
    assert converged(session), accuracy
    assert given <= 150
    snapshot = session.snapshot()
    assert snapshot["learner"] == "shaping" and snapshot["reward_mode"] == "none"
    assert snapshot["delays"] and all(d == pytest.approx(SPEAKS_AFTER) for d in snapshot["delays"])
    assert 0.5 < snapshot["consistency"] <= 0.99
    # the robot has no reward here: nothing but feedback reached it
    assert session.counters.total_reward == 0.0 and session.counters.episode_losses == []


def test_feedback_is_credited_by_the_start_of_speech(open_session, tmp_path):
    listener = ScriptedListener()
    session = open_session(listener)
    first = next_waiting(session, -1)
    speak(session, listener, first)
    second = next_waiting(session, first["step"])
    ends = [s.end for s in session.speech.shown]
    result = speak(session, listener, second)

    start = ends[-1] + SPEAKS_AFTER
    assert result.timing["speech_stamp"] == "page"
    assert result.timing["delay"] == pytest.approx(SPEAKS_AFTER)
    # the step before was shown CLIP_SECONDS + REACTION earlier still: a little credit
    expected = DEFAULT_SPEECH_WINDOW.event_weights(np.array(ends), start)
    credit = result.timing["credit"]
    assert [c["step"] for c in credit] == [first["step"], second["step"]]
    assert [c["weight"] for c in credit] == pytest.approx(expected.tolist(), abs=1e-6)
    assert credit[1]["weight"] > 0.9  # mostly the step shown
    assert credit[1]["obs"] == second["obs"] and credit[1]["action"] == second["action"]
    # by the transcript's arrival the start would be CLIP_SECONDS later: a different credit
    late = DEFAULT_SPEECH_WINDOW.event_weights(np.array(ends), start + CLIP_SECONDS)
    assert not np.allclose(late, expected)

    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert events[-1]["credit"] == credit and events[-1]["delay"] == result.timing["delay"]
    page = session.snapshot()["last_feedback"]
    assert page["delay"] == result.timing["delay"] and page["credit"] == credit


def test_without_the_page_s_stamp_speech_starts_a_clip_before_its_transcript(open_session):
    listener = ScriptedListener()
    session = open_session(listener)
    step = next_waiting(session, -1)
    result = speak(session, listener, step, page=False)
    # heard at the clip's end: back by its length (and the recognition time, 0 here), plus
    # the onset of speech in it
    assert result.timing["speech_stamp"] == "arrival"
    assert result.timing["delay"] == pytest.approx(REACTION + ONSET)
    assert [c["step"] for c in result.timing["credit"]] == [step["step"]]


def test_a_late_remark_about_the_waiting_step_still_credits_it(open_session):
    listener = ScriptedListener()
    session = open_session(listener)
    step = next_waiting(session, -1)
    shown = session.speech.shown[-1].end
    session.speech.clock.now = shown + 6.0
    timing = UploadTiming(shown + 6.0, recorded_ago=CLIP_SECONDS)
    result = session.give_feedback(step["step"], wav_bytes(CLIP_SECONDS), timing)
    assert result.timing["delay"] == pytest.approx(6.0 - CLIP_SECONDS + ONSET)
    assert result.timing["credit"] == [
        {"step": step["step"], "obs": step["obs"], "action": step["action"], "weight": 1.0}
    ]


def test_a_shaping_session_resumes_with_its_learner_and_refuses_another(open_session, tmp_path):
    listener = ScriptedListener()
    session = open_session(listener)
    answered = -1
    for _ in range(6):
        step = next_waiting(session, answered)
        speak(session, listener, step)
        answered = step["step"]
    waiting = next_waiting(session, answered)
    session.stop()
    learner = session.teacher.learner
    saved = {k: v.clone() for k, v in learner.model.state_dict().items()}

    with pytest.raises(UserError, match="trained with --learner shaping, not tamer"):
        LiveSession(str(tmp_path), listener, TAUGHT, FAST, "tamer")
    with pytest.raises(UserError, match="not dqn"):
        LiveSession(str(tmp_path), listener, TAUGHT, FAST, "dqn")

    resumed = open_session(listener, learner=None, start=False)
    assert resumed.resumed and resumed.learner == "shaping"
    again = resumed.teacher.learner
    for name, value in again.model.state_dict().items():
        assert torch.equal(value, saved[name]), name
    assert len(again.replay) == len(learner.replay) and again.feedbacks == learner.feedbacks
    assert resumed.counters.feedback_applied == 6
    resumed.start()
    step = next_waiting(resumed, answered)
    assert step["step"] == waiting["step"]  # the step that waited waits again
    speak(resumed, listener, step)
    wait_for(lambda: resumed.counters.feedback_applied == 7)
    assert again.feedbacks == 7


def test_a_tamer_session_learns_from_the_voice_and_saves_its_network(open_session, tmp_path):
    listener = ScriptedListener()
    session = open_session(listener, "tamer", TAUGHT | {"voice_feedbacks": 4})
    answered = -1
    for _ in range(4):
        step = next_waiting(session, answered)
        speak(session, listener, step)
        answered = step["step"]
    # the budget spent and no reward to learn from: the session is done
    wait_for(lambda: session.snapshot()["status"] == "finished")
    assert session.teacher.learner.updates == 4 * 10
    assert (tmp_path / "tamer_network.safetensors").is_file()
    assert session.snapshot()["consistency"] is None


def test_the_learner_of_a_folder():
    assert resolve_learner(None, None) == "dqn"
    assert resolve_learner(None, "tamer") == "tamer"
    assert resolve_learner({"dqn": {}}, None) == "dqn"  # a folder from before learners
    assert resolve_learner({"learner": "shaping"}, "shaping") == "shaping"
    with pytest.raises(UserError, match="unknown learner"):
        resolve_learner(None, "coach")


def test_upload_timing_from_the_query():
    timing = UploadTiming.from_query(5.0, {"recorded_ms_ago": "1500", "shown_ms_ago": "2250"})
    assert timing == UploadTiming(5.0, 1.5, 2.25)
    assert UploadTiming.from_query(5.0, {}) == UploadTiming(5.0)
    for bad in ("-1", "nan", "soon", "1e12"):
        with pytest.raises(UserError, match="recorded_ms_ago"):
            UploadTiming.from_query(5.0, {"recorded_ms_ago": bad})


def test_the_onset_of_speech_in_a_clip():
    from voicereward.speech.audio import SAMPLE_RATE
    from voicereward.speech.tts import synthesize

    silence = np.zeros(int(0.6 * SAMPLE_RATE), dtype=np.float32)
    clip = np.concatenate([silence, synthesize("Well done"), silence])
    assert 0.45 <= speech_onset(clip) <= 0.85
    assert speech_onset(np.zeros(SAMPLE_RATE, dtype=np.float32)) == 0.0


def test_the_live_command_starts_and_resumes_a_session_of_a_feedback_learner(tmp_path, monkeypatch):
    from click.testing import CliRunner

    from voicereward.cli import main

    served = []
    monkeypatch.setattr(
        "voicereward.live.server.serve", lambda session, *a, **k: served.append(session)
    )
    monkeypatch.setattr(
        "voicereward.reward.pipeline.VoiceFeedback", lambda *a, **k: ScriptedListener()
    )
    folder = str(tmp_path / "run")
    with socket.socket() as free:  # a port the command can check and would serve on
        free.bind(("127.0.0.1", 0))
        port = str(free.getsockname()[1])
    args = ["live", "--session", folder, "--episodes", "10", "--port", port]
    result = CliRunner().invoke(main, [*args, "--learner", "shaping", "--reward", "none"])
    assert result.exit_code == 0, result.output
    assert "learner shaping, reward none" in result.output
    session = served[-1]
    assert session.learner == "shaping" and session.config.task.reward_mode == "none"

    result = CliRunner().invoke(main, [*args, "--learner", "tamer"])
    assert result.exit_code != 0 and "trained with --learner shaping" in result.output
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert served[-1].learner == "shaping"
