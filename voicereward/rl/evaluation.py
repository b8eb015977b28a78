"""Grading a Q-network state by state, the one definition every trainer and report uses.

A network is graded on a set of images with known states: for each of the 5 states, the
share of its images on which the greedy action (argmax of the Q-values) is the optimal one,
``a = d`` (:func:`voicereward.rl.env.optimal_action`). A run has **converged to the optimal
policy** when every state's share reaches the threshold (95%, on the held-out images).

The single-run trainer (:func:`voicereward.rl.dqn.train`), the batched ensemble
(:mod:`voicereward.rl.ensemble`), the live session (:mod:`voicereward.live.session`) and the
experiments grade here; ``voicereward.rl.dqn`` re-exports these names.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from voicereward.rl.env import TableTaskConfig, optimal_action
from voicereward.rl.images import STATES, ImageBank


def greedy_actions(
    q_network: nn.Module,
    images: np.ndarray | torch.Tensor,
    chunk: int | None = 256,
    preprocessed: bool = False,
) -> np.ndarray:
    """The greedy action index for each image.

    :param q_network: the network to ask (a :class:`~voicereward.rl.dqn.QNetwork`)
    :param images: uint8 HWC images ``(N, 128, 170, 3)``; or, with ``preprocessed``, inputs
        already made by :meth:`QNetwork.preprocess` ``(N, C, H, W)`` (a trainer that holds a
        preprocessed bank need not convert the images again)
    :param chunk: images per forward pass; None: all in one
    :param preprocessed: whether ``images`` are preprocessed inputs
    """
    score = q_network.q_values if preprocessed else q_network
    step = chunk or max(len(images), 1)
    actions = []
    with torch.no_grad():
        for start in range(0, len(images), step):
            batch = images[start : start + step]
            if not preprocessed:
                batch = torch.from_numpy(np.array(batch))  # a copy: the bank is read-only
            actions.append(score(batch).argmax(dim=1).numpy())
    return np.concatenate(actions)


def accuracy_of_actions(
    actions: np.ndarray, labels: np.ndarray, task: TableTaskConfig
) -> dict[str, float]:
    """For each state, the share of ``actions`` (one per image of that state) that are optimal."""
    return {
        name: float(np.mean(actions[labels == state_index] == optimal_action(state_index, task)))
        for state_index, name in enumerate(STATES)
    }


def state_accuracy(
    q_network: nn.Module,
    images: np.ndarray | torch.Tensor,
    labels: np.ndarray,
    task: TableTaskConfig,
    chunk: int | None = 256,
    preprocessed: bool = False,
) -> dict[str, float]:
    """For each state, the share of its images where the network's greedy action is optimal.

    :param q_network: the network to grade (a :class:`~voicereward.rl.dqn.QNetwork`)
    :param images: the images (see :func:`greedy_actions` for the two forms)
    :param labels: each image's state index
    :param task: the task model that says which action is optimal
    :param chunk: images per forward pass; None: all in one
    :param preprocessed: whether ``images`` are preprocessed inputs
    """
    actions = greedy_actions(q_network, images, chunk=chunk, preprocessed=preprocessed)
    return accuracy_of_actions(actions, labels, task)


def per_state_accuracy(
    q_network: nn.Module, bank: ImageBank, task: TableTaskConfig
) -> dict[str, float]:
    """:func:`state_accuracy` on the images and labels of an image bank."""
    return state_accuracy(q_network, bank.images, bank.labels, task)


def is_converged(accuracy: dict[str, float], threshold: float) -> bool:
    """Optimal-policy convergence: every state's held-out accuracy reaches the threshold."""
    return all(value >= threshold for value in accuracy.values())
