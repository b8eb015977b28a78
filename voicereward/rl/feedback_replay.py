"""Deep TAMER's feedback replay: every credited (image, action, feedback) sample is kept, and
each new feedback trains on minibatches drawn from all of them.

A person gives a few hundred feedbacks at most, so a learner that used each one for a single
gradient step would forget them as fast as it got them (Warnell et al. 2018, Deep TAMER,
keep them in a buffer and replay it). A sample is one step that a feedback's credit window
(:mod:`voicereward.rl.credit`) gave weight to: the image (an index into the learner's
preprocessed bank), the action taken, the feedback's value and the credit.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch


class FeedbackReplay:
    """A ring buffer of credited feedback samples.

    :param capacity: samples kept (the oldest go first); a run of a few hundred feedbacks
        never fills the default
    :param seed: seeds the minibatch draws
    """

    def __init__(self, capacity: int = 10_000, seed: int = 0) -> None:
        self.observations = torch.zeros(capacity, dtype=torch.int64)
        self.actions = torch.zeros(capacity, dtype=torch.int64)
        self.values = torch.zeros(capacity)
        self.weights = torch.zeros(capacity)
        self.capacity, self.size, self.position = capacity, 0, 0
        self.rng = np.random.default_rng([seed, 20])

    def __len__(self) -> int:
        return self.size

    def add(
        self,
        observations: Sequence[int],
        actions: Sequence[int],
        value: float,
        weights: Sequence[float],
    ) -> None:
        """One feedback: its value credited to each step (image, action) with its weight."""
        for obs, action, weight in zip(observations, actions, weights, strict=True):
            i = self.position
            self.observations[i], self.actions[i] = obs, action
            self.values[i], self.weights[i] = value, weight
            self.position = (i + 1) % self.capacity
            self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, newest: int = 0) -> tuple[torch.Tensor, ...]:
        """Observations, actions, values and weights of a minibatch (all samples while there
        are fewer than ``batch_size``).

        :param newest: the last ``newest`` samples added are always in the batch (Deep TAMER
            trains on a new feedback at once, then on the replay): a criticised action must
            drop now, not when the draw happens to pick its sample
        """
        if self.size <= batch_size:
            idx = torch.arange(self.size)
        else:
            newest = min(newest, batch_size)
            fresh = (self.position - 1 - np.arange(newest)) % self.capacity
            rest = np.setdiff1d(np.arange(self.size), fresh)
            drawn = self.rng.choice(rest, batch_size - newest, replace=False)
            idx = torch.from_numpy(np.concatenate([fresh, drawn]))
        return self.observations[idx], self.actions[idx], self.values[idx], self.weights[idx]
