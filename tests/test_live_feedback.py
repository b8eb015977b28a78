"""LiveFeedback: the live page as the wrapper's feedback source, with a scripted person."""

import threading

import gymnasium as gym
from live_helpers import ScriptedListener, wait_for, wav_bytes
from starlette.testclient import TestClient

from voicereward.live.feedback_source import LiveFeedback
from voicereward.live.server import create_app
from voicereward.rl.env import ENV_ID, ImageConfig, TableTaskConfig
from voicereward.rl.feedback import FeedbackSchedule
from voicereward.rl.wrappers import INFO_KEY, VoiceFeedbackWrapper

TASK = TableTaskConfig(images=ImageConfig(train_per_class=3, test_per_class=2, nuisance=0.0))
LOCAL = "http://127.0.0.1:8000"


def run_in_background(env, n_steps):
    """Step the wrapped env (action 2 = keep) in the 'RL loop' thread; returns the rows."""
    rows = []

    def loop():
        env.reset(seed=0)
        for _ in range(n_steps):
            _, reward, terminated, truncated, info = env.step(2)
            rows.append((reward, info))
            if terminated or truncated:
                env.reset()

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    return thread, rows


def test_the_waiting_step_gets_the_persons_feedback_and_others_none(tmp_path):
    listener = ScriptedListener()
    source = LiveFeedback(str(tmp_path), listener, wait_seconds=0)
    env = VoiceFeedbackWrapper(gym.make(ENV_ID, task=TASK), source, FeedbackSchedule("consec", 3))
    thread, rows = run_in_background(env, 30)

    first = wait_for(lambda: source.snapshot()["waiting"])
    assert first["step"] == 0 and first["obs"] is not None
    assert source.image(first["next_obs"]).shape == (128, 170, 3)
    listener.reward = None  # not understood: recorded, the step keeps waiting
    assert not source.give_feedback(0, wav_bytes()).applied
    assert source.snapshot()["waiting"]["step"] == 0
    listener.reward = 0.75
    assert source.give_feedback(0, wav_bytes()).applied
    assert not source.give_feedback(0, wav_bytes()).applied  # no longer waiting

    second = wait_for(lambda: source.snapshot()["waiting"])
    assert source.skip(second["step"]) and not source.skip(second["step"])
    wait_for(lambda: source.snapshot()["waiting"])
    source.stop()  # the third one: the page closes, the loop goes on
    thread.join(20)

    fed = [(reward, info[INFO_KEY]) for reward, info in rows if INFO_KEY in info]
    assert [f.reward for _, f in fed] == [0.75, None, None]
    assert [f.reason for _, f in fed][1:] == ["skipped on the page", "the live page was closed"]
    assert (env.feedback_given, env.feedback_abstained) == (1, 2)
    events = list(source.record.events())
    assert [e["type"] for e in events] == ["feedback", "feedback", "feedback", "skip"]
    assert len(list((tmp_path).rglob("*.wav"))) == 3  # every utterance kept


def test_a_step_times_out_without_feedback(tmp_path):
    source = LiveFeedback(str(tmp_path), ScriptedListener(), wait_seconds=0.3)
    env = VoiceFeedbackWrapper(gym.make(ENV_ID, task=TASK), source, FeedbackSchedule("consec", 1))
    thread, rows = run_in_background(env, 3)
    thread.join(20)
    (feedback,) = [info[INFO_KEY] for _, info in rows if INFO_KEY in info]
    assert feedback.reward is None and "0.3 s" in feedback.reason
    assert [e["type"] for e in source.record.events()] == ["timeout"]


def test_the_live_page_serves_the_wrappers_steps(tmp_path):
    listener = ScriptedListener()
    source = LiveFeedback(str(tmp_path), listener, wait_seconds=0)
    env = VoiceFeedbackWrapper(gym.make(ENV_ID, task=TASK), source, FeedbackSchedule("consec", 1))
    with TestClient(create_app(source), base_url=LOCAL) as client:
        assert "/static/app.js" in client.get("/").text
        thread, rows = run_in_background(env, 5)
        waiting = wait_for(lambda: client.get("/api/state").json()["waiting"])
        png = client.get(f"/api/image/{waiting['obs']}.png")
        assert png.headers["content-type"] == "image/png"
        answer = client.post(
            f"/api/feedback?step={waiting['step']}",
            content=wav_bytes(),
            headers={"Content-Type": "audio/wav", "Origin": LOCAL},
        )
        assert answer.status_code == 200 and answer.json()["applied"]
        thread.join(20)
    (feedback,) = [info[INFO_KEY] for _, info in rows if INFO_KEY in info]
    assert feedback.reward == 1.0 and feedback.transcript == "scripted"
