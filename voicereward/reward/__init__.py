"""Audio -> feedback: the pipeline behind :func:`to_reward` (:mod:`~.pipeline`), the
calibrated confidence gate (:mod:`~.calibration`, fitted by :mod:`~.calibration_fit`) and the
recognition rates of ``voicereward eval`` (:mod:`~.evaluation`). It joins
:mod:`voicereward.speech` (a transcript) and :mod:`voicereward.language` (its score).

``from voicereward.reward import to_reward, VoiceFeedback`` is the documented entry point.
"""

from voicereward.reward.pipeline import Feedback, VoiceFeedback, shared_feedback, to_reward

__all__ = ["Feedback", "VoiceFeedback", "shared_feedback", "to_reward"]
