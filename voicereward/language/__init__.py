"""Text in, a sentiment score in [-1, 1] out.

The interface (:class:`~.base.SentimentModel`) and the small backends live in :mod:`~.base`;
:func:`load_sentiment` (:mod:`~.load`) is the registry above every backend: the default
distilled student (:mod:`~.student`, inference only), the earlier encoder head, VADER, the
language-model backend (:mod:`~.llm`, reading the committed prompts of :mod:`~.llm_prompts`)
and Hugging Face checkpoints. Training lives apart, in :mod:`~.training`: no inference module
imports it. This package knows nothing of audio.
"""

from voicereward.language.base import (
    DEFAULT_MODEL,
    HEAD_MODEL,
    HEAD_PATH,
    LLM_MODEL,
    STUDENT_MODEL,
    STUDENT_PATH,
    VADER_MODEL,
    SentenceEncoder,
    SentimentModel,
    SentimentModelError,
    label_values,
    negation_features,
    split_negation,
)
from voicereward.language.load import load_sentiment

__all__ = [
    "DEFAULT_MODEL",
    "HEAD_MODEL",
    "HEAD_PATH",
    "LLM_MODEL",
    "STUDENT_MODEL",
    "STUDENT_PATH",
    "VADER_MODEL",
    "SentenceEncoder",
    "SentimentModel",
    "SentimentModelError",
    "label_values",
    "load_sentiment",
    "negation_features",
    "split_negation",
]
