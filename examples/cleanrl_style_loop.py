"""A CleanRL-style DQN loop on the table-balancing task that calls ``to_reward`` itself.

No wrapper: the loop is the whole algorithm in one file (epsilon-greedy, a replay buffer, a
target network, the TD loss), and the human's feedback is one library call,
``f = to_reward(audio, sample_rate=...)``, added to the reward as in Algorithm 1
(``r_t <- r_t + f_t``) after the first action of the first ``--feedbacks`` episodes. Here the
audio is a dataset phrase spoken by espeak-ng, standing in for a microphone recording.

    python examples/cleanrl_style_loop.py --steps 20000
"""

from __future__ import annotations

import argparse
import random
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

import voicereward.env  # noqa: F401  (registers voicereward/TableBalancing-v0)
from voicereward import tts
from voicereward.audio import SAMPLE_RATE
from voicereward.corpora import load_dataset
from voicereward.dqn import accuracy_of_actions
from voicereward.feedback import FeedbackSchedule
from voicereward.reward import to_reward


@dataclass
class Args:
    steps: int = 20_000
    """environment steps"""
    feedbacks: int = 100
    """episodes with spoken feedback, from the start (Consec-VF)"""
    seed: int = 0
    learning_rate: float = 1e-3
    buffer_size: int = 5000
    """replay buffer size (images are 65 kB each)"""
    batch_size: int = 32
    gamma: float = 0.9
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    exploration_fraction: float = 0.3
    """fraction of the steps over which epsilon decays"""
    learning_starts: int = 500
    train_frequency: int = 1
    target_network_frequency: int = 250


class QNetwork(nn.Module):
    """Small CNN: uint8 HWC images -> one Q-value per action."""

    def __init__(self, n_actions: int) -> None:
        super().__init__()
        self.network = nn.Sequential(
            nn.Conv2d(3, 16, 5, stride=2),
            nn.ReLU(),
            nn.Conv2d(16, 32, 5, stride=2),
            nn.ReLU(),
            nn.AdaptiveAvgPool2d(4),
            nn.Flatten(),
            nn.Linear(32 * 16, 64),
            nn.ReLU(),
            nn.Linear(64, n_actions),
        )

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.network(images.permute(0, 3, 1, 2).float() / 255.0)


def linear_schedule(start: float, end: float, duration: int, t: int) -> float:
    return max(end, start + (end - start) * t / max(duration, 1))


def parse_args(argv: list[str] | None) -> Args:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for name, value in vars(Args()).items():
        parser.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value)
    return Args(**vars(parser.parse_args(argv)))


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng([args.seed, 2])  # the simulated human's choices

    env = gym.make(voicereward.env.ENV_ID)
    n_actions = env.action_space.n
    q_network = QNetwork(n_actions)
    target_network = QNetwork(n_actions)
    target_network.load_state_dict(q_network.state_dict())
    optimizer = torch.optim.Adam(q_network.parameters(), lr=args.learning_rate)

    shape = env.observation_space.shape
    size = min(args.buffer_size, args.steps)
    observations = np.zeros((size, *shape), np.uint8)
    next_observations = np.zeros((size, *shape), np.uint8)
    actions = np.zeros(size, np.int64)
    rewards = np.zeros(size, np.float32)
    dones = np.zeros(size, np.float32)

    phrases = load_dataset()
    positive = [p.text for p in phrases if p.label > 0]
    negative = [p.text for p in phrases if p.label < 0]
    schedule = FeedbackSchedule("consec", total=args.feedbacks)
    heard = understood = 0

    observation, _ = env.reset(seed=args.seed)
    episode, t = 0, 0
    for step in range(args.steps):
        epsilon = linear_schedule(
            args.epsilon_start, args.epsilon_end, int(args.exploration_fraction * args.steps), step
        )
        if random.random() < epsilon:
            action = env.action_space.sample()
        else:
            with torch.no_grad():
                action = int(q_network(torch.from_numpy(observation[None])).argmax())
        next_observation, reward, terminated, truncated, info = env.step(action)

        # the human's feedback: r_t <- r_t + f_t (None: not understood, nothing added)
        if t == 0 and schedule.selects(episode):
            pool = positive if info["target_reached"] else negative
            audio = tts.synthesize(pool[rng.integers(len(pool))], "en-us")
            feedback = to_reward(audio, sample_rate=SAMPLE_RATE)
            heard += 1
            if feedback is not None:
                understood += 1
                reward += feedback

        slot = step % size
        observations[slot], next_observations[slot] = observation, next_observation
        actions[slot], rewards[slot], dones[slot] = action, reward, float(terminated)
        observation, t = next_observation, t + 1
        if terminated or truncated:
            observation, _ = env.reset()
            episode, t = episode + 1, 0

        if step >= args.learning_starts and step % args.train_frequency == 0:
            batch = np.random.randint(0, min(step + 1, size), args.batch_size)
            with torch.no_grad():
                next_q = (
                    target_network(torch.from_numpy(next_observations[batch])).max(dim=1).values
                )
                target = torch.from_numpy(rewards[batch]) + args.gamma * next_q * (
                    1 - torch.from_numpy(dones[batch])
                )
            q = q_network(torch.from_numpy(observations[batch]))
            q = q.gather(1, torch.from_numpy(actions[batch])[:, None]).squeeze(1)
            loss = F.mse_loss(q, target)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        if step % args.target_network_frequency == 0:
            target_network.load_state_dict(q_network.state_dict())

    # per state, the share of held-out images on which the greedy action is the optimal one
    test = gym.make(voicereward.env.ENV_ID, split="test").unwrapped
    with torch.no_grad():
        greedy = np.concatenate(
            [
                q_network(torch.from_numpy(chunk)).argmax(1).numpy()
                for chunk in np.array_split(test.bank.images, 10)
            ]
        )
    accuracy = accuracy_of_actions(greedy, test.bank.labels, test.task)
    print(f"{episode} episodes; feedback: {understood} understood of {heard} spoken")
    shown = ", ".join(f"{state} {share:.0%}" for state, share in accuracy.items())
    print(f"greedy accuracy on held-out images: {shown}")


if __name__ == "__main__":
    main()
