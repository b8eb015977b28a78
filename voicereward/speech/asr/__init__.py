"""Local speech recognition: audio in, :class:`Transcript` out, with engines chosen by name.

>>> from voicereward.speech.asr import load_engine
>>> engine = load_engine("whisper")          # loaded once, cached
>>> engine.transcribe("clip.wav").text       # doctest: +SKIP
'Well done.'

Engines (each runs the speech detector first, so silence gives ``text == ""``):

- ``whisper`` (default): faster-whisper with a model shipped as a wheel; see
  :class:`~voicereward.speech.asr.whisper_engine.WhisperEngine`.
- ``vosk``: a Vosk model folder or language; see
:class:`~voicereward.speech.asr.vosk_engine.VoskEngine`.
- ``pocketsphinx``: open vocabulary or a phrase grammar; see
  :class:`~voicereward.speech.asr.sphinx_engine.PocketSphinxEngine`.

Every engine takes ``vocabulary=[phrases]`` (or ``"dataset"``): for Whisper a preference for
those phrases among its n-best hypotheses (and, with ``hint="sentences"``, a prompt hint);
for Vosk and PocketSphinx a grammar.
"""

from __future__ import annotations

import threading
from typing import Any

from voicereward.speech.asr.base import (
    NO_SPEECH,
    NOT_RECOGNISED,
    OUT_OF_GRAMMAR,
    ASREngine,
    ASRError,
    Transcript,
)
from voicereward.speech.audio import AudioSource

__all__ = [
    "ENGINES",
    "NO_SPEECH",
    "NOT_RECOGNISED",
    "OUT_OF_GRAMMAR",
    "ASREngine",
    "ASRError",
    "Transcript",
    "load_engine",
    "transcribe",
]

ENGINES = ("whisper", "vosk", "pocketsphinx")
"""Engine names :func:`load_engine` accepts."""

_cache: dict[tuple, ASREngine] = {}
_cache_lock = threading.Lock()


def load_engine(name: str = "whisper", **options: Any) -> ASREngine:
    """The engine ``name`` built with ``options``, loaded once per (name, options).

    :param name: one of :data:`ENGINES`.
    :param options: keyword arguments of the engine's class (``model=``, ``vocabulary=``...).
    :raises ASRError: for an unknown name or a model that cannot be found.
    """
    key = (name, _freeze(options))
    with _cache_lock:
        if key not in _cache:
            _cache[key] = _engine_class(name)(**options)
        return _cache[key]


def transcribe(audio: AudioSource, engine: str = "whisper", **options: Any) -> Transcript:
    """Transcribe one clip with the cached engine ``engine`` (see :func:`load_engine`)."""
    sample_rate = options.pop("sample_rate", None)
    return load_engine(engine, **options).transcribe(audio, sample_rate)


def _engine_class(name: str) -> type[ASREngine]:
    if name == "whisper":
        from voicereward.speech.asr.whisper_engine import WhisperEngine

        return WhisperEngine
    if name == "vosk":
        from voicereward.speech.asr.vosk_engine import VoskEngine

        return VoskEngine
    if name == "pocketsphinx":
        from voicereward.speech.asr.sphinx_engine import PocketSphinxEngine

        return PocketSphinxEngine
    raise ASRError(f"unknown ASR engine {name!r}: choose one of {', '.join(ENGINES)}")


def _freeze(value: Any) -> Any:
    """A hashable stand-in for option values (lists of phrases become tuples)."""
    if isinstance(value, dict):
        return tuple(sorted((key, _freeze(item)) for key, item in value.items()))
    if isinstance(value, (list, tuple, set, frozenset)):
        items = [_freeze(item) for item in value]
        return (
            tuple(sorted(items, key=repr)) if isinstance(value, (set, frozenset)) else tuple(items)
        )
    return value
