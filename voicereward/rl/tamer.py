"""TAMER: learn a model of the trainer's feedback and act greedily on it.

Knox & Stone (2009) call it *Training an Agent Manually via Evaluative Reinforcement*: the
agent does not learn a value of the future from a reward; it learns ``H(s, a)``, the feedback
the person would give for action ``a`` in state ``s``, and takes the action the person would
like best. Deep TAMER (Warnell et al. 2018) made ``H`` a CNN over images and kept every
feedback in a replay buffer (:mod:`voicereward.rl.feedback_replay`). Here:

1. ``H`` is the DQN's own CNN (:class:`~voicereward.rl.dqn.QNetwork`, one output per action);
2. a feedback of value ``h`` (in [-1, 1]) is credited to the recent steps by the credit
   window (:mod:`voicereward.rl.credit`): each step ``k`` gets weight ``w_k``;
3. every credited step joins the replay, and ``updates_per_feedback`` minibatches of it take
   one gradient step each on the credit-weighted squared error
   ``sum_k w_k (H(s_k, a_k) - h_k)^2 / sum_k w_k``;
4. the policy is greedy on ``H``, with no exploration of its own: a wrong action earns
   criticism, which lowers its ``H`` until another action looks better.

**TAMER+RL** (Knox & Stone 2010, "action biasing"): where the environment has a reward, a
Q-learner learns from it as in Algorithm 1 and the agent acts on ``Q(s, a) + bias * H(s, a)``,
so a few feedbacks steer the reward learner from the start; once the person falls silent the
bias is annealed (Knox & Stone anneal it too), since ``H`` learned from a hundred feedbacks
can be wrong in a state, and a permanent bias would keep that mistake for ever while ``Q``
learns the truth from the reward.

**Advice** (issue 30, :mod:`voicereward.rl.advice`): a correction credited to a step names
the set ``A`` of actions among which the right one is. ``H`` models what the person would
say of each action, so each credited step gives targets for several actions of its image,
with the step's credit: ``-|h|`` for every action outside ``A`` (exactly one action is right,
and it is in ``A``: the person would have criticised the others), and ``+|h|`` for the
advised action when ``A`` is one action ("hold it": ``keep``); the actions of a larger set
get none (the advice does not say which of them the person would praise)
(:func:`~voicereward.rl.advice.add_action_targets`). With no advice, nothing changes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from voicereward.errors import UserError
from voicereward.rl.advice import add_action_targets
from voicereward.rl.dqn import NetworkConfig, QNetwork, make_optimizer
from voicereward.rl.feedback_replay import FeedbackReplay


@dataclass(frozen=True)
class TamerConfig:
    """The feedback model's training.

    :param optimizer: optimizer of ``H`` (any of :data:`~voicereward.rl.dqn.OPTIMIZERS`);
        Adam, as in Deep TAMER, whatever the reward learner uses
    :param learning_rate: its step size
    :param batch_size: replayed samples per gradient step
    :param updates_per_feedback: gradient steps after each feedback (Deep TAMER also
        replays at a fixed rate; here the person's feedback is the only new information, so
        training happens when it arrives)
    :param replay_capacity: credited samples kept
    :param bias: TAMER+RL's weight of ``H`` against ``Q`` where a reward exists
    :param temperature: 0: greedy on ``H`` (TAMER); above 0: actions drawn from
        ``softmax(H / temperature)``
    """

    optimizer: str = "adam"
    learning_rate: float = 0.001
    batch_size: int = 32
    updates_per_feedback: int = 10
    replay_capacity: int = 10_000
    bias: float = 1.0
    temperature: float = 0.0

    def __post_init__(self) -> None:
        if self.batch_size < 1 or self.updates_per_feedback < 0:
            raise UserError("TAMER needs batch_size >= 1 and updates_per_feedback >= 0")


class TamerLearner:
    """``H(s, a)`` learned from credited feedback; the policy is greedy on it.

    :param inputs: the preprocessed image bank (:meth:`QNetwork.preprocess`) that
        observation indices refer to
    :param config: how ``H`` is trained
    :param network: its CNN's shape (the DQN's by default)
    :param seed: seeds the replay's draws (the network's weights follow ``torch``'s seed)
    """

    name = "tamer"

    def __init__(
        self,
        inputs: torch.Tensor,
        config: TamerConfig | None = None,
        network: NetworkConfig | None = None,
        seed: int = 0,
    ) -> None:
        self.config = config or TamerConfig()
        self.inputs = inputs
        self.model = QNetwork(network)
        self.optimizer = make_optimizer(
            self.config.optimizer, self.model.parameters(), self.config.learning_rate
        )
        self.replay = FeedbackReplay(self.config.replay_capacity, seed)
        self.updates = 0

    def scores(
        self, inputs: torch.Tensor, q_values: torch.Tensor | None = None, weight: float = 1.0
    ) -> torch.Tensor:
        """Action scores whose argmax is the policy: ``H``, or ``Q + weight * bias * H``
        (TAMER+RL; ``weight`` anneals the bias, :func:`voicereward.rl.teaching.feedback_weight`)."""
        with torch.no_grad():
            h = self.model.q_values(inputs)
        return h if q_values is None else q_values + weight * self.config.bias * h

    def choose(self, scores: torch.Tensor, rng) -> int:
        """Greedy on the scores, or (``temperature > 0``) a Boltzmann draw: an action
        criticised in other states still gets tried where it may be right."""
        if self.config.temperature <= 0:
            return int(scores.argmax())
        p = torch.softmax(scores.double() / self.config.temperature, dim=0).numpy()
        return int(rng.choice(len(p), p=p / p.sum()))

    def feedback(
        self,
        observations: Sequence[int],
        actions: Sequence[int],
        value: float,
        weights,
        advised: Sequence[frozenset[int] | None] | None = None,
    ) -> None:
        """Learn from one feedback credited to steps (observation index, action, weight).

        :param advised: per credited step, the actions a correction names as possibly right
            there (:func:`voicereward.rl.advice.advised_actions`), or None (an evaluation, or
            advice that says nothing about that step's action)"""
        if advised is None or all(a is None for a in advised):
            self.replay.add(observations, actions, value, weights)
            added = len(observations)
        else:
            n_actions = self.model.head[-1].out_features
            weights = [float(w) for w in weights]
            added = add_action_targets(
                self.replay, observations, actions, value, weights, advised, n_actions
            )
        for _ in range(self.config.updates_per_feedback):
            obs, acts, values, w = self.replay.sample(self.config.batch_size, newest=added)
            predicted = self.model.q_values(self.inputs[obs]).gather(1, acts[:, None])[:, 0]
            loss = (w * (predicted - values) ** 2).sum() / w.sum().clamp_min(1e-8)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
            self.updates += 1
