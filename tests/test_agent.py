"""FeedbackAgent: a feedback learner in the user's own loop, taught through the
VoiceFeedbackWrapper's ``info["voice_feedback"]`` (voicereward.rl.agent)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import torch

from voicereward.errors import UserError
from voicereward.rl.agent import FeedbackAgent
from voicereward.rl.credit import DEFAULT_SPEECH_WINDOW
from voicereward.rl.env import ImageConfig, TableBalancingEnv, TableTaskConfig
from voicereward.rl.evaluation import is_converged, state_accuracy
from voicereward.rl.feedback import FeedbackSchedule, OracleTrainer
from voicereward.rl.wrappers import INFO_KEY, TrainerFeedback, VoiceFeedbackWrapper

TASK = TableTaskConfig(
    images=ImageConfig(train_per_class=4, test_per_class=2, nuisance=0.0), reward_mode="none"
)
BUDGET = 150


@pytest.fixture(autouse=True)
def one_thread():
    """One torch thread, as the teaching loop runs (tiny CNN steps gain nothing from two)."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


SPEAKS_AFTER = 0.6  # seconds from a step's end to the start of speech


def wrapped_env() -> VoiceFeedbackWrapper:
    return VoiceFeedbackWrapper(
        TableBalancingEnv(TASK),
        TrainerFeedback(OracleTrainer()),
        FeedbackSchedule("consec", total=BUDGET),
        per="step",
    )


def accuracy(agent: FeedbackAgent, env: VoiceFeedbackWrapper) -> dict[str, float]:
    test = env.unwrapped.images.test
    return state_accuracy(
        agent, agent.preprocess(test.images), test.labels, TASK, preprocessed=True
    )


def teach(agent: FeedbackAgent, env: VoiceFeedbackWrapper, by_index: bool) -> int:
    """The docstring's loop, graded after each feedback; the feedbacks until converged."""
    observation, info = env.reset(seed=0)
    for t in range(BUDGET):
        seen = info["image_index"] if by_index else observation
        action = agent.act(seen)
        observation, reward, terminated, truncated, info = env.step(action)
        agent.observe(step_end_time=t + 1.0, obs_index=seen, action=action)
        feedback = info.get(INFO_KEY)
        assert reward == feedback.reward  # the task has no reward: r + f is f
        if feedback is not None and feedback.reward is not None:
            agent.give(feedback.reward, speech_start_time=t + 1.0 + SPEAKS_AFTER)
            if is_converged(accuracy(agent, env), 0.95):
                return agent.given
        if terminated or truncated:
            observation, info = env.reset()
    return agent.given + 1


def test_the_wrapper_s_feedback_teaches_a_shaping_agent_on_clean_images():
    env = wrapped_env()
    agent = FeedbackAgent("shaping", images=env.unwrapped.bank, seed=1)
    given = teach(agent, env, by_index=True)
    print(f"\nconverged after {given} feedbacks: {accuracy(agent, env)}")
    assert given <= BUDGET, accuracy(agent, env)
    assert env.feedback_given == given


def test_an_agent_without_a_bank_learns_from_the_images_themselves():
    env = wrapped_env()
    agent = FeedbackAgent("shaping", seed=1)
    given = teach(agent, env, by_index=False)
    assert given <= BUDGET, accuracy(agent, env)
    # it kept only the images a feedback credited
    assert 0 < len(agent.learner.inputs) <= 2 * given


def test_a_feedback_is_shared_by_the_steps_in_the_window_before_the_speech():
    env = wrapped_env()
    agent = FeedbackAgent("tamer", images=env.unwrapped.bank)
    for t, (index, action) in enumerate([(0, 1), (3, 2), (5, 4)]):
        agent.observe(float(t), index, action)
    credited = agent.give(1.0, speech_start_time=2.7)
    expected = DEFAULT_SPEECH_WINDOW.event_weights(np.array([0.0, 1.0, 2.0]), 2.7)
    assert [(i, a) for i, a, _ in credited] == [(3, 2), (5, 4)]  # 2.7 s is past the window
    assert [w for _, _, w in credited] == pytest.approx(expected[1:].tolist())
    assert agent.give(1.0, speech_start_time=60.0) == []  # long after: nothing credited
    assert agent.learner.updates == 10


def test_the_agent_refuses_what_it_cannot_use():
    with pytest.raises(UserError, match="unknown learner"):
        FeedbackAgent("dqn")
    bank = TableBalancingEnv(TASK).bank
    agent = FeedbackAgent(images=bank)
    with pytest.raises(UserError, match="outside the bank"):
        agent.act(len(bank))
    with pytest.raises(UserError, match="pass the image's index"):
        agent.act(bank.images[0])
    with pytest.raises(UserError, match="no image bank"):
        FeedbackAgent().act(3)


def test_the_live_page_s_timing_credits_a_person_s_feedback_to_the_step_shown(tmp_path):
    from live_helpers import ScriptedListener, wait_for, wav_bytes

    from voicereward.live.feedback_source import LiveFeedback
    from voicereward.live.teacher import UploadTiming

    listener = ScriptedListener()
    source = LiveFeedback(str(tmp_path), listener, wait_seconds=0)
    source.speech.onset = lambda samples: 0.25
    env = VoiceFeedbackWrapper(
        TableBalancingEnv(TASK), source, FeedbackSchedule("consec", total=3), per="step"
    )
    agent = FeedbackAgent("shaping", images=env.unwrapped.bank)
    credited = []

    def loop():
        _, info = env.reset(seed=0)
        for _ in range(3):
            seen = info["image_index"]
            action = agent.act(seen)
            _, _, terminated, truncated, info = env.step(action)
            timing = source.last_timing
            agent.observe(timing["shown"], seen, action)
            feedback = info[INFO_KEY]
            if feedback.reward is not None:
                credited.append((timing, agent.give(feedback.reward, timing["speech_start"])))
            if terminated or truncated:
                _, info = env.reset()

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    for n in range(3):
        wait_for(lambda n=n: (w := source.snapshot()["waiting"]) and w["step"] == n)
        time.sleep(0.5)
        # the page: shown 0.45 s before sending, the recording began 0.1 s before sending
        timing = UploadTiming(time.monotonic(), recorded_ago=0.1, shown_ago=0.45)
        result = source.give_feedback(n, wav_bytes(0.5), timing)
        assert result.applied and result.timing["delay"] == pytest.approx(0.35 + 0.25)
    thread.join(20)
    assert len(credited) == 3
    for n, (timing, steps) in enumerate(credited):
        assert timing["step"] == n and timing["delay"] == pytest.approx(0.6)
        assert timing["speech_start"] - timing["shown"] == pytest.approx(timing["delay"])
        assert steps[-1][2] > 0.5  # mostly the step shown, some on the one before
    assert [w for _, _, w in credited[0][1]] == [1.0]
