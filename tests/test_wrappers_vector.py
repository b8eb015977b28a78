"""Vector environments (issue 31): a feedback budget shared across sub-environments or one per
environment, each sub-environment's trainer following its own seed, one model per process.

Gymnasium's ``SyncVectorEnv`` and ``make_vec``, Stable-Baselines3's ``make_vec_env``
(``DummyVecEnv``) in this process; ``AsyncVectorEnv`` (fork) and ``SubprocVecEnv``
(forkserver) with a budget in shared memory. Trainers here are fake (no model) except where
a test checks that the factories share one model."""

import gymnasium as gym
import numpy as np
import pytest
from rl_helpers import PHRASES, SCORES
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

from voicereward.errors import UserError
from voicereward.reward import pipeline
from voicereward.rl.env import ENV_ID, ImageConfig, TableTaskConfig
from voicereward.rl.feedback import (
    FeedbackSchedule,
    OracleTrainer,
    TextTrainer,
    text_trainer,
    voice_trainer,
)
from voicereward.rl.wrappers import INFO_KEY, FeedbackBudget, TrainerFeedback, VoiceFeedbackWrapper
from voicereward.speech import tts

SMALL = TableTaskConfig(images=ImageConfig(train_per_class=3, test_per_class=2))
EVERY_STEP = FeedbackSchedule("consec", total=1000)


def fake_text(seed=0):
    return TextTrainer(SCORES.__getitem__, PHRASES, seed, sentiment_model="fake")


def text_source():
    return TrainerFeedback(fake_text())


def wrapped(budget=None, schedule=EVERY_STEP, trainer=None):
    """The table task, every step asked about (per step) unless the budget says no."""
    source = TrainerFeedback(trainer or fake_text())
    env = gym.make(ENV_ID, task=SMALL)
    return VoiceFeedbackWrapper(env, source, schedule, per="step", budget=budget)


def per_episode(budget):
    """The table task with the default schedule (Consec-VF: the first step of 100 episodes)."""
    return VoiceFeedbackWrapper(gym.make(ENV_ID, task=SMALL), text_source(), budget=budget)


def wrapped_oracle(budget):
    """For the subprocess workers: a module-level factory (sent by reference)."""
    return wrapped(budget, trainer=OracleTrainer())


def heard(vec, steps, seed=0):
    """Reset ``vec`` with ``seed``, take ``steps`` steps of action 0: the feedbacks heard in
    each sub-environment (gymnasium's infos: a ``_voice_feedback`` mask per key)."""
    vec.reset(seed=seed)
    per_env = [[] for _ in range(vec.num_envs)]
    for _ in range(steps):
        *_, info = vec.step(np.zeros(vec.num_envs, dtype=np.int64))
        for i in np.flatnonzero(info.get("_" + INFO_KEY, [])):
            per_env[i].append(info[INFO_KEY][i])
    return per_env


def test_a_shared_budget_is_spent_once_across_a_sync_vector_env():
    budget = FeedbackBudget(7)
    vec = gym.vector.SyncVectorEnv([lambda: wrapped(budget)] * 3)
    per_env = heard(vec, 10)  # 30 steps the schedule picks, 7 feedbacks between them
    assert sum(map(len, per_env)) == 7 == budget.used
    assert [env.feedback_requested for env in vec.envs] == list(map(len, per_env))
    assert all(env.budget is budget for env in vec.envs)
    # episodes (the default) share it as well: 2 sub-environments, 5 feedbacks in all
    shared = FeedbackBudget(5)
    vec = gym.vector.SyncVectorEnv([lambda: per_episode(shared)] * 2)
    assert sum(map(len, heard(vec, 40))) == 5 == shared.used


def test_per_environment_budgets_each_hold():
    vec = gym.vector.SyncVectorEnv([lambda: wrapped(budget=4)] * 3)
    assert list(map(len, heard(vec, 10))) == [4, 4, 4]
    assert len({id(env.budget) for env in vec.envs}) == 3
    # the default: each its own, of its schedule's total
    vec = gym.vector.SyncVectorEnv([lambda: wrapped(schedule=FeedbackSchedule("consec", 3))] * 2)
    assert list(map(len, heard(vec, 10))) == [3, 3]
    assert [env.budget.total for env in vec.envs] == [3, 3]


def test_sub_environments_follow_their_own_seeds_with_make_vec():
    def make():
        return gym.make_vec(
            ENV_ID,
            num_envs=3,
            vectorization_mode="sync",
            wrappers=[lambda env: VoiceFeedbackWrapper(env, text_source(), EVERY_STEP, per="step")],
            task=SMALL,
        )

    vec = make()
    vec.reset(seed=20)
    for i, env in enumerate(vec.envs):  # sub-environment i is reset with seed 20 + i
        fresh = np.random.default_rng(20 + i).bit_generator.state
        assert env.source.trainer.rng.bit_generator.state == fresh
    first = heard(vec, 12, seed=20)
    assert heard(make(), 12, seed=20) == first
    assert len({tuple(f.transcript for f in fs) for fs in first}) > 1  # not one stream thrice


def test_sb3_make_vec_env_shares_a_budget():
    budget = FeedbackBudget(6)
    vec = make_vec_env(lambda: wrapped(budget), n_envs=3, seed=4)
    vec.reset()  # sub-environment i is reset with seed 4 + i
    trainers = [source.trainer for source in vec.get_attr("source")]
    for i, trainer in enumerate(trainers):
        assert trainer.rng.bit_generator.state == np.random.default_rng(4 + i).bit_generator.state
    asked = 0
    for _ in range(8):
        *_, infos = vec.step(np.zeros(3, dtype=np.int64))
        asked += sum(INFO_KEY in info for info in infos)
    assert asked == 6 == budget.used


def test_the_factories_share_one_model_in_a_process(monkeypatch):
    first, second = text_trainer(0), text_trainer(1)
    assert first.score_text.__self__ is second.score_text.__self__  # one sentiment model

    class CountedPipeline:  # stands in for VoiceFeedback (Whisper + MiniLM)
        built = 0

        def __init__(self, **options):
            CountedPipeline.built += 1

        def __call__(self, audio, sample_rate):
            return OracleTrainer().feedback(True)

    monkeypatch.setattr(pipeline, "VoiceFeedback", CountedPipeline)
    monkeypatch.setattr(pipeline, "_shared", {})
    monkeypatch.setattr(tts, "synthesize", lambda text, voice: np.zeros(160, np.float32))
    vec = gym.vector.SyncVectorEnv([lambda: wrapped(trainer=voice_trainer(voices=["en-us"]))] * 3)
    assert list(map(len, heard(vec, 3))) == [3, 3, 3]
    assert CountedPipeline.built == 1


def test_a_budget_in_shared_memory_is_spent_once_across_processes():
    budget = FeedbackBudget(5, across_processes=True)
    vec = gym.vector.AsyncVectorEnv([lambda: wrapped_oracle(budget)] * 2)  # fork
    try:
        assert sum(map(len, heard(vec, 8))) == 5 == budget.used
    finally:
        vec.close()
    budget = FeedbackBudget(4, across_processes=True)
    vec = make_vec_env(
        wrapped_oracle, n_envs=2, seed=0, vec_env_cls=SubprocVecEnv, env_kwargs={"budget": budget}
    )
    try:
        vec.reset()
        for _ in range(6):
            vec.step(np.zeros(2, dtype=np.int64))
        assert budget.used == 4 and budget.left == 0
    finally:
        vec.close()


def test_a_budget_of_one_process_cannot_be_spent_in_another():
    budget = FeedbackBudget(5)
    vec = gym.vector.AsyncVectorEnv([lambda: wrapped_oracle(budget)] * 2)
    try:
        vec.reset(seed=0)
        with pytest.raises(UserError, match="across_processes=True"):
            vec.step(np.zeros(2, dtype=np.int64))
    finally:
        vec.close(terminate=True)
