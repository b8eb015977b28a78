"""The reward learner of the teaching loop: Algorithm 1's Q-network, one TD step per transition.

:func:`voicereward.rl.dqn.train` is the paper's whole run, read top to bottom; this is the
same learner as an object that a loop steps one transition at a time, so the feedback
learners (:mod:`~voicereward.rl.tamer`, :mod:`~voicereward.rl.policy_shaping`) can be combined
with it where the environment has a reward, and the paper's reward shaping (``r + f``) can
run on feedback that arrives late (:mod:`voicereward.rl.teaching`). The target and loss are
:mod:`voicereward.rl.td`'s, as for every trainer.
"""

from __future__ import annotations

import torch

from voicereward.rl.dqn import NetworkConfig, QNetwork, make_optimizer, sync_target
from voicereward.rl.td import transition_loss


class QLearner:
    """A Q-network and its target network, trained per transition.

    :param inputs: the preprocessed image bank that observation indices refer to
    :param optimizer: one of :data:`~voicereward.rl.dqn.OPTIMIZERS`
    :param learning_rate: its step size (Table 3: 0.001)
    :param gamma: the discount factor (Table 3: 0.9)
    :param target_sync_steps: updates between copies into the target network (Algorithm 1: 5)
    :param network: the CNN's shape
    """

    def __init__(
        self,
        inputs: torch.Tensor,
        optimizer: str = "adam",
        learning_rate: float = 0.001,
        gamma: float = 0.9,
        target_sync_steps: int = 5,
        network: NetworkConfig | None = None,
    ) -> None:
        self.inputs = inputs
        self.q_network = QNetwork(network)
        self.target_network = QNetwork(network)
        sync_target(self.target_network, self.q_network)
        self.optimizer = make_optimizer(optimizer, self.q_network.parameters(), learning_rate)
        self.gamma, self.target_sync_steps = gamma, target_sync_steps
        self.updates = 0

    def q_values(self, inputs: torch.Tensor) -> torch.Tensor:
        """``Q(s, .)`` of preprocessed inputs, without a graph."""
        with torch.no_grad():
            return self.q_network.q_values(inputs)

    def update(
        self, obs: int, action: int, reward: float, terminated: bool, next_obs: int
    ) -> float:
        """One gradient step on the transition's squared TD error; returns the loss."""
        q_values = self.q_network.q_values(self.inputs[obs : obs + 1])
        next_input = self.inputs[next_obs : next_obs + 1]
        loss = transition_loss(
            q_values, action, reward, terminated, next_input, self.target_network, self.gamma
        )
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.updates += 1
        if self.updates % self.target_sync_steps == 0:
            sync_target(self.target_network, self.q_network)
        return loss.item()
