"""VoiceFeedbackWrapper: feedback only on scheduled steps, None adds nothing, the record in
info, counts; on the table task and on a classic-control environment (CartPole)."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from rl_helpers import PHRASES, SCORES

from voicereward.errors import UserError
from voicereward.reward.pipeline import Feedback
from voicereward.rl.env import ENV_ID, ImageConfig, TableTaskConfig
from voicereward.rl.feedback import FeedbackSchedule, OracleTrainer, TextTrainer
from voicereward.rl.wrappers import (
    INFO_KEY,
    AudioFeedback,
    Step,
    TrainerFeedback,
    VoiceFeedbackWrapper,
    no_feedback,
)

SMALL = TableTaskConfig(images=ImageConfig(train_per_class=3, test_per_class=2))


class Recorder:
    """A source that hands out the given values in turn and remembers the steps it saw."""

    def __init__(self, values):
        self.values = list(values)
        self.steps: list[Step] = []

    def __call__(self, step: Step) -> Feedback:
        self.steps.append(step)
        value = self.values[(len(self.steps) - 1) % len(self.values)]
        if value is None:
            return no_feedback("not understood (test)")
        return OracleTrainer(value).feedback(True)


def run(env, n_steps, seed=0):
    """Fixed actions (0, 1, 0, 1, ...) for n_steps, resetting on episode end: per step the
    (reward, info, episode, t)."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    rows, episode, t = [], 0, 0
    for i in range(n_steps):
        _, reward, terminated, truncated, info = env.step(i % 2)
        rows.append((float(reward), info, episode, t))
        t += 1
        if terminated or truncated:
            env.reset()
            episode, t = episode + 1, 0
    return rows


@pytest.mark.parametrize(
    "make", [lambda: gym.make("CartPole-v1"), lambda: gym.make(ENV_ID, task=SMALL)]
)
def test_feedback_only_on_the_first_step_of_scheduled_episodes(make):
    source = Recorder([0.5, -0.25])
    schedule = FeedbackSchedule("consec", total=3)
    wrapped = run(VoiceFeedbackWrapper(make(), source, schedule), 200)
    plain = run(make(), 200)
    added = 0
    for (reward, info, episode, t), (env_reward, _, plain_episode, _) in zip(
        wrapped, plain, strict=True
    ):
        assert episode == plain_episode  # feedback changes the reward only, not the dynamics
        if t == 0 and episode < 3:
            feedback = info[INFO_KEY]
            assert reward == pytest.approx(env_reward + feedback.reward)
            added += 1
        else:
            assert INFO_KEY not in info and reward == env_reward
    assert added == 3 == len(source.steps)
    assert [(s.episode, s.t) for s in source.steps] == [(0, 0), (1, 0), (2, 0)]


def test_none_adds_nothing_and_is_counted_as_abstained():
    env = VoiceFeedbackWrapper(
        gym.make("CartPole-v1"), Recorder([1.0, None]), FeedbackSchedule("consec", total=4)
    )
    wrapped, plain = run(env, 300), run(gym.make("CartPole-v1"), 300)
    given = [
        (r, info[INFO_KEY], p)
        for (r, info, _, _), (p, *_) in zip(wrapped, plain, strict=True)
        if t0(info)
    ]
    assert [f.reward for _, f, _ in given] == [1.0, None, 1.0, None]
    for reward, feedback, env_reward in given:
        assert reward == env_reward + (feedback.reward or 0.0)
        assert (feedback.reason is None) == (feedback.reward is not None)
    assert (env.feedback_requested, env.feedback_given, env.feedback_abstained) == (4, 2, 2)
    assert env.feedback_sum == 2.0


def t0(info):
    return INFO_KEY in info


def test_per_step_schedules_pick_the_schedules_indices():
    schedule = FeedbackSchedule("prdc", total=7, period=10, per_period=3)
    source = Recorder([0.1])
    run(VoiceFeedbackWrapper(gym.make("CartPole-v1"), source, schedule, per="step"), 60)
    assert [s.index for s in source.steps] == list(schedule.episodes(60))


def test_the_step_shows_the_transition():
    source = Recorder([0.1])
    env = VoiceFeedbackWrapper(gym.make("CartPole-v1"), source, FeedbackSchedule("consec", 1))
    first, _ = env.reset(seed=3)
    second, reward, *_ = env.step(1)
    (step,) = source.steps
    assert np.array_equal(step.observation, first) and np.array_equal(step.next_observation, second)
    assert (step.action, step.reward, step.episode, step.t, step.index) == (1, 1.0, 0, 0, 0)
    assert reward == 1.1


def test_a_trainer_judges_with_the_callers_was_this_step_good():
    # CartPole: good when the step brought the pole closer to upright
    def upright(step):
        return abs(step.next_observation[2]) < abs(step.observation[2])

    trainer = TextTrainer(SCORES.__getitem__, PHRASES, seed=0, sentiment_model="fake")
    source = TrainerFeedback(trainer, is_good=upright)
    env = VoiceFeedbackWrapper(gym.make("CartPole-v1"), source, FeedbackSchedule("consec", 200))
    rows = run(env, 400)
    seen = {True: 0, False: 0}
    for _, info, _, _ in rows:
        if INFO_KEY in info:
            feedback = info[INFO_KEY]
            good = feedback.transcript in ("well done", "fine")
            assert (
                feedback.reward == SCORES[feedback.transcript]
                and feedback.sentiment_model == "fake"
            )
            seen[good] += 1
    assert seen[True] > 0 and seen[False] > 0 and sum(seen.values()) == env.feedback_given


def test_the_default_judge_is_the_table_tasks_target():
    env = VoiceFeedbackWrapper(
        gym.make(ENV_ID, task=SMALL), TrainerFeedback(OracleTrainer()), FeedbackSchedule("consec")
    )
    for _, info, _, _ in run(env, 100):
        if INFO_KEY in info:
            assert info[INFO_KEY].reward == (1.0 if info["target_reached"] else -1.0)
    cartpole = VoiceFeedbackWrapper(gym.make("CartPole-v1"), TrainerFeedback(OracleTrainer()))
    cartpole.reset(seed=0)
    with pytest.raises(UserError, match="is_good"):
        cartpole.step(0)


def test_audio_clips_are_heard_in_order_until_they_run_out():
    heard = []

    def listener(audio, sample_rate):
        heard.append((audio, sample_rate))
        return OracleTrainer(0.5).feedback(audio == "good.wav")

    source = AudioFeedback(["good.wav", "bad.wav"], listener)
    env = VoiceFeedbackWrapper(gym.make("CartPole-v1"), source, FeedbackSchedule("consec", 3))
    values = [info[INFO_KEY].reward for _, info, _, _ in run(env, 300) if INFO_KEY in info]
    assert values == [0.5, -0.5, None]
    assert heard == [("good.wav", None), ("bad.wav", None)]
    assert env.feedback_abstained == 1


def test_a_microphone_callable_gets_the_step_and_may_stay_silent():
    def microphone(step):
        return None if step.episode == 1 else np.zeros(1600, np.float32)

    source = AudioFeedback(microphone, lambda audio, rate: OracleTrainer().feedback(True), 16000)
    env = VoiceFeedbackWrapper(gym.make("CartPole-v1"), source, FeedbackSchedule("consec", 3))
    rows = [info[INFO_KEY] for _, info, _, _ in run(env, 300) if INFO_KEY in info]
    assert [f.reward for f in rows] == [1.0, None, 1.0]
    assert rows[1].reason == "no audio for this step"
    with pytest.raises(UserError, match="list"):
        AudioFeedback("one_clip.wav")


def test_bad_arguments_and_steps_before_reset_are_user_errors():
    with pytest.raises(UserError, match="per"):
        VoiceFeedbackWrapper(gym.make("CartPole-v1"), Recorder([1.0]), per="minute")
    env = VoiceFeedbackWrapper(gym.make("CartPole-v1").unwrapped, Recorder([1.0]))
    with pytest.raises(UserError, match="reset"):
        env.step(0)


def judged_by_action(step: Step) -> Feedback:
    """Deterministic in the transition, as the checker's determinism test needs: no
    feedback after action 0, oracle feedback after action 1."""
    if step.action == 0:
        return no_feedback("not understood (test)")
    return OracleTrainer().feedback(bool(step.reward > 0))


@pytest.mark.parametrize("per", ["episode", "step"])
def test_wrapped_environments_pass_the_gymnasium_checker(per):
    schedule = FeedbackSchedule("consec", total=1000)
    table = gym.make(ENV_ID, task=SMALL, render_mode="rgb_array").unwrapped
    check_env(VoiceFeedbackWrapper(table, TrainerFeedback(OracleTrainer()), schedule, per=per))
    cartpole = gym.make("CartPole-v1").unwrapped
    # CartPole renders with pygame (not installed); the wrapper does not touch rendering
    wrapped = VoiceFeedbackWrapper(cartpole, judged_by_action, schedule, per=per)
    check_env(wrapped, skip_render_check=True)
