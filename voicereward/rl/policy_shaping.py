"""Policy shaping: each feedback is evidence that an action is right or wrong in a state.

Griffith et al. (2013, *Policy Shaping: Integrating Human Feedback with Reinforcement
Learning*, the "Advise" algorithm) read a feedback not as a reward but as a label: "+" says
that the action taken is the optimal one, "-" that it is not, and the person is right with
probability ``C``, their *consistency*. In a table of states, ``Delta = #plus - #minus``
gives ``P(a is optimal | s) = C^Delta / (C^Delta + (1 - C)^Delta)``. Over images the table is
a network, so here:

1. a CNN (the DQN's, :class:`~voicereward.rl.dqn.QNetwork`) outputs one logit per action,
   ``q(s, .) = softmax(logits)``: the probability that ``a`` is *the* optimal action in
   ``s`` (one action balances each state, so criticism of one action is evidence for the
   others: a "-" moves probability to the actions not yet criticised);
2. a feedback is credited to the recent steps (:mod:`voicereward.rl.credit`); each credited
   step is a label ``y = [value > 0]`` of weight ``credit * |value|`` (a hedged remark the
   pipeline scored 0.2 counts less than a clear one);
3. the labels are *noisy*: the person is right with probability ``C``, so each label is
   fitted (a weighted cross-entropy on ``q(s, a)``, with the same feedback replay as TAMER,
   :mod:`voicereward.rl.feedback_replay`) to the posterior that the action is optimal after
   that one feedback, from the uniform prior: about ``0.69`` for a "+" and ``0.03`` for a "-"
   at ``C = 0.9``. A target short of 1 or 0 keeps one mistaken label from being unlearnable,
   and its gradient does not vanish where the model is sure of the opposite (fitting the
   likelihood of a noisy label does vanish there: on development runs that model collapsed
   to one action in every state);
4. ``C`` is estimated as feedback comes (Advise takes it as known; a robot cannot): once
   ``estimate_after`` feedbacks are in, by an E-step of EM over every feedback heard (the
   expected share that were right, given what the model now believes), under a Beta prior
   (0.8 until then, and as pseudo-counts after), kept within ``[0.55, 0.99]``;
5. the policy draws its actions from ``q`` (as Advise draws from its policy: an action not
   yet heard about is still tried); where the environment has a reward, from
   ``pi_Q(a | s) * q(s, a)^w`` (Advise's product of the two policies), ``pi_Q`` the reward
   learner's Boltzmann policy ``softmax(Q / temperature)`` and ``w`` the feedback's weight,
   annealed once the person is silent. Grading takes the most probable action.

**Advice** (issue 30, :mod:`voicereward.rl.advice`). A correction names a set ``A`` of
actions among which the right one is ("lower it": ``down`` or ``downdown``; "hold it":
``keep``). Exactly one action is right, so this is the same kind of evidence as a "+" or a
"-", about a set instead of one action: a "+" for ``a`` says the right action is in
``{a}``, a "-" that it is in the other four. Each credited step of a correction is one label
"the right action is in ``A``", of weight ``credit * |value|``, fitted by the same
cross-entropy on ``q(s, A) = sum_{b in A} q(s, b)``, toward the posterior after that one
label with consistency ``C``, ``C |A| / (C |A| + (1 - C) (n - |A|))`` from the uniform prior
(for ``|A| = 1`` the "+"'s target, for the other four the "-"'s), and counted by the
consistency estimate like any label (``C q(s, A)`` against ``(1 - C)(1 - q(s, A))``). In
Griffith et al.'s delta counts a set of one is ``+1`` for its action and ``-1`` for the others;
a set of two is weaker evidence than that, and the posterior says by how much, where
counting ``+1`` for both of its actions would claim each is the right one. A credited step
whose action the advice says nothing about (``more`` after ``keep``) is learned from as the
criticism a correction also is. With no advice, nothing changes (the same code runs).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from voicereward.errors import UserError
from voicereward.rl.advice import decode_sets, encode_set
from voicereward.rl.dqn import NetworkConfig, QNetwork, make_optimizer
from voicereward.rl.feedback_replay import FeedbackReplay


@dataclass(frozen=True)
class ShapingConfig:
    """The feedback policy's training and the consistency estimate.

    :param optimizer: optimizer of the feedback network (Adam, as for TAMER)
    :param learning_rate: its step size
    :param batch_size: replayed samples per gradient step
    :param updates_per_feedback: gradient steps after each feedback
    :param replay_capacity: credited samples kept
    :param prior_consistent: Beta prior of ``C``: pseudo-counts of consistent feedbacks
    :param prior_inconsistent: ... and of inconsistent ones (8 and 2: ``C = 0.8`` a priori)
    :param min_consistency: ``C`` is kept in ``[min_consistency, max_consistency]``: at 0.5
        feedback would carry no information, at 1 one mistake would be unforgivable
    :param max_consistency: see ``min_consistency``
    :param temperature: of the reward learner's Boltzmann policy, where a reward exists
    :param sample_actions: act by drawing from the policy (Advise); False: greedy
    :param estimate_after: feedbacks heard before ``C`` is estimated (the prior until then:
        a model that has learned nothing cannot tell a mistaken person from a right one)
    """

    optimizer: str = "adam"
    learning_rate: float = 0.001
    batch_size: int = 32
    updates_per_feedback: int = 10
    replay_capacity: int = 10_000
    prior_consistent: float = 8.0
    prior_inconsistent: float = 2.0
    min_consistency: float = 0.55
    max_consistency: float = 0.99
    temperature: float = 0.1
    sample_actions: bool = True
    estimate_after: int = 20

    def __post_init__(self) -> None:
        if not 0.5 < self.min_consistency <= self.max_consistency < 1.0:
            raise UserError("consistency bounds must satisfy 0.5 < min <= max < 1")
        if self.prior_consistent <= 0 or self.prior_inconsistent <= 0 or self.temperature <= 0:
            raise UserError("the consistency prior and the temperature must be positive")


class PolicyShapingLearner:
    """``P(a is optimal | s)`` learned from credited feedback, the trainer's consistency
    estimated along the way.

    :param inputs: the preprocessed image bank that observation indices refer to
    :param config: training and consistency settings
    :param network: the CNN's shape (the DQN's by default)
    :param seed: seeds the replay's draws
    """

    name = "shaping"

    def __init__(
        self,
        inputs: torch.Tensor,
        config: ShapingConfig | None = None,
        network: NetworkConfig | None = None,
        seed: int = 0,
    ) -> None:
        self.config = config or ShapingConfig()
        self.inputs = inputs
        self.model = QNetwork(network)
        self.optimizer = make_optimizer(
            self.config.optimizer, self.model.parameters(), self.config.learning_rate
        )
        self.replay = FeedbackReplay(self.config.replay_capacity, seed)
        self.consistent, self.inconsistent = 0.0, 0.0  # expected counts (see consistency)
        self.feedbacks = 0
        self.n_actions = self.model.head[-1].out_features
        self.updates = 0

    @property
    def consistency(self) -> float:
        """The current estimate of ``C``: the posterior mean, within the configured bounds."""
        c = self.config
        a = c.prior_consistent + self.consistent
        b = c.prior_inconsistent + self.inconsistent
        return min(max(a / (a + b), c.min_consistency), c.max_consistency)

    def probabilities(self, inputs: torch.Tensor) -> torch.Tensor:
        """``q(s, a)`` for each input and action (each row sums to 1)."""
        with torch.no_grad():
            return torch.softmax(self.model.q_values(inputs), dim=1)

    def scores(
        self, inputs: torch.Tensor, q_values: torch.Tensor | None = None, weight: float = 1.0
    ) -> torch.Tensor:
        """Action scores whose argmax is the policy: ``log q``, plus ``log pi_Q`` where a
        reward learner's Q-values are given (the log of Advise's product, the feedback's
        factor raised to ``weight``, which anneals it once the person is silent:
        :func:`voicereward.rl.teaching.feedback_weight`)."""
        with torch.no_grad():
            log_q = F.log_softmax(self.model.q_values(inputs), dim=1)
        if q_values is None:
            return log_q
        return weight * log_q + F.log_softmax(q_values / self.config.temperature, dim=1)

    def choose(self, scores: torch.Tensor, rng) -> int:
        """Draw the action from the policy, as Advise does: an action is tried as often as it
        is believed right, so one the model has not yet heard about is still tried, and a
        state's right action is never starved by what was said about other states."""
        if not self.config.sample_actions:
            return int(scores.argmax())
        p = torch.softmax(scores.double(), dim=0).numpy()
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
            advice that says nothing about that step's action): one label per action"""
        weights = [float(w) * abs(value) for w in weights]
        if not observations or value == 0 or max(weights) <= 0:
            return
        if advised is None or all(a is None for a in advised):
            self.replay.add(observations, actions, 1.0 if value > 0 else 0.0, weights)
        else:  # a set is stored in the action's place (advice.encode_set): label "in A"
            for obs, action, weight, chosen in zip(
                observations, actions, weights, advised, strict=True
            ):
                if chosen is None:
                    self.replay.add([obs], [action], 1.0 if value > 0 else 0.0, [weight])
                else:
                    self.replay.add([obs], [encode_set(chosen, self.n_actions)], 1.0, [weight])
        self.feedbacks += 1
        for _ in range(self.config.updates_per_feedback):
            obs, acts, labels, w = self.replay.sample(
                self.config.batch_size, newest=len(observations)
            )
            if bool((acts >= self.n_actions).any()):
                q, target = self._set_probability(obs, acts, labels)
            else:
                log_q = F.log_softmax(self.model.q_values(self.inputs[obs]), dim=1)
                q = log_q.gather(1, acts[:, None])[:, 0].exp().clamp(1e-6, 1 - 1e-6)
                target = self._posterior(labels)
            loss = -(target * torch.log(q) + (1 - target) * torch.log1p(-q))
            loss = (w * loss).sum() / w.sum().clamp_min(1e-8)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
            self.updates += 1
        if self.feedbacks >= self.config.estimate_after:
            self._estimate_consistency()

    def _posterior(self, labels: torch.Tensor) -> torch.Tensor:
        """``P(a is optimal | one "+" or "-" for it)`` from the uniform prior over actions,
        when the person is right with probability ``C``: the target each label is fitted to.
        A target short of 0 or 1 is what keeps one mistaken label from being unlearnable (a
        cross-entropy toward 1 - C, not 0), and its gradient does not vanish where the model
        is sure of the opposite, as a likelihood of noisy labels would."""
        c, prior = self.consistency, 1.0 / self.n_actions
        plus = c * prior / (c * prior + (1 - c) * (1 - prior))
        minus = (1 - c) * prior / ((1 - c) * prior + c * (1 - prior))
        return torch.where(labels > 0.5, torch.tensor(plus), torch.tensor(minus))

    def _set_probability(
        self, obs: torch.Tensor, codes: torch.Tensor, labels: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``q(s, A)`` of replayed labels (with gradient) whose "actions" may be sets, and the
        posterior each is fitted to: ``P(right action in A | one label)``, from the uniform
        prior with consistency ``C``; a "-" for one action is the set of the others."""
        masks = decode_sets(codes, self.n_actions)
        q_all = torch.softmax(self.model.q_values(self.inputs[obs]), dim=1)
        q_set = (q_all * masks).sum(1)
        said_in = labels > 0.5
        q = torch.where(said_in, q_set, 1 - q_set).clamp(1e-6, 1 - 1e-6)
        size = torch.where(said_in, masks.sum(1), self.n_actions - masks.sum(1)).double()
        c = self.consistency
        target = (c * size / (c * size + (1 - c) * (self.n_actions - size))).float()
        return q, target

    def _estimate_consistency(self) -> None:
        """One E-step of EM on the person's consistency, over every feedback heard: the
        expected share of them that were right, given what the model now believes."""
        n = len(self.replay)
        obs, acts = self.replay.observations[:n], self.replay.actions[:n]
        labels, w = self.replay.values[:n], self.replay.weights[:n]
        if bool((acts >= self.n_actions).any()):
            masks = decode_sets(acts, self.n_actions)
            q = (self.probabilities(self.inputs[obs]) * masks).sum(1).double()
        else:
            q = self.probabilities(self.inputs[obs]).gather(1, acts[:, None])[:, 0].double()
        c = self.consistency
        said_plus = labels > 0.5
        right = torch.where(said_plus, c * q, c * (1 - q))
        wrong = torch.where(said_plus, (1 - c) * (1 - q), (1 - c) * q)
        share = (right / (right + wrong).clamp_min(1e-12)).float()
        self.consistent = float((w * share).sum())
        self.inconsistent = float((w * (1 - share)).sum())
