"""Gymnasium's and Stable-Baselines3's ``check_env`` pass on the wrapped table task with every
trainer (issue 31): a seeded reset reseeds the trainer's draws and starts the schedule over, so
the same seed and action give the same reward. The text trainer scores with its real sentiment
model; the voice trainer runs the real speech pipeline (TTS, Whisper, MiniLM: loaded once for
the module, one voice and two phrases of each sign, so at most four clips are heard)."""

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from voicereward.rl.env import ENV_ID, ImageConfig, TableTaskConfig
from voicereward.rl.feedback import (
    FeedbackSchedule,
    OracleTrainer,
    SignFlipTrainer,
    text_trainer,
    voice_trainer,
)
from voicereward.rl.wrappers import TrainerFeedback, VoiceFeedbackWrapper

SMALL = TableTaskConfig(images=ImageConfig(train_per_class=3, test_per_class=2))


@pytest.fixture(scope="module")
def trainers():
    """Each trainer kind, made on first use and kept for the module (one model load each)."""
    made = {}

    def get(kind):
        if kind not in made:
            if kind == "oracle":
                made[kind] = OracleTrainer()
            elif kind == "text":
                made[kind] = text_trainer(seed=0)
            elif kind == "text, sign flipped":
                made[kind] = SignFlipTrainer(text_trainer(seed=0), 0.5, seed=0)
            else:
                voice = voice_trainer(seed=0, voices=["en-us"])
                voice.positive, voice.negative = voice.positive[:2], voice.negative[:2]
                made[kind] = voice
        return made[kind]

    return get


def wrapped_table(trainer, per):
    table = gym.make(ENV_ID, task=SMALL, render_mode="rgb_array").unwrapped
    return VoiceFeedbackWrapper(
        table, TrainerFeedback(trainer), FeedbackSchedule("consec"), per=per
    )


@pytest.mark.parametrize("per", ["episode", "step"])
@pytest.mark.parametrize("kind", ["oracle", "text", "text, sign flipped", "voice"])
def test_both_checkers_pass_with_every_trainer(trainers, kind, per):
    trainer = trainers(kind)
    env = wrapped_table(trainer, per)
    gymnasium_check_env(env)
    sb3_check_env(wrapped_table(trainer, per))
    assert env.feedback_requested > 0
    if kind == "voice":  # heard through the pipeline: its own records, with a transcript
        assert trainer.records and all(r.asr_engine != "none" for r in trainer.records.values())


def test_the_readmes_cartpole_example_passes_both_checkers(trainers):
    def example():
        return VoiceFeedbackWrapper(
            gym.make("CartPole-v1").unwrapped,
            TrainerFeedback(trainers("text"), is_good=lambda s: abs(s.next_observation[2]) < 0.05),
            FeedbackSchedule("prdc", total=100, period=100, per_period=10),
            per="step",
        )

    gymnasium_check_env(example(), skip_render_check=True)  # CartPole renders with pygame
    sb3_check_env(example())


def test_without_reseeding_the_checker_fails(trainers):
    # the control: the trainer's stream going on across seeded resets, as before issue 31
    source = TrainerFeedback(trainers("text"))
    source.reseed = lambda seed: None
    table = gym.make(ENV_ID, task=SMALL, render_mode="rgb_array").unwrapped
    with pytest.raises(AssertionError, match="Deterministic step rewards"):
        gymnasium_check_env(VoiceFeedbackWrapper(table, source))
