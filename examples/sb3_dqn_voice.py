"""Stable-Baselines3 DQN on the table-balancing task, with simulated *voice* feedback.

``voicereward/TableBalancing-v0`` is wrapped with :class:`VoiceFeedbackWrapper`: in the first
``--feedbacks`` episodes (the paper's Consec-VF schedule) a simulated trainer watches the
robot's first action and speaks a dataset phrase, positive when the table is balanced,
negative otherwise. The clip is synthesised (espeak-ng), recognised (Whisper) and scored
(MiniLM): recognition errors reach the agent as they would with a person. Each (voice,
phrase) clip goes through the pipeline once.

    python examples/sb3_dqn_voice.py --steps 20000
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from stable_baselines3 import DQN

import voicereward.env  # noqa: F401  (registers voicereward/TableBalancing-v0)
from voicereward.dqn import accuracy_of_actions
from voicereward.feedback import FeedbackSchedule, voice_trainer
from voicereward.wrappers import INFO_KEY, TrainerFeedback, VoiceFeedbackWrapper


class PrintHeard(gym.Wrapper):
    """Prints what the wrapper heard, the first few times."""

    def __init__(self, env: gym.Env, limit: int) -> None:
        super().__init__(env)
        self.limit = limit

    def step(self, action):
        result = self.env.step(action)
        feedback = result[4].get(INFO_KEY)
        if feedback is not None and self.limit > 0:
            self.limit -= 1
            value = "none" if feedback.reward is None else f"{feedback.reward:+.2f}"
            print(f"heard {feedback.transcript!r}: feedback {value}")
        return result


def held_out_accuracy(model: DQN) -> dict[str, float]:
    """Per state, the share of held-out images on which the greedy action is the optimal one
    (the project's convergence measure, :func:`voicereward.dqn.accuracy_of_actions`)."""
    test = gym.make(voicereward.env.ENV_ID, split="test").unwrapped
    actions, _ = model.predict(test.bank.images, deterministic=True)
    return accuracy_of_actions(np.asarray(actions), test.bank.labels, test.task)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20_000, help="environment steps to learn")
    parser.add_argument("--feedbacks", type=int, default=100, help="feedback episodes (Consec-VF)")
    parser.add_argument("--voices", default="en-us,en-gb,en-us+f3", help="espeak-ng voices")
    parser.add_argument("--buffer", type=int, default=5000, help="replay buffer size")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    trainer = voice_trainer(args.seed, voices=args.voices.split(","))
    env = VoiceFeedbackWrapper(
        gym.make(voicereward.env.ENV_ID),
        TrainerFeedback(trainer),  # good = info["target_reached"], the table is balanced
        FeedbackSchedule("consec", total=args.feedbacks),
    )
    model = DQN(
        "CnnPolicy",
        PrintHeard(env, limit=5),
        buffer_size=min(args.buffer, args.steps),  # images are 65 kB each
        learning_starts=min(1000, args.steps // 2),
        target_update_interval=500,
        exploration_fraction=0.3,
        seed=args.seed,
        verbose=0,
    )
    model.learn(total_timesteps=args.steps)
    print(
        f"feedback: {env.feedback_given} given (sum {env.feedback_sum:+.2f}), "
        f"{env.feedback_abstained} not understood, of {env.feedback_requested} asked"
    )
    accuracy = held_out_accuracy(model)
    shown = ", ".join(f"{state} {share:.0%}" for state, share in accuracy.items())
    print(f"greedy accuracy on held-out images: {shown}")


if __name__ == "__main__":
    main()
