"""The PocketSphinx engine: open vocabulary, or a JSGF grammar built from a phrase list.

PocketSphinx ships its US-English acoustic model, language model and dictionary in the wheel.
In grammar mode it searches only the given phrases; when the search cannot reach the end of
any phrase it returns the best partial path (``"that"`` for "turn on the light"). Such a
partial path is reported as out of grammar instead of being taken for a phrase.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import numpy as np

from voicereward.speech.asr.base import (
    OUT_OF_GRAMMAR,
    ASREngine,
    ASRError,
    Recognition,
    resolve_vocabulary,
)
from voicereward.speech.asr.text import normalize_text
from voicereward.speech.vad import DEFAULT_DETECTOR, SpeechDetector

_GRAMMAR_SEARCH = "grammar"


class PocketSphinxEngine(ASREngine):
    """PocketSphinx speech recognition (US English).

    :param vocabulary: restrict recognition to these phrases (a JSGF grammar); ``None`` uses
        the open-vocabulary language model. Every word must be in the CMU dictionary.
    :param detector: speech detector run first (``None``: off).
    :param max_seconds: longest clip accepted.
    """

    def __init__(
        self,
        *,
        vocabulary: Sequence[str] | str | None = None,
        detector: SpeechDetector | None = DEFAULT_DETECTOR,
        max_seconds: float = 30.0,
    ) -> None:
        super().__init__(detector=detector, max_seconds=max_seconds)
        from pocketsphinx import Decoder

        # dither: espeak-ng's digital silence is exactly zero, which upsets the features.
        self._decoder = Decoder(samprate=16000, loglevel="FATAL", dither=True)
        self._lock = threading.Lock()  # a decoder holds one utterance at a time
        phrases = {normalize_text(phrase) for phrase in resolve_vocabulary(vocabulary)}
        self._phrases = sorted(phrases - {""})
        self.name = "pocketsphinx:grammar" if self._phrases else "pocketsphinx"
        if self._phrases:
            unknown = sorted(
                {
                    w
                    for p in self._phrases
                    for w in p.split()
                    if self._decoder.lookup_word(w) is None
                }
            )
            if unknown:
                raise ASRError(
                    f"words not in the PocketSphinx dictionary: {', '.join(unknown)}; "
                    "rephrase them or leave them out of the vocabulary"
                )
            self._decoder.add_jsgf_string(_GRAMMAR_SEARCH, jsgf_grammar(self._phrases))
            self._decoder.activate_search(_GRAMMAR_SEARCH)

    def _recognise(self, samples: np.ndarray) -> Recognition:
        pcm = (np.clip(samples, -1.0, 1.0) * 32767).astype("<i2").tobytes()
        with self._lock:
            self._decoder.start_utt()
            self._decoder.process_raw(pcm, full_utt=True)
            self._decoder.end_utt()
            hypothesis = self._decoder.hyp()
        text = hypothesis.hypstr if hypothesis is not None else ""
        if self._phrases and text not in self._phrases:
            return Recognition("", None, OUT_OF_GRAMMAR)
        if not text:
            return Recognition("")
        # prob is the hypothesis's posterior probability in the search lattice.
        return Recognition(text, float(hypothesis.prob))


def jsgf_grammar(phrases: Sequence[str]) -> str:
    """A JSGF grammar whose sentences are exactly ``phrases`` (normalised text)."""
    alternatives = " | ".join(f"( {phrase} )" for phrase in phrases)
    return f"#JSGF V1.0;\ngrammar feedback;\npublic <phrase> = {alternatives};\n"
