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
from voicereward.rl.feedback import FeedbackSchedule, OracleTrainer, SignFlipTrainer, TextTrainer
from voicereward.rl.wrappers import (
    INFO_KEY,
    AudioFeedback,
    FeedbackBudget,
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


def text_source(seed=0):
    return TrainerFeedback(TextTrainer(SCORES.__getitem__, PHRASES, seed, sentiment_model="fake"))


def heard(env, episodes, seed=None, action=0):
    """Reset (with ``seed`` the first time) and run ``episodes`` episodes of one action: per
    feedback step its (episode, reward, transcript)."""
    rows = []
    for episode in range(episodes):
        env.reset(seed=seed if episode == 0 else None)
        done = False
        while not done:
            _, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            if INFO_KEY in info:
                rows.append((env._episode, reward, info[INFO_KEY].transcript))
    return rows


def test_a_seeded_reset_starts_the_trainer_and_the_schedule_over_from_the_seed():
    schedule = FeedbackSchedule("prdc", total=50, period=3, per_period=2)
    env = VoiceFeedbackWrapper(gym.make(ENV_ID, task=SMALL), text_source(seed=0), schedule)
    first = heard(env, 6, seed=11)
    assert [row[0] for row in first] == [0, 1, 3, 4]  # the schedule's episodes
    assert heard(env, 6, seed=11) == first  # the same seed: the same feedback, from episode 0
    # a wrapper whose trainer was made with another seed hears the same once seeded
    other = VoiceFeedbackWrapper(gym.make(ENV_ID, task=SMALL), text_source(seed=99), schedule)
    assert heard(other, 6, seed=11) == first
    # the phrases drawn are those of a trainer made with the reset's seed
    trainer = TextTrainer(SCORES.__getitem__, PHRASES, seed=11)
    goods = [SCORES[text] > 0 for *_, text in first]
    assert [text for *_, text in first] == [trainer.feedback(g).transcript for g in goods]
    # without a seed, reset goes on: the next episodes, the trainer's stream continued
    later = heard(env, 6)
    assert [row[0] for row in later] == [6, 7, 9, 10]
    assert heard(other, 6) == later
    assert env.feedback_requested == 12 and env.budget.used == 12


def test_a_seeded_reset_reseeds_sign_flips_too():
    def make():
        flips = SignFlipTrainer(TextTrainer(SCORES.__getitem__, PHRASES, 0), 0.5, seed=0)
        return VoiceFeedbackWrapper(
            gym.make(ENV_ID, task=SMALL), TrainerFeedback(flips), FeedbackSchedule("consec", 40)
        )

    env = make()
    rewards = heard(env, 20, seed=5)
    assert heard(env, 20, seed=5) == rewards == heard(make(), 20, seed=5)
    assert rewards != heard(env, 20, seed=6)


def test_the_budget_caps_feedback_and_seeded_resets_do_not_refill_it():
    # default: the schedule's total, over the wrapper's life
    env = VoiceFeedbackWrapper(
        gym.make(ENV_ID, task=SMALL), text_source(), FeedbackSchedule("consec", 3)
    )
    assert len(heard(env, 2, seed=0)) == 2
    assert len(heard(env, 5, seed=0)) == 1  # the schedule starts over, the budget does not
    assert (env.budget.used, env.budget.left, env.wants_feedback()) == (3, 0, False)
    assert env.feedback_requested == 3
    # a number: a budget of its own, below the schedule's
    small = VoiceFeedbackWrapper(
        gym.make(ENV_ID, task=SMALL), text_source(), FeedbackSchedule("consec", 10), budget=2
    )
    assert len(heard(small, 10, seed=0)) == 2 and small.budget.total == 2
    # abstentions spend the budget too: the human spoke
    shared = FeedbackBudget(3)
    env = VoiceFeedbackWrapper(gym.make("CartPole-v1"), Recorder([None]), budget=shared)
    run(env, 300)
    assert (env.feedback_abstained, shared.used, shared.left) == (3, 3, 0)
    assert repr(shared) == "FeedbackBudget(total=3, used=3)"
    with pytest.raises(UserError, match=">= 0"):
        FeedbackBudget(-1)
