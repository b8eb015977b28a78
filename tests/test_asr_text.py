"""voicereward.speech.asr.text: the normalisation behind "exact match", and word error rate.

Its normaliser is the project's one (voicereward.text.normalize): its cases are in test_text.py.
"""

import pytest

from voicereward.speech.asr.text import normalize_text, word_error_rate, word_errors


def test_contractions_and_fillers_do_not_count():
    # The project's one normaliser (voicereward.text): "That's" and "That is" say the same.
    assert normalize_text("That's wrong") == normalize_text("uh, that is wrong")


def test_word_errors_counts_edits():
    assert word_errors("that is not how you do it", "that is how you do it") == (1, 7)
    assert word_errors("well done", "welcome") == (2, 2)
    assert word_errors("Good job.", "good job") == (0, 2)


def test_corpus_wer_weights_by_reference_length():
    assert word_error_rate(["a b c d", "e"], ["a b c d", "x"]) == pytest.approx(1 / 5)
    assert word_error_rate([], []) == 0.0
