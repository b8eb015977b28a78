"""The generator of training utterances: deterministic per seed, labels fixed by construction,
the exclusion rule applied without disturbing the rest, and its grammar tables well formed."""

from __future__ import annotations

import random
from collections import Counter

import pytest

from voicereward.language.training import utterance_grammar as grammar
from voicereward.language.training import utterances
from voicereward.language.training.utterance_grammar import _phrases
from voicereward.text import normalize


@pytest.fixture(scope="module")
def generated():
    return utterances.generate()


def test_the_same_seed_gives_the_same_set_and_another_seed_another():
    assert utterances.base_utterances(1) == utterances.base_utterances(1)
    assert utterances.base_utterances(1) != utterances.base_utterances(2)
    first, again = utterances.generate(seed=1), utterances.generate(seed=1)
    assert first == again
    assert [u.text for u in first.utterances] != [u.text for u in utterances.generate().utterances]


def test_texts_are_normalised_unique_and_labelled(generated):
    texts = [u.text for u in generated.utterances]
    assert all(text == normalize(text) and text for text in texts)
    assert len(set(texts)) == len(texts)
    assert {u.label for u in generated.utterances} == {-1, 0, 1}
    assert generated.conflicts == 0 and generated.excluded == 0


def test_each_kind_has_the_labels_its_grammar_gives(generated):
    counts = generated.counts()
    assert set(counts["neutral"]) == {"0"}
    assert set(counts["praise"]) == {"1"}
    for kind in ("criticism", "correction", "retry"):
        assert set(counts[kind]) == {"-1"}, kind
    for kind in ("negated", "idiom", "hedge", "exclamation", "action", "comparison", "marks"):
        assert set(counts[kind]) == {"-1", "1"}, kind
    total = {str(label): n for label, n in Counter(u.label for u in generated.utterances).items()}
    assert total == {
        label: sum(c.get(label, 0) for c in counts.values()) for label in ("-1", "0", "1")
    }


def test_praise_and_criticism_are_roughly_balanced(generated):
    labels = Counter(u.label for u in generated.utterances)
    assert min(labels[1], labels[-1]) / max(labels[1], labels[-1]) > 0.7
    assert labels[0] > 0.08 * len(generated.utterances)


def test_the_exclusion_rule_drops_only_the_texts_it_matches(generated):
    def excludes(text: str) -> bool:
        return "good" in text.split() or text.startswith("you")

    filtered = utterances.generate(excludes)
    expected = [u for u in generated.utterances if not excludes(u.text)]
    assert filtered.utterances == expected  # same texts, labels, kinds and order
    assert filtered.excluded == len(generated.utterances) - len(expected) > 100
    assert filtered.variants_collapsed == generated.variants_collapsed


def test_without_repetitions_the_set_is_smaller_and_has_no_new_text(generated):
    plain = utterances.generate(repetitions=False)
    texts = {u.text for u in generated.utterances}
    assert {u.text for u in plain.utterances} < texts
    assert "bang on bang on" in texts
    assert "bang on bang on" not in {u.text for u in plain.utterances}


def test_surface_variants_spell_a_text_as_speech_recognition_might():
    short = utterances.surface_variants("good job", random.Random(0))
    assert short == utterances.surface_variants("good job", random.Random(0))
    assert short[0].rstrip(".!?") == "Good job"
    assert short[1].endswith(", good job") and short[1].split(",")[0] in grammar.FILLERS
    assert short[2] == "good job, good job"
    assert len(utterances.surface_variants("that was not a good move", random.Random(0))) == 2


def test_phrases_splits_a_block_on_bars_and_line_ends():
    block = """
        bang on | dead right
        {adj} {noun} |that's it
    """
    assert _phrases(block) == ("bang on", "dead right", "{adj} {noun}", "that's it")
    with pytest.raises(ValueError, match="empty entry"):
        _phrases("bang on || dead right")


def test_grammar_entries_are_single_spaced_and_the_old_names_still_resolve():
    tables = {name: getattr(grammar, name) for name in dir(grammar) if name.isupper()}
    entries = []
    for table in tables.values():
        for value in table.values() if isinstance(table, dict) else [table]:
            entries += value
    assert len(entries) > 1000
    assert all(entry == " ".join(entry.split()) and entry for entry in entries)
    # The tables lived in the generator's module: imports from there keep working.
    assert utterances.POSITIVE_WORDS is grammar.POSITIVE_WORDS
    from voicereward.language.training.utterances import PRAISE_FRAMES

    assert PRAISE_FRAMES is grammar.PRAISE_FRAMES
    with pytest.raises(AttributeError):
        utterances.NO_SUCH_TABLE  # noqa: B018
