"""Snapping a transcript onto the expected phrase that sounds nearest (closed vocabulary).

Whisper mishears short synthetic words as other words that sound alike ("Strict" ->
"Tricked", "Gross" -> "Close"). When the speaker is known to use a fixed phrase list, the
nearest phrase by *sound* is a better guess than the free transcript. :class:`PhraseSnapper`
compares pronunciations: espeak-ng's IPA phonemes (:func:`voicereward.speech.tts.phonemes`) of each
candidate transcript and each phrase, with stress and length marks and spaces dropped, by the
Levenshtein distance divided by the longer string's length (0 = same sounds, 1 = nothing in
common; rapidfuzz computes it).

This is a trade, measured in ``eval/results/asr_bench/README.md``: it raises exact matches on
the phrase list and lowers them on speech outside it, which gets pulled onto a phrase ("You
got it" is 0.43 from the dataset's "You did it", "No way" 0.5 from "Wrong way"). It is
therefore off by default.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Iterable, Sequence

from voicereward.speech.asr.text import normalize_text

_MARKS = re.compile(r"[ˈˌːˑ\s]")
_CACHE_LIMIT = 4096  # transcripts' sounds kept; a long session must not grow without end


class PhraseSnapper:
    """Finds the phrase of a fixed list that sounds nearest to a transcript.

    :param phrases: the expected phrases.
    :param max_distance: largest normalised phoneme distance (0-1) that still snaps.
    :param voice: the espeak-ng voice whose pronunciations are compared.
    """

    def __init__(self, phrases: Sequence[str], max_distance: float, voice: str = "en-us") -> None:
        if not phrases:
            raise ValueError("snapping needs a non-empty phrase list")
        if not 0.0 <= max_distance <= 1.0:
            raise ValueError(f"max_distance must be within 0-1, got {max_distance}")
        self.max_distance = max_distance
        self.voice = voice
        self._lock = threading.Lock()
        self._sounds: dict[str, str] = {}
        self.phrases = list(dict.fromkeys(phrases))
        self._phrase_sounds = self.sounds(self.phrases)

    def sound(self, text: str) -> str:
        """The compared form of ``text``: its IPA phonemes without marks or spaces (cached)."""
        return self.sounds([text])[0]

    def sounds(self, texts: Sequence[str]) -> list[str]:
        """:meth:`sound` of each text; the uncached ones converted in one espeak-ng call."""
        from voicereward.speech.tts import phonemes

        keys = [normalize_text(text) for text in texts]
        with self._lock:
            known = {k: self._sounds[k] for k in keys if k in self._sounds}
        missing = sorted({k for k in keys if k and k not in known})
        if missing:
            converted = phonemes(missing, self.voice)
            fresh = {k: _MARKS.sub("", p) for k, p in zip(missing, converted, strict=True)}
            known.update(fresh)
            with self._lock:
                if len(self._sounds) + len(fresh) > _CACHE_LIMIT:
                    self._sounds.clear()
                self._sounds.update(fresh)
        return [known.get(k, "") for k in keys]

    def nearest(self, text: str) -> tuple[str, float]:
        """The nearest phrase to ``text`` and its distance."""
        return self._nearest(self.sound(text))

    def _nearest(self, sound: str) -> tuple[str, float]:
        from rapidfuzz.distance import Levenshtein
        from rapidfuzz.process import extractOne

        if not sound:
            return self.phrases[0], 1.0
        _match, distance, index = extractOne(
            sound, self._phrase_sounds, scorer=Levenshtein.normalized_distance
        )
        return self.phrases[index], float(distance)

    def snap(self, candidates: Iterable[str]) -> str | None:
        """The phrase nearest to any of ``candidates`` (e.g. an n-best list), if it is within
        ``max_distance``; else ``None``."""
        best: tuple[float, str] | None = None
        for sound in self.sounds(list(candidates)):
            phrase, distance = self._nearest(sound)
            if best is None or distance < best[0]:
                best = (distance, phrase)
        if best is None or best[0] > self.max_distance:
            return None
        return best[1]
