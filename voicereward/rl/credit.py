"""Credit in time: which of the robot's recent steps a feedback is about.

A person comments on what the robot did a moment ago, not on what it is doing when they
speak. A :class:`CreditWindow` models that moment: the *delay* ``d`` between the event (a step
of the robot) and the feedback's time stamp is a random variable, uniform on ``[low, high]``
seconds or a Gamma distribution truncated to that interval. Step ``k``, the event during
``[step_starts[k], step_ends[k])``, gets the credit

    ``w_k = P(feedback_time - d in [step_starts[k], step_ends[k]))``,

normalised to sum to 1 over the steps given (:meth:`CreditWindow.weights`), as TAMER (Knox &
Stone 2009) and Deep TAMER (Warnell et al. 2018) assign a key press to the recent steps. A
feedback that no step overlaps credits nothing (all weights 0). The robot's step duration is
the caller's: it is in the step times.

**Time stamps.** A feedback is stamped at the *start of speech*: recognition time and the
utterance's length then do not count in the delay. A transcript stamped when it arrived must
first be moved back to the start of speech (:func:`speech_start`); the live page records
that start itself.

**Windows.** :data:`DEFAULT_SPEECH_WINDOW` (Gamma(4, 0.2) s on [0.2, 2.5] s, for speech
stamped at its start), :data:`TAMER_WINDOW` (Gamma(2, 0.28) s over [0, 4] s) and
:data:`DEEP_TAMER_WINDOW` (uniform on [0.2, 4] s), both for key presses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from voicereward.errors import UserError

WINDOW_KINDS = ("uniform", "gamma")
"""Distributions of the delay a :class:`CreditWindow` can have."""


@dataclass(frozen=True)
class CreditWindow:
    """The distribution of the delay from an event to the feedback about it, in seconds.

    :param kind: ``"uniform"`` (on ``[low, high]``) or ``"gamma"`` (``Gamma(shape, scale)``
        truncated to ``[low, high]``)
    :param low: the shortest delay, seconds (>= 0)
    :param high: the longest delay, seconds (> ``low``): also the window's :attr:`horizon`
    :param shape: gamma only: the shape ``k`` (TAMER: 2)
    :param scale: gamma only: the scale ``theta`` in seconds (TAMER: 0.28; mean ``k theta``)
    """

    kind: str = "uniform"
    low: float = 0.25
    high: float = 1.75
    shape: float = 2.0
    scale: float = 0.28

    def __post_init__(self) -> None:
        if self.kind not in WINDOW_KINDS:
            raise UserError(
                f"unknown credit window {self.kind!r}; use one of {', '.join(WINDOW_KINDS)}"
            )
        if not (math.isfinite(self.low) and math.isfinite(self.high) and 0 <= self.low < self.high):
            raise UserError(f"a credit window needs 0 <= low < high, got [{self.low}, {self.high}]")
        if not (self.shape > 0 and self.scale > 0 and math.isfinite(self.shape * self.scale)):
            raise UserError(
                f"a credit window's gamma needs shape > 0 and scale > 0, got "
                f"{self.shape} and {self.scale}"
            )
        if self.kind == "gamma" and not self._gamma_mass() > 0:
            raise UserError(
                f"Gamma({self.shape}, {self.scale}) has no probability in "
                f"[{self.low}, {self.high}] s"
            )

    @property
    def horizon(self) -> float:
        """Steps that ended more than this long (seconds) before a feedback get no credit
        from it (= ``high``): how far back a learner must remember."""
        return self.high

    def _gamma_cdf(self, seconds: np.ndarray) -> np.ndarray:
        from scipy.special import gammainc  # a dependency of the package; loaded when needed

        return gammainc(self.shape, np.maximum(seconds, 0.0) / self.scale)

    def _gamma_mass(self) -> float:
        return float(
            self._gamma_cdf(np.array([self.high]))[0] - self._gamma_cdf(np.array([self.low]))[0]
        )

    def cdf(self, delay: np.ndarray | float) -> np.ndarray:
        """``P(d <= delay)`` under the window (0 below ``low``, 1 above ``high``)."""
        delay = np.clip(np.asarray(delay, dtype=np.float64), self.low, self.high)
        if self.kind == "uniform":
            return (delay - self.low) / (self.high - self.low)
        bounds = self._gamma_cdf(np.array([self.low, self.high]))
        return np.clip((self._gamma_cdf(delay) - bounds[0]) / (bounds[1] - bounds[0]), 0.0, 1.0)

    def weights(
        self, step_starts: np.ndarray, step_ends: np.ndarray, feedback_time: float
    ) -> np.ndarray:
        """Each step's share of the credit of a feedback stamped at ``feedback_time``.

        :param step_starts: when each step began, seconds (any origin, the same as
            ``feedback_time``'s)
        :param step_ends: when each step ended (>= its start); step ``k`` is the event during
            ``[step_starts[k], step_ends[k])``
        :param feedback_time: the feedback's stamp: the start of speech (:func:`speech_start`)
        :return: float64 weights, one per step, summing to 1; all 0 where the window overlaps
            no step (the feedback then credits nothing)
        """
        starts = np.asarray(step_starts, dtype=np.float64)
        ends = np.asarray(step_ends, dtype=np.float64)
        if starts.ndim != 1 or starts.shape != ends.shape:
            raise UserError("step_starts and step_ends must be 1-d arrays of the same length")
        if np.any(ends < starts):
            raise UserError("a step cannot end before it starts")
        # d in (t - end, t - start]  <=>  t - d in [start, end)
        credit = self.cdf(feedback_time - starts) - self.cdf(feedback_time - ends)
        credit = np.maximum(credit, 0.0)
        total = credit.sum()
        return credit / total if total > 0 else np.zeros_like(credit)

    def density(self, delay: np.ndarray | float) -> np.ndarray:
        """The window's probability density at each delay (0 outside ``[low, high]``)."""
        delay = np.asarray(delay, dtype=np.float64)
        inside = (delay >= self.low) & (delay <= self.high)
        if self.kind == "uniform":
            return np.where(inside, 1.0 / (self.high - self.low), 0.0)
        safe = np.maximum(delay, 1e-12) / self.scale
        log_pdf = (self.shape - 1) * np.log(safe) - safe - math.lgamma(self.shape)
        return np.where(inside, np.exp(log_pdf) / self.scale / self._gamma_mass(), 0.0)

    def event_weights(self, event_times: np.ndarray, feedback_time: float) -> np.ndarray:
        """Each *instant* event's share of the credit: proportional to the window's density
        at its delay, summing to 1 (all 0 when no event lies inside the window).

        For steps whose outcome is seen at one moment: a knee move of the table robot is
        judged by the table's new level, shown when the move ends, so the table task's
        teaching loop stamps each step at its end. :meth:`weights` is for events that last.

        :param event_times: when each event happened, seconds (the origin of ``feedback_time``)
        :param feedback_time: the feedback's stamp: the start of speech
        """
        times = np.asarray(event_times, dtype=np.float64)
        if times.ndim != 1:
            raise UserError("event_times must be a 1-d array")
        credit = self.density(feedback_time - times)
        total = credit.sum()
        return credit / total if total > 0 else np.zeros_like(credit)


def speech_start(arrival_time: float, speech_seconds: float, recognition_seconds: float) -> float:
    """The start of speech of a feedback known only by when its transcript arrived.

    :param arrival_time: when the transcript (or its value) arrived, seconds
    :param speech_seconds: how long the utterance lasted (e.g. its audio's length)
    :param recognition_seconds: how long recognition (and sentiment) took after speech ended
    :return: ``arrival_time - speech_seconds - recognition_seconds``: the stamp that a
        :class:`CreditWindow` for speech expects
    """
    if speech_seconds < 0 or recognition_seconds < 0:
        raise UserError("an utterance's length and its recognition time cannot be negative")
    return arrival_time - speech_seconds - recognition_seconds


DEFAULT_SPEECH_WINDOW = CreditWindow("gamma", low=0.2, high=2.5, shape=4.0, scale=0.2)
"""The default window for spoken feedback stamped at the start of speech: Gamma(4, 0.2) s
(mean 0.8 s, mode 0.6 s) cut to [0.2, 2.5] s.

Windows for a key press are short: TAMER credits a press by Gamma(2, 0.28) s (mean 0.56 s;
Knox & Stone 2009), Deep TAMER by a uniform window on [0.2, 4] s (Warnell et al. 2018). A
spoken response starts later than a key press: verbal reaction and picture-naming latencies
run about 0.5-1.2 s, as the speaker must choose words before the first one sounds; hence a
gamma with its mean at 0.8 s, nothing before 0.2 s (nobody reacts faster) and a tail to 2.5 s
for slow starts. A shape, not a flat window: with robot steps of a second, two step ends often
lie inside a window 1.5 s wide, and a flat one then splits the credit evenly between the step
meant and the one before it, which teaches that step's action consistently wrong (the step
before a good one is often a mistake the good one repaired). On clean images, 100 exact
feedbacks, development seeds 1000-1005, policy shaping converged in 6 of 6 runs with this
window and 4 of 6 with a uniform one on [0.25, 1.75] s. Recognition time and the utterance's
length do not count: the stamp is the start of speech. A feedback stamped at its
transcript's arrival must first be moved back by the utterance's length plus recognition
time (:func:`speech_start`), or its credit would fall on steps after the one meant."""

TAMER_WINDOW = CreditWindow("gamma", 0.0, 4.0, 2.0, 0.28)
"""TAMER's credit for a key press (Knox & Stone 2009): Gamma(2, 0.28) s, cut at 4 s."""

DEEP_TAMER_WINDOW = CreditWindow("uniform", 0.2, 4.0)
"""Deep TAMER's credit for a key press (Warnell et al. 2018): uniform on [0.2, 4] s."""
