"""``load_sentiment``: the registry of sentiment backends, above every backend.

A name (``"student"``, ``"minilm"``, ``"vader"``, ``"llm"``, ``"llm:NAME"`` or a Hugging Face
checkpoint) and its options give one :class:`~voicereward.language.base.SentimentModel`,
built once and then shared (the cache is keyed by name and options). Backends are imported
only when asked for, as transformers' ``pipeline()`` imports its tasks: loading the default
student does not import the language-model backend, and no backend imports this module.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Mapping
from typing import Any

from voicereward.language.base import (
    DEFAULT_MODEL,
    HEAD_MODEL,
    LLM_MODEL,
    STUDENT_MODEL,
    VADER_MODEL,
    ClassifierModel,
    EncoderHeadModel,
    SentimentModel,
    SentimentModelError,
    VaderModel,
)

_CACHE: dict[tuple, SentimentModel] = {}
_CACHE_LOCK = threading.Lock()


def _cache_key(name: str, options: Mapping[str, Any]) -> tuple:
    return (name, json.dumps({k: str(v) for k, v in sorted(options.items())}))


def load_sentiment(name: str | None = None, **options: Any) -> SentimentModel:
    """Load a sentiment model once and return the same object on later calls.

    Args:
        name: ``None`` or ``"student"`` -> the default: MiniLM with fine-tuned top layers
            (:mod:`voicereward.language.student`; options ``encoder_path``, ``weights_path``);
            ``"minilm"`` -> the earlier frozen encoder + linear head (``encoder_path``,
            ``head_path``); ``"llm"`` -> a small language model read few-shot
            (:mod:`voicereward.language.llm`; needs the ``llm`` extra; ``"llm:NAME"``: another
            of its ``LANGUAGE_MODELS``, e.g. ``"llm:smollm2-135m"``); ``"vader"`` -> VADER;
            anything else -> a Hugging Face sequence-classification checkpoint by local path
            or hub id (options ``label_values={label: value}``, ``max_tokens``).
        options: backend options, as listed; part of the cache key.

    Raises:
        SentimentModelError: the model cannot be found or loaded, or an option is unknown.
    """
    name = name or DEFAULT_MODEL
    if name.startswith(LLM_MODEL + ":"):  # "llm:smollm2-135m": another shipped language model
        name, options = LLM_MODEL, {**options, "model": name.split(":", 1)[1]}
    key = _cache_key(name, options)
    with _CACHE_LOCK:
        if key not in _CACHE:
            _CACHE[key] = _build(name, options)
        return _CACHE[key]


_OPTIONS = {
    STUDENT_MODEL: {"encoder_path", "weights_path"},
    HEAD_MODEL: {"encoder_path", "head_path"},
    VADER_MODEL: set(),
    LLM_MODEL: {
        "model",
        "gguf_path",
        "size",
        "sha256",
        "model_dir",
        "prompts",
        "label_offsets",
        "retriever",
        "prompt_file",
        "labels",
        "batch_size",
    },
}


def _build(name: str, options: Mapping[str, Any]) -> SentimentModel:
    allowed = _OPTIONS.get(name, {"label_values", "max_tokens"})
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise SentimentModelError(
            f"unknown option(s) {unknown} for sentiment model {name!r}; allowed: {sorted(allowed)}"
        )
    if name == STUDENT_MODEL:
        from voicereward.language.student import StudentModel

        return StudentModel(**options)
    if name == HEAD_MODEL:
        return EncoderHeadModel(**options)
    if name == VADER_MODEL:
        return VaderModel()
    if name == LLM_MODEL:
        from voicereward.language.llm import LanguageModelSentiment

        return LanguageModelSentiment(**options)
    return ClassifierModel(name, **options)
