"""Algorithm 1's one-step TD target and its loss, the one definition every trainer uses.

The target is ``y = r + gamma * max_a' Q_target(s', a')`` while the episode goes on and
``y = r`` where it terminated (a truncated episode still bootstraps: its last state is not
terminal); the loss is the squared TD error ``(y - Q(s, a))^2``. The single-run trainer
(:func:`voicereward.rl.dqn.train`, with or without its replay buffer), the batched ensemble
(:func:`voicereward.rl.ensemble.train_ensemble`) and the live session
(:class:`voicereward.live.session.LiveSession`) all compute it here, so that they cannot drift
apart: the live session and ``dqn.train`` must give the same weights bit for bit, and the
ensemble must equal its runs trained one by one.

Every form below does the same float32 operations in the same order (``gamma * next``, then
``r + that``; the squared error as ``F.mse_loss`` computes it), one transition at a time or
on stacked tensors, so where a trainer stands does not change a bit of its arithmetic.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def td_target(
    reward: torch.Tensor,
    terminated: torch.Tensor | bool,
    next_value: torch.Tensor | None,
    gamma: float,
) -> torch.Tensor:
    """The TD target ``y``: ``r + gamma * max_a' Q_target(s', a')``, or ``r`` if terminated.

    :param reward: ``r`` per transition (float32: the environment's reward plus any feedback)
    :param terminated: per transition (a bool tensor shaped like ``reward``), or one bool for
        a single transition
    :param next_value: ``max_a' Q_target(s', a')`` per transition (ignored where terminated);
        a single terminated transition needs none (None), so its target network pass can be
        skipped
    :param gamma: the discount factor
    """
    if not torch.is_tensor(terminated) and terminated:
        return reward  # one terminal transition: there is no next state to bootstrap from
    bootstrapped = reward + gamma * next_value
    if torch.is_tensor(terminated):
        return torch.where(terminated, reward, bootstrapped)
    return bootstrapped


def td_loss(
    q_values: torch.Tensor,
    actions: torch.Tensor | int,
    targets: torch.Tensor,
    reduction: str = "mean",
) -> torch.Tensor:
    """The squared TD error ``(y - Q(s, a))^2`` (Algorithm 1's MSE).

    :param q_values: ``Q(s, .)`` per transition, ``(B, n_actions)``, with their graph
    :param actions: the action taken in each transition, int64 ``(B,)``; or one int for a
        single transition (``B = 1``, and ``targets`` is then a scalar)
    :param targets: the TD targets (:func:`td_target`), one per transition
    :param reduction: ``"mean"`` over the transitions, or ``"none"`` for one squared error
        each (the ensemble sums its members' errors, so each member's gradient is its own)
    """
    if isinstance(actions, int):
        predicted = q_values[0, actions]
    else:
        predicted = q_values.gather(1, actions[:, None]).squeeze(1)
    return F.mse_loss(predicted, targets, reduction=reduction)


def transition_loss(
    q_values: torch.Tensor,
    action: int,
    reward: float,
    terminated: bool,
    next_input: torch.Tensor,
    target_network: nn.Module,
    gamma: float,
) -> torch.Tensor:
    """The loss of one transition, as Algorithm 1 trains it (steps 4-5).

    The target network is only evaluated when the episode goes on.

    :param q_values: the Q-values of ``s``, shape ``(1, n_actions)``, with their graph
    :param action: the action taken
    :param reward: ``r_t`` (with the feedback added, if any)
    :param terminated: whether ``s'`` ended the episode
    :param next_input: the preprocessed next observation, shape ``(1, C, H, W)``
    :param target_network: ``Q_target``, a :class:`~voicereward.rl.dqn.QNetwork`
    :param gamma: the discount factor
    """
    next_value = None
    if not terminated:
        with torch.no_grad():
            next_value = target_network.q_values(next_input).max()
    target = td_target(torch.tensor(reward), bool(terminated), next_value, gamma)
    return td_loss(q_values, action, target)
