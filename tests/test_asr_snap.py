"""Closed-vocabulary snapping: phrases compared by their espeak-ng phonemes."""

import pytest

from voicereward.speech.asr.snap import PhraseSnapper

PHRASES = ["Strict", "Gross", "Well done", "Wrong way"]


@pytest.fixture(scope="module")
def snapper():
    return PhraseSnapper(PHRASES, max_distance=0.3)


def test_a_mishearing_that_sounds_alike_snaps_to_its_phrase(snapper):
    assert snapper.nearest("Tricked") == ("Strict", pytest.approx(1 / 6))
    assert snapper.snap(["Turn on the light", "Tricked."]) == "Strict"  # best of an n-best list


def test_speech_far_from_every_phrase_is_not_snapped(snapper):
    phrase, distance = snapper.nearest("Turn on the light")
    assert distance > 0.3
    assert snapper.snap(["Turn on the light"]) is None
    assert snapper.snap([]) is None
    assert snapper.nearest("") == ("Strict", 1.0)


def test_spelling_does_not_matter_only_sound(snapper):
    assert snapper.nearest("well dun")[0] == "Well done"
    assert snapper.nearest("WELL DONE!") == ("Well done", 0.0)


def test_bad_arguments():
    with pytest.raises(ValueError, match="non-empty"):
        PhraseSnapper([], 0.3)
    with pytest.raises(ValueError, match="0-1"):
        PhraseSnapper(PHRASES, 2.0)


def test_the_sound_cache_stays_bounded(monkeypatch):
    from voicereward.speech.asr import snap

    monkeypatch.setattr(snap, "_CACHE_LIMIT", 8)
    snapper = PhraseSnapper(PHRASES, max_distance=0.3)
    words = [f"word number {i}" for i in range(20)]
    for word in words:
        snapper.snap([word, "Tricked"])
        assert len(snapper._sounds) <= 8
    assert snapper.snap(["Tricked"]) == "Strict"  # the phrases' own sounds are kept apart
