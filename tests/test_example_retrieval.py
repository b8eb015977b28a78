"""Choosing the labelled examples nearest a text (the llm backend's per-text examples)."""

from __future__ import annotations

import pytest

from voicereward.language.example_retrieval import ExampleRetriever, features

EXAMPLES = [
    ("Good job, well balanced", "positive"),
    ("No, the other way", "negative"),
    ("Go the other way round", "negative"),
    ("Put it down by the door", "neutral"),
    ("Well done", "positive"),
    ("That was not a good job", "negative"),
]


def test_features_are_words_and_word_pairs_of_the_normalised_text():
    assert features("Uh, Good JOB!") == {"good", "job", "good job"}


def test_the_examples_sharing_most_words_come_last():
    retriever = ExampleRetriever(EXAMPLES, k=2)
    # both corrections share its words and word pairs "the other", "other way"; the shorter
    # is nearer (the overlap is divided by the sizes), and the nearest comes last
    assert retriever.nearest("the other way please") == [
        ("Go the other way round", "negative"),
        ("No, the other way", "negative"),
    ]
    assert ExampleRetriever(EXAMPLES, k=1).nearest("good job") == [
        ("Good job, well balanced", "positive")
    ]


def test_casing_punctuation_and_fillers_do_not_change_the_choice():
    retriever = ExampleRetriever(EXAMPLES, k=3)
    plain = retriever.nearest("not a good job")
    for variant in ("Not a good job.", "uh, NOT a good job!", "um not a good job?"):
        assert retriever.nearest(variant) == plain


def test_a_text_is_never_shown_its_own_copy_and_unrelated_text_gets_none():
    retriever = ExampleRetriever(EXAMPLES, k=3)
    assert ("Well done", "positive") not in retriever.nearest("well done!")
    assert retriever.nearest("zebra") == []


def test_ties_are_broken_by_text_whatever_the_order_of_the_examples():
    tied = [("red box", "neutral"), ("blue box", "neutral"), ("green box", "neutral")]
    first = ExampleRetriever(tied, k=2).nearest("box")
    assert first == ExampleRetriever(tied[::-1], k=2).nearest("box")
    assert first == [("green box", "neutral"), ("blue box", "neutral")]


def test_k_must_be_positive():
    with pytest.raises(ValueError, match="k must be at least 1"):
        ExampleRetriever(EXAMPLES, k=0)
