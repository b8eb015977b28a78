"""What the live page understood (issue 30): the feedback JSON and the event log carry the
heard intent and advice, a feedback learner takes an applied correction or hold as advice (a
set of actions per credited step) and never one the gate withheld, and the page words every
intent and direction of the vocabulary. A scripted listener stands in for the pipeline."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest
from live_helpers import LOCAL_URL, SMALL, ScriptedListener, wait_for, wav_bytes
from starlette.testclient import TestClient

from voicereward.language.intent import DIRECTIONS, INTENTS
from voicereward.live.server import create_app
from voicereward.live.session import LiveOptions, LiveSession
from voicereward.live.teacher import UploadTiming
from voicereward.resources import package_path
from voicereward.rl.advice import KEEP, advised_actions, advised_sets
from voicereward.rl.env import ImageConfig, TableTaskConfig

FAST = LiveOptions(wait_seconds=0, checkpoint_seconds=0.05, eval_seconds=60)
TAUGHT = SMALL | {
    "voice_feedbacks": 50,
    "episodes": 5000,
    "task": TableTaskConfig(
        images=ImageConfig(train_per_class=4, test_per_class=2, nuisance=0.0), reward_mode="none"
    ),
}


def events(folder) -> list[dict]:
    return [json.loads(line) for line in (folder / "events.jsonl").read_text().splitlines()]


def next_waiting(session: LiveSession, after: int) -> dict:
    return wait_for(lambda: (w := session.snapshot()["waiting"]) and w["step"] > after and w)


def test_the_feedback_json_and_the_event_log_carry_the_intent(tmp_path):
    listener = ScriptedListener()
    listener.reward, listener.intent, listener.advice = -0.6, "correction", "lower"
    options = LiveOptions(wait_seconds=0, max_utterance_seconds=2.0, eval_seconds=60)
    session = LiveSession(str(tmp_path), listener, SMALL, options)
    with TestClient(create_app(session), base_url=LOCAL_URL) as client:
        step = wait_for(lambda: client.get("/api/state").json()["waiting"])["step"]
        answer = client.post(
            f"/api/feedback?step={step}", content=wav_bytes(),
            headers={"Content-Type": "audio/wav"},
        )  # fmt: skip
        assert answer.status_code == 200, answer.text
        result = answer.json()
        assert result["applied"] and result["intent"] == "correction"
        assert result["advice"] == "lower" and result["intent_confidence"] == 0.9
        page = client.get("/api/state").json()["last_feedback"]
        assert (page["intent"], page["advice"]) == ("correction", "lower")
    logged = [e for e in events(tmp_path) if e["type"] == "feedback"]
    assert [(e["intent"], e["advice"], e["applied"]) for e in logged] == [
        ("correction", "lower", True)
    ]


def test_a_withheld_utterance_still_logs_what_was_understood(tmp_path):
    listener = ScriptedListener()
    listener.reward, listener.intent = None, "hold"
    session = LiveSession(str(tmp_path), listener, SMALL, FAST)
    session.start()
    try:
        step = next_waiting(session, -1)
        result = session.give_feedback(step["step"], wav_bytes())
    finally:
        session.stop()
    assert not result.applied and result.to_dict()["intent"] == "hold"
    (event,) = [e for e in events(tmp_path) if e["type"] == "feedback"]
    assert event["intent"] == "hold" and event["advice"] is None and not event["applied"]


def test_live_feedback_for_your_own_loop_logs_and_returns_the_intent(tmp_path):
    import threading

    from voicereward.live.feedback_source import LiveFeedback
    from voicereward.rl.wrappers import Step

    listener = ScriptedListener()
    listener.reward, listener.intent, listener.advice = -0.5, "correction", "other_way"
    source = LiveFeedback(str(tmp_path), listener, wait_seconds=0)
    step = Step(None, 1, None, -1.0, False, False, {}, episode=0, t=0, index=0)
    heard = []
    thread = threading.Thread(target=lambda: heard.append(source(step)), daemon=True)
    thread.start()
    wait_for(lambda: source.snapshot()["waiting"])
    result = source.give_feedback(0, wav_bytes())
    thread.join(20)
    assert result.applied and result.to_dict()["advice"] == "other_way"
    assert heard[0].intent == "correction" and heard[0].advice == "other_way"
    assert source.snapshot()["last_feedback"]["intent"] == "correction"
    (event,) = [e for e in events(tmp_path) if e["type"] == "feedback"]
    assert (event["intent"], event["advice"]) == ("correction", "other_way")


@pytest.fixture
def shaping_session(tmp_path):
    """A shaping session with the learner's feedback calls recorded."""
    listener = ScriptedListener()
    session = LiveSession(str(tmp_path), listener, TAUGHT, FAST, "shaping")
    learner = session.teacher.learner
    calls = []
    original = learner.feedback

    def recording(*args, **kwargs):
        calls.append((args, kwargs))
        return original(*args, **kwargs)

    learner.feedback = recording
    session.start()
    yield session, listener, calls
    session.stop()


def speak(session: LiveSession, step: dict):
    shown = next(s.end for s in session.speech.shown if s.step == step["step"])
    timing = UploadTiming(shown + 1.0, recorded_ago=0.5)  # spoken 0.5 s after it was shown
    session.speech.clock = lambda: shown + 1.0
    session.speech.onset = lambda samples: 0.0
    return session.give_feedback(step["step"], wav_bytes(0.5), timing)


def test_a_shaping_learner_takes_an_applied_correction_as_a_set_of_actions(shaping_session):
    session, listener, calls = shaping_session
    listener.reward, listener.intent, listener.advice = -0.7, "correction", "lower"
    step = next_waiting(session, -1)
    result = speak(session, step)
    assert result.applied
    wait_for(lambda: calls)
    (args, kwargs) = calls[0]
    credit = result.timing["credit"]
    assert args[1] == [c["action"] for c in credit] and args[2] == -0.7
    assert kwargs["advised"] == [
        advised_actions("correction", "lower", c["action"]) for c in credit
    ]
    assert all(a == frozenset({0, 1}) for a in kwargs["advised"])  # downdown, down


def test_a_hold_is_advice_and_an_evaluation_is_not(shaping_session):
    session, listener, calls = shaping_session
    listener.reward, listener.intent = -0.4, "hold"
    first = next_waiting(session, -1)
    speak(session, first)
    wait_for(lambda: len(calls) == 1)
    assert set(calls[0][1]["advised"]) == {frozenset({KEEP})}
    listener.reward, listener.intent = 0.8, "praise"
    second = next_waiting(session, first["step"])
    speak(session, second)
    wait_for(lambda: len(calls) == 2)
    assert calls[1][1]["advised"] is None  # its value only, as before intents


def test_a_correction_the_gate_withheld_never_reaches_the_learner(shaping_session):
    session, listener, calls = shaping_session
    listener.reward, listener.intent, listener.advice = None, "correction", "raise"
    step = next_waiting(session, -1)
    result = speak(session, step)
    assert not result.applied
    listener.reward, listener.intent, listener.advice = 0.9, "praise", None
    speak(session, step)  # the same step still waits: said again, understood
    wait_for(lambda: calls)
    assert len(calls) == 1 and calls[0][1]["advised"] is None
    logged = [e for e in events(session.record.folder) if e["type"] == "feedback"]
    assert [(e["intent"], e["applied"]) for e in logged] == [
        ("correction", False),
        ("praise", True),
    ]


def test_advised_sets_of_logged_events():
    assert advised_sets("correction", "other_way", [3, 0]) == [frozenset({0, 1}), frozenset({3, 4})]
    assert advised_sets("correction", "more", [2]) == [None]  # after keep: no information
    assert advised_sets("hold", None, [4]) == [frozenset({KEEP})]
    assert advised_sets("criticism", None, [1]) is None
    assert advised_sets(None, None, [1]) is None  # logged before intents were read
    assert advised_sets("correction", "sideways", [1]) is None  # not the vocabulary: its value


NODE = shutil.which("node")


@pytest.mark.skipif(NODE is None, reason="needs node to run the page's script")
def test_the_page_words_every_intent_and_direction():
    """The page's describeIntent (app.js), run by node on the vocabulary."""
    script = (package_path("live") / "static" / "app.js").read_text(encoding="utf-8")
    words = script[script.index("const INTENT_WORDS") : script.index("function showFeedback(")]
    cases = [
        {"intent": i, "advice": d, "applied": True, "reward": -0.5}
        for i in INTENTS
        for d in (DIRECTIONS if i == "correction" else (None,))
    ]
    cases += [
        {"intent": "hold", "advice": None, "applied": False, "reward": None},
        {"intent": None, "advice": None, "applied": False, "reward": None},
    ]
    program = (
        words
        + f"const cases = {json.dumps(cases)};\n"
        + 'for (const l of ["shaping", "dqn"]) for (const c of cases)'
        + " console.log(JSON.stringify(describeIntent(c, l)));"
    )
    done = subprocess.run([NODE, "-e", program], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    shown = [json.loads(line) for line in done.stdout.splitlines()]
    shaping, dqn = shown[: len(cases)], shown[len(cases) :]
    by_case = {
        (c["intent"], c["advice"], c["applied"]): s for c, s in zip(cases, shaping, strict=True)
    }
    assert by_case[("correction", "lower", True)]["advice"].startswith(
        "— advice: lower your end (down, downdown)"
    )
    assert by_case[("correction", "raise", True)]["advice"].startswith("— advice: raise your end")
    assert by_case[("hold", None, True)]["advice"].startswith("— keep still")
    assert "given to the learner as advice" in by_case[("hold", None, True)]["advice"]
    assert "not used" in by_case[("hold", None, False)]["advice"]
    assert by_case[(None, None, False)] == {"intent": "–", "advice": "", "used": False}
    for case, page in zip(cases, shaping, strict=True):
        if case["intent"] is None:
            continue
        assert page["intent"] == case["intent"]
        assert "undefined" not in page["advice"] and "not understood" not in page["advice"][:12]
        if case["intent"] == "correction":  # every direction has its own words
            assert "direction not understood" not in page["advice"]
    assert (
        len(
            {
                p["advice"]
                for p, c in zip(shaping, cases, strict=True)
                if c["intent"] == "correction"
            }
        )
        == 5
    )
    # the DQN learner takes values only: no advice is said to be given to it
    assert not any(p["used"] for p in dqn) and all("given to" not in p["advice"] for p in dqn)
    assert "the DQN learner takes its value only" in dqn[2]["advice"]  # a correction
