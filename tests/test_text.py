"""The one text normaliser: what it removes, what it keeps, and that every module uses it."""

from __future__ import annotations

import pytest

from voicereward import corpora
from voicereward.speech.asr import text as asr_text
from voicereward.text import normalize


@pytest.mark.parametrize(
    ("written", "expected"),
    [
        ("Well done!", "well done"),
        ("  No, that's   wrong. ", "no that is wrong"),
        ("NO, THE OTHER WAY.", "no the other way"),
        ("Uh, that's right", "that is right"),
        ("um... hmm, good job", "good job"),
        ("Don\u2019t do that", "do not do that"),
        ("That\u2019s it", "that is it"),
        ("You can't, you won't", "you can not you will not"),
        ("cannot", "can not"),
        ("You're doing great; it's level", "you are doing great it is level"),
        ("I'd say we've done it, haven't we?", "i would say we have done it have not we"),
        ("Let's go", "let us go"),
        ("The robot's arm", "the robots arm"),
        ("left-hand side", "left hand side"),
        ("Re-do it", "re do it"),
        ("Uh-oh", "uhoh"),
        ("uh oh, no", "uhoh no"),
        ("Uh, oh no", "oh no"),
        ("No no no", "no no no"),
        ("Ten out of 10", "ten out of 10"),
        ("안녕하세요!", "안녕하세요"),
        ("snake_case", "snake case"),
        ("'quoted'", "quoted"),
        ("'Quoted'", "quoted"),
        ("", ""),
        ("  ", ""),
        ("uh um", ""),
    ],
)
def test_normalize(written, expected):
    assert normalize(written) == expected


def test_normalize_is_idempotent():
    for text in ["Uh, that's NOT right!", "You're doing great", "Uh-oh", "can't"]:
        assert normalize(normalize(text)) == normalize(text)


def test_every_module_uses_the_one_normaliser():
    # One rule: the dataset builder, the ASR comparison and the sentiment models agree.
    assert corpora.normalize is normalize
    assert asr_text.normalize_text is normalize


def test_word_errors_ignore_surface_form():
    assert asr_text.word_errors("That's right", "uh, that is RIGHT.") == (0, 3)
