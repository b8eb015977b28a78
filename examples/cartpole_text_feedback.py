"""Any gymnasium environment with a simulated trainer's feedback: SB3 DQN on CartPole-v1.

The wrapper asks a text trainer about the steps the schedule selects (10 in every 100 steps,
``--feedbacks`` in all). The trainer judges a step good when it brought the pole closer to
upright and says a positive dataset phrase, else a negative one; the phrase's sentiment
score (the embedded MiniLM model) is added to the step's reward. Swap ``text_trainer`` for
``voice_trainer`` to send the phrase through speech synthesis and recognition too.

    python examples/cartpole_text_feedback.py --steps 20000
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from stable_baselines3 import DQN

from voicereward.feedback import FeedbackSchedule, text_trainer
from voicereward.wrappers import Step, TrainerFeedback, VoiceFeedbackWrapper


def pole_straightened(step: Step) -> bool:
    """Was this step good? The pole's angle (observation[2]) got closer to upright."""
    return abs(step.next_observation[2]) < abs(step.observation[2])


def evaluate(model: DQN, episodes: int, seed: int) -> float:
    """Mean return of the greedy policy on the plain environment (no feedback)."""
    env = gym.make("CartPole-v1")
    returns = []
    for episode in range(episodes):
        observation, _ = env.reset(seed=seed + 1000 + episode)
        done, total = False, 0.0
        while not done:
            action, _ = model.predict(observation, deterministic=True)
            observation, reward, terminated, truncated, _ = env.step(int(action))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20_000, help="environment steps to learn")
    parser.add_argument("--feedbacks", type=int, default=100, help="feedbacks in all")
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    schedule = FeedbackSchedule("prdc", total=args.feedbacks, period=100, per_period=10)
    source = TrainerFeedback(text_trainer(args.seed), is_good=pole_straightened)
    env = VoiceFeedbackWrapper(gym.make("CartPole-v1"), source, schedule, per="step")
    model = DQN(
        "MlpPolicy",
        env,
        learning_starts=min(1000, args.steps // 2),
        exploration_fraction=0.2,
        seed=args.seed,
        verbose=0,
    )
    model.learn(total_timesteps=args.steps)
    print(
        f"feedback: {env.feedback_given} given (sum {env.feedback_sum:+.2f}), "
        f"{env.feedback_abstained} abstained, of {env.feedback_requested} asked"
    )
    score = evaluate(model, args.eval_episodes, args.seed)
    print(f"greedy return over {args.eval_episodes} episodes: {score:.1f}")


if __name__ == "__main__":
    main()
