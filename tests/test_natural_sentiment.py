"""The default sentiment model on natural feedback (issue 28): no verdict where none was said,
the sign kept on the kinds the generator-trained model missed, and the added training material.

Every text below was written for this test: none is in the training data (checked), none is
copied from the natural corpus (its evaluation split was never read to write them).
"""

from __future__ import annotations

import csv

import pytest

from voicereward.language import load_sentiment
from voicereward.language.training import natural, student
from voicereward.text import normalize

NO_VERDICT_MAX = natural.NO_VERDICT_MAX
# Texts written before the model was trained that it gets wrong: kept, marked (strict: a fix
# shows up as an unexpected pass), counted in eval/results/natural/sentiment.md.
MISS = "known miss of the committed model"

# Misheard or cut-off clips and stray words: nothing to judge.
GARBLED = [
    "Lamp.",
    "The bedroom and",
    "So then the, uh",
    "What about the mat",
    "Kettle window Tuesday",
    "And it, the",
]
# Instructions and remarks that judge nothing.
NO_VERDICT = [
    "Let's bring it into the bedroom.",
    pytest.param(
        "Put your end down on the mat.",
        # -0.83: read as the correction "lower your end" (the generator's frames).
        marks=pytest.mark.xfail(strict=True, reason=MISS),
    ),
    "I'm going to open the window first.",
    "We'll carry it upstairs after lunch.",
    "Can you hear me from over there?",
]
# The kinds the generator-trained student missed, each with its sign.
KEEPS_SIGN = {
    "keep_repeat": [
        ("Keep going exactly like that.", 1),
        # -0.92 and -0.07: "again" and "more" are the generator's retry and correction cues.
        pytest.param(
            "Same again next time, please.", 1, marks=pytest.mark.xfail(strict=True, reason=MISS)
        ),
        pytest.param("Yes, more of that.", 1, marks=pytest.mark.xfail(strict=True, reason=MISS)),
    ],
    "mixed": [
        ("That was wobbly, but the landing was perfect.", 1),
        ("Good start, but then you tipped it.", -1),
    ],
    "praise_by_negation": [
        ("I can't find anything wrong with that.", 1),
        ("No complaints from me.", 1),
    ],
    "long_context": [
        ("We carried it all the way from the kitchen to the hallway and you kept it level.", 1),
        ("After all that practice this morning you still bumped the table into the door.", -1),
    ],
}
SIGNED = [pair for pairs in KEEPS_SIGN.values() for pair in pairs]


def _plain(item):
    """The values of a parameter (a ``pytest.param`` or a bare tuple / text)."""
    return item.values if hasattr(item, "marks") else item


SIGNED_TEXTS = [_plain(item)[0] for item in SIGNED]
QUIET_TEXTS = [
    _plain(item) if isinstance(_plain(item), str) else _plain(item)[0]
    for item in GARBLED + NO_VERDICT
]


@pytest.fixture(scope="module")
def model():
    return load_sentiment()


@pytest.fixture(scope="module")
def examples():
    return student.training_examples()


def test_the_test_texts_are_not_training_texts(examples):
    trained = {e.text for e in examples[0]}
    texts = [*QUIET_TEXTS, *SIGNED_TEXTS]
    assert not [t for t in texts if normalize(t) in trained]


@pytest.mark.parametrize("text", GARBLED + NO_VERDICT)
def test_no_verdict_scores_near_zero(model, text):
    assert abs(model.score(text)) < NO_VERDICT_MAX


@pytest.mark.parametrize("text, sign", SIGNED, ids=SIGNED_TEXTS)
def test_the_missed_kinds_keep_their_sign(model, text, sign):
    assert model.score(text) * sign > 0


SURFACE = {
    "lower case": str.lower,
    "upper case": str.upper,
    "no trailing punctuation": lambda t: t.rstrip(".!?"),
    "exclamation": lambda t: t.rstrip(".!?") + "!",
    "leading filler": lambda t: "um, " + t,
}


@pytest.mark.parametrize("form", SURFACE)
def test_casing_punctuation_and_a_leading_filler_do_not_flip_the_sign(model, form):
    texts = SIGNED_TEXTS
    reference = model.score_batch(texts)
    changed = model.score_batch([SURFACE[form](t) for t in texts])
    flipped = [t for t, a, b in zip(texts, reference, changed, strict=True) if a * b <= 0]
    assert flipped == []


# --- the added training material ---------------------------------------------------------


def test_natural_fit_texts_are_trained_on_and_validation_texts_are_not(examples):
    utterances, stats = examples
    texts = {u.text for u in utterances}
    fit = {normalize(t) for t, _, _ in natural.read_natural(natural.FIT_PATH)}
    validation = {normalize(t) for t, _, _ in natural.read_natural(natural.VALIDATION_PATH)}
    assert len(fit & texts) > 200
    assert not validation & texts
    assert stats["natural"]["natural_fit"]["sha256"]


def test_a_natural_text_the_generator_also_makes_keeps_one_label(examples):
    utterances, stats = examples
    labels = [u.label for u in utterances if u.text == "do that again"]
    # The corpus calls it keep_repeat (+1), the generator and the dataset's "Do it again" a
    # retry (-1): kept once, with the generator's label, and the conflict listed.
    assert labels == [-1]
    assert stats["natural"]["label_conflicts_kept_generated"] == {"do that again": 1}


def test_no_verdict_material_holds_no_verdict_word(examples):
    verdict = natural.verdict_words()
    added = [u for u in examples[0] if u.kind in student.NO_VERDICT_KINDS]
    kinds = {u.kind for u in added}
    assert {"stray", "garbled", "truncated"} <= kinds and len(added) > 500
    assert all(u.label == 0 for u in added)
    # Garbled and truncated texts are built from the generator's texts: no verdict word is
    # left. Stray texts are the hand-written closed-class list ("so" is an intensifier cue).
    built = [u.text for u in added if u.kind in ("garbled", "truncated")]
    assert not [t for t in built if set(t.split()) & verdict]
    stray_words = {w for p in (*natural.STRAY_WORDS, *natural.STRAY_PHRASES) for w in p.split()}
    assert all(set(u.text.split()) <= stray_words for u in added if u.kind == "stray")
    truncated = [u.text for u in added if u.kind == "truncated"]
    assert all(set(t.split()) <= natural.TRUNCATION_WORDS for t in truncated)


def test_the_evaluation_split_is_refused(tmp_path):
    frozen = tmp_path / "evaluation.csv"
    frozen.write_text("text,sign,kind,words\nGood.,1,praise,1\n")
    with pytest.raises(ValueError, match="frozen"):
        natural.read_natural(frozen)


def test_asr_confusions_use_fit_rows_only_and_label_by_the_verdict_words(tmp_path):
    fit = natural.read_natural(natural.FIT_PATH)
    praise = next(t for t, s, _ in fit if s == 1 and normalize(t) == "that was really good")
    other = next(t for t, _, _ in natural.read_natural(natural.VALIDATION_PATH))
    path = tmp_path / "confusions.csv"
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["text", "transcript", "sign", "voice", "condition"])
        writer.writerow([praise, "that was really good", 1, "v", "clean"])  # not a confusion
        writer.writerow([praise, "that was really good yeah", 1, "v", "clean"])  # keeps "good"
        writer.writerow([praise, "that was the lamp", 1, "v", "snr10"])  # no verdict word left
        writer.writerow([praise, "really could", 1, "v", "snr10"])  # "really" only: ambiguous
        writer.writerow([other, "something else", 1, "v", "clean"])  # validation: never used
    rows, stats = natural.asr_confusions(path, natural.verdict_words())
    assert [(u.text, u.label, u.kind) for u in rows] == [
        ("that was really good yeah", 1, "asr_verdict"),
        ("that was the lamp", 0, "asr_garbled"),
    ]
    assert stats["not_in_split"] == 1 and stats["same_or_empty"] == 1 and stats["ambiguous"] == 1
