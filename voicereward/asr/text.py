"""Text normalisation and word error rate, for comparing transcripts with what was said.

The normalisation is deliberately light, so that an "exact match" still means the words were
right: lower case, typographic apostrophes made plain, punctuation other than in-word
apostrophes and hyphens removed (hyphens become spaces), whitespace collapsed. Numbers and
contractions are left as they are ("that's" and "that is" differ).
"""

from __future__ import annotations

import re

_APOSTROPHES = str.maketrans({"\u2019": "'", "\u2018": "'", "`": "'"})
_NOT_WORD = re.compile(r"[^\w\s']+")
_STRAY_APOSTROPHE = re.compile(r"(?<!\w)'|'(?!\w)")


def normalize_text(text: str) -> str:
    """Lower-case words without punctuation: ``"Well done!"`` -> ``"well done"``."""
    plain = text.translate(_APOSTROPHES).lower().replace("-", " ")
    plain = _STRAY_APOSTROPHE.sub(" ", _NOT_WORD.sub(" ", plain))
    return " ".join(plain.split())


def word_errors(reference: str, hypothesis: str) -> tuple[int, int]:
    """Word-level edit distance between normalised texts, and the reference's word count."""
    ref_words = normalize_text(reference).split()
    hyp_words = normalize_text(hypothesis).split()
    previous = list(range(len(hyp_words) + 1))
    for i, ref_word in enumerate(ref_words, start=1):
        current = [i] + [0] * len(hyp_words)
        for j, hyp_word in enumerate(hyp_words, start=1):
            current[j] = min(
                previous[j] + 1,  # deletion
                current[j - 1] + 1,  # insertion
                previous[j - 1] + (ref_word != hyp_word),  # substitution or match
            )
        previous = current
    return previous[-1], len(ref_words)


def word_error_rate(references: list[str], hypotheses: list[str]) -> float:
    """Corpus WER: total word edits over total reference words."""
    errors = words = 0
    for reference, hypothesis in zip(references, hypotheses, strict=True):
        edit, count = word_errors(reference, hypothesis)
        errors, words = errors + edit, words + count
    return errors / words if words else 0.0
