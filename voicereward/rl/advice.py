"""Advice: what a correction says about which actions are right, in one place.

An evaluation ("good", "no") tells the learner about the one action the robot took. A
*correction* ("lower it", "the other way", "a bit more") tells it which actions it should
have taken instead, and "hold it" that it should have kept still. The vocabulary is
:mod:`voicereward.language.intent`'s (intents ``praise``, ``criticism``, ``correction``,
``hold``, ``none``; directions ``raise``, ``lower``, ``other_way``, ``more``, ``less``). Here it
is turned into the task's terms: the set of action indices of
:data:`voicereward.rl.env.ACTIONS` (``downdown, down, keep, up, upup``: the robot's end moves
by :data:`LEVELS` = -2..+2 levels) that the advice names as possibly right, for the action
the robot took in the step the advice is credited to (:func:`advised_actions`).

The other way round, :func:`correction_for` is what the simulated person says to a wrong
action (:mod:`voicereward.rl.human`), and :func:`misleading_correction` is advice that points
away from the right action (an inconsistent or adversarial person, and the sanity check that
learners use the channel). The rule for a person's correction is chosen so that the right
action is always in the set the learner reads from it (a property the tests check over
every pair of actions).

The task's dynamics (``d' = clip(d - a)``) make exactly one action right in each state, so a
set of advised actions is evidence that the right one is among them and not among the rest:
the learners use it as one label per action (:mod:`voicereward.rl.policy_shaping`,
:mod:`voicereward.rl.tamer`) or as the sign of the taken action's shaping term (the paper's
``r + f``, :mod:`voicereward.rl.teaching`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import torch

from voicereward.errors import UserError
from voicereward.language.intent import DIRECTIONS, INTENTS
from voicereward.rl.env import ACTIONS

if TYPE_CHECKING:
    from voicereward.rl.feedback_replay import FeedbackReplay

LEVELS: tuple[int, ...] = tuple(i - len(ACTIONS) // 2 for i in range(len(ACTIONS)))
"""Levels each action moves the robot's end (the task's default ``action_levels``)."""

KEEP = LEVELS.index(0)
"""The action that keeps still."""

ADVICE_INTENTS = ("correction", "hold")
"""Intents that carry advice (the others evaluate, or are not feedback)."""


def _sign(level: int) -> int:
    return (level > 0) - (level < 0)


def _check_action(action: int, what: str) -> int:
    if not 0 <= int(action) < len(LEVELS):
        raise UserError(f"{what} must be an action index in 0..{len(LEVELS) - 1}, got {action!r}")
    return int(action)


def advised_actions(intent: str, advice: str | None, last_action: int) -> frozenset[int] | None:
    """The actions a piece of advice names as possibly right, for the action the robot took.

    In levels ``l`` of the robot's end, ``last`` the taken action's:

    - ``raise``: ``l > 0``; ``lower``: ``l < 0`` (absolute: the last action does not matter);
    - ``other_way``: the opposite sign of ``last``; after ``keep`` there is no way to reverse,
      so no information (None);
    - ``more``: the same sign, larger in magnitude; ``upup``/``downdown`` cannot go further,
      so "more" after them means "that way, as far" (the same action); after ``keep``: None;
    - ``less``: the same sign, smaller in magnitude, down to ``keep``; after ``keep``: None;
    - intent ``hold``: ``{keep}`` (whatever the robot did);
    - ``praise``, ``criticism``, ``none``, and a correction whose direction was not heard
      (``advice`` None): None. An evaluation is about the taken action only; the learners
      treat it as they always did.

    :param intent: one of :data:`voicereward.language.intent.INTENTS`
    :param advice: a correction's direction (:data:`~voicereward.language.intent.DIRECTIONS`)
        or None
    :param last_action: the action index the robot took in the step the advice is about
    :return: the advised action indices (never empty), or None where the advice says nothing
        about which action is right
    """
    if intent not in INTENTS:
        raise UserError(f"unknown intent {intent!r}; use one of {', '.join(INTENTS)}")
    if advice is not None and advice not in DIRECTIONS:
        raise UserError(f"unknown advice {advice!r}; use one of {', '.join(DIRECTIONS)}")
    last = LEVELS[_check_action(last_action, "the last action")]
    if intent == "hold":
        return frozenset({KEEP})
    if intent != "correction" or advice is None:
        return None
    if advice == "raise":
        chosen = [i for i, level in enumerate(LEVELS) if level > 0]
    elif advice == "lower":
        chosen = [i for i, level in enumerate(LEVELS) if level < 0]
    elif last == 0:
        return None  # other_way, more, less: relative to a movement there was not
    elif advice == "other_way":
        chosen = [i for i, level in enumerate(LEVELS) if _sign(level) == -_sign(last)]
    elif advice == "more":
        further = [i for i, level in enumerate(LEVELS) if level * _sign(last) > abs(last)]
        chosen = further or [LEVELS.index(last)]  # as far as it goes already: "that way"
    else:  # less
        chosen = [i for i, level in enumerate(LEVELS) if 0 <= level * _sign(last) < abs(last)]
    return frozenset(chosen)


def correction_for(action: int, optimal_action: int) -> tuple[str, str | None]:
    """What a person says to the robot's action when they know the right one.

    The rule, in levels (``a`` taken, ``o`` right):

    - ``a == o``: ``("praise", None)``: nothing to correct;
    - ``o == 0`` (the robot moved where it should have kept still): ``("hold", None)``,
      "hold it", the one word that names ``keep`` exactly;
    - ``a == 0`` (the robot kept still where it should have moved): ``raise`` or ``lower``
      (no movement to be relative to);
    - ``a`` and ``o`` of opposite signs: ``other_way`` (what people say to a move the wrong
      way, more natural than an absolute direction);
    - the same sign, ``|o| > |a|``: ``more``; ``|o| < |a|``: ``less``.

    The right action is always in :func:`advised_actions` of the answer and the taken one
    never is (a correction also says the action was wrong).

    :return: ``(intent, advice)`` in :mod:`voicereward.language.intent`'s vocabulary
    """
    a = LEVELS[_check_action(action, "the action")]
    o = LEVELS[_check_action(optimal_action, "the optimal action")]
    if a == o:
        return ("praise", None)
    if o == 0:
        return ("hold", None)
    if a == 0:
        return ("correction", "raise" if o > 0 else "lower")
    if _sign(a) != _sign(o):
        return ("correction", "other_way")
    return ("correction", "more" if abs(o) > abs(a) else "less")


def misleading_correction(action: int, optimal_action: int) -> tuple[str, str | None]:
    """Advice that points away from the right action: what a person who is wrong about the
    step (or an adversarial one) says instead of :func:`correction_for`.

    An absolute direction, so that its set never holds the right action: ``lower`` where the
    robot should have raised its end, ``raise`` where it should have lowered it, and where it
    should have kept still, further the way it moved (``raise`` after ``keep``).

    :return: ``(intent, advice)`` whose :func:`advised_actions` excludes ``optimal_action``
    """
    a = LEVELS[_check_action(action, "the action")]
    o = LEVELS[_check_action(optimal_action, "the optimal action")]
    if o > 0:
        return ("correction", "lower")
    if o < 0:
        return ("correction", "raise")
    return ("correction", "raise" if a >= 0 else "lower")


def add_action_targets(
    replay: FeedbackReplay,
    observations: Sequence[int],
    actions: Sequence[int],
    value: float,
    weights: Sequence[float],
    advised: Sequence[frozenset[int] | None],
    n_actions: int,
) -> int:
    """Add one piece of advice, credited to steps, to TAMER's replay as targets of ``H``.

    In a step with an advised set, every action outside it gets ``-|value|`` (the person
    would have criticised it: exactly one action is right, and it is in the set), and the
    advised action gets ``+|value|`` when the set is one action ("hold it": ``keep``); the
    actions of a larger set get no target (the advice does not say which of them would be
    praised). Each sample has the step's weight. A step without a set (the advice says
    nothing about its action) gets its taken action with the feedback's value, as an
    evaluation would.

    :return: the samples added (the replay's newest, which the next minibatches must hold)
    """
    size = abs(float(value))
    added = 0
    for obs, action, weight, chosen in zip(observations, actions, weights, advised, strict=True):
        if chosen is None:
            replay.add([obs], [action], float(value), [weight])
            added += 1
            continue
        bad = [b for b in range(n_actions) if b not in chosen]
        replay.add([obs] * len(bad), bad, -size, [weight] * len(bad))
        added += len(bad)
        if len(chosen) == 1:
            replay.add([obs], list(chosen), size, [weight])
            added += 1
    return added


def encode_set(chosen: frozenset[int], n_actions: int) -> int:
    """A set of actions as one replay "action": ``n_actions + bitmask`` (a single action
    stays its index below ``n_actions``), so policy shaping's replay holds sets unchanged."""
    return n_actions + sum(1 << b for b in chosen)


def decode_sets(codes: torch.Tensor, n_actions: int) -> torch.Tensor:
    """The boolean masks ``(len(codes), n_actions)`` of replay "actions": one action below
    ``n_actions``, a set of :func:`encode_set` above."""
    single = torch.nn.functional.one_hot(codes.clamp(max=n_actions - 1), n_actions).bool()
    bits = ((codes - n_actions).clamp(min=0)[:, None] >> torch.arange(n_actions)) & 1
    return torch.where((codes < n_actions)[:, None], single, bits.bool())


def advised_sets(
    intent: str | None, advice: str | None, actions: list[int]
) -> list[frozenset[int] | None] | None:
    """Each credited step's advised actions (:func:`advised_actions`,
    read relative to the step's own action) when the feedback is advice (a correction or
    ``hold``); None for an evaluation, for a feedback logged before intents were read, and
    for advice outside the vocabulary (learned from as its value: nothing crashes the loop)."""
    if intent not in ADVICE_INTENTS:
        return None
    try:
        return [advised_actions(intent, advice, action) for action in actions]
    except UserError:
        return None
