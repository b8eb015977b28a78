"""Word error rate, for comparing transcripts with what was said.

Texts are compared after :func:`voicereward.text.normalize`, the project's one normaliser:
case, punctuation, contractions ("that's" == "that is") and fillers ("uh") do not count.
"""

from __future__ import annotations

from voicereward.text import normalize

# One normaliser for the whole project (casing, punctuation, contractions, fillers).
normalize_text = normalize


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
