"""Sentiment models: score direction, neutral speech, label mapping, training data, threads."""

from __future__ import annotations

import json
import threading
import zlib

import pytest
import torch
from click.testing import CliRunner

from voicereward import corpora
from voicereward.cli import main
from voicereward.language import base as sentiment
from voicereward.language import load_sentiment
from voicereward.language.base import label_values, split_negation
from voicereward.language.training import head as sentiment_train


@pytest.fixture(scope="module")
def minilm():
    """The default model (the student; the earlier head is ``load_sentiment("minilm")``)."""
    return load_sentiment()


# --- the default model -------------------------------------------------------------------


@pytest.mark.parametrize(
    "text", ["Wonderful, that was excellent work", "Yes, exactly what I wanted, great"]
)
def test_clear_praise_scores_strongly_positive(minilm, text):
    assert minilm.score(text) > 0.5


@pytest.mark.parametrize("text", ["That was terrible and wrong", "Awful, a complete failure"])
def test_clear_criticism_scores_strongly_negative(minilm, text):
    assert minilm.score(text) < -0.5


@pytest.mark.parametrize("text", ["No", "Never"])
def test_a_bare_refusal_scores_negative(minilm, text):
    # Only negation cues and nothing to negate: scored as the word itself, not as a negation
    # of an empty phrase (which scored "No" +0.03).
    assert minilm.score(text) < -0.3


@pytest.mark.parametrize(
    "text", ["Pick up the cup", "Put the box on the table", "Where is the ball", "Open the door"]
)
def test_neutral_instructions_score_small(minilm, text):
    assert abs(minilm.score(text)) < sentiment_train.NEUTRAL_MAX


def test_negation_flips_the_sign(minilm):
    assert minilm.score("That was correct") > 0 > minilm.score("That was not correct")


def test_blank_text_scores_zero_and_batch_matches_single(minilm):
    texts = ["", "Great job", "   ", "That is wrong", "Pick up the cup"]
    batch = minilm.score_batch(texts)
    assert batch[0] == 0.0 and batch[2] == 0.0
    for text, value in zip(texts, batch, strict=True):
        assert minilm.score(text) == pytest.approx(value, abs=1e-4)
        assert -1.0 <= value <= 1.0


def test_load_sentiment_caches_one_object(minilm):
    assert load_sentiment(None) is minilm and load_sentiment("student") is minilm
    assert load_sentiment("vader") is not minilm and load_sentiment("minilm") is not minilm


def test_shared_model_is_thread_safe(minilm):
    texts = ["Good job", "Not like that", "Pick up the cup", "Much better", "Too far"] * 4
    expected = minilm.score_batch(texts)
    results: dict[int, list[float]] = {}
    errors: list[BaseException] = []

    def work(worker: int) -> None:
        try:
            results[worker] = [minilm.score(t) for t in texts]
        except BaseException as exc:  # collected for the assertion below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors
    for scores in results.values():
        assert scores == pytest.approx(expected, abs=1e-4)


def test_committed_metadata_matches_the_shipped_head():
    meta = json.loads(sentiment.HEAD_META_PATH.read_text())
    dataset = sentiment_train.dataset_texts()
    scores = load_sentiment("minilm").score_batch([t.text for t in dataset])
    measured = sentiment_train.accuracy(scores, [t.label for t in dataset])
    assert meta["accuracy"]["dataset"] == pytest.approx(measured, abs=0.011)
    assert meta["seed"] == 0 and set(meta["signals"]) <= set(sentiment_train.SIGNALS)


def test_vader_baseline_direction():
    vader = load_sentiment("vader")
    assert vader.score("great, wonderful") > 0.5 > -0.5 > vader.score("terrible, awful")
    assert vader.score("") == 0.0


def test_unknown_option_is_a_user_error():
    with pytest.raises(sentiment.SentimentModelError, match="unknown option"):
        load_sentiment("vader", colour="blue")


# --- negation cues -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, expected",
    [
        ("That's not right", (True, "that is right")),
        ("Couldn't be better", (True, "could be better")),
        ("Can't complain", (True, "can complain")),
        ("No no no", (False, "no no no")),  # only cues: a refusal, nothing to negate
        ("No, not that", (True, "that")),
        ("Nothing wrong with that", (True, "wrong with that")),
        ("Well done", (False, "well done")),
        ("Note the knot", (False, "note the knot")),
    ],
)
def test_split_negation(text, expected):
    assert split_negation(text) == expected


# --- label mapping of Hugging Face classifiers -------------------------------------------


@pytest.mark.parametrize(
    "id2label, expected",
    [
        ({0: "NEGATIVE", 1: "POSITIVE"}, [-1.0, 1.0]),
        ({0: "positive", 1: "neutral", 2: "negative"}, [1.0, 0.0, -1.0]),
        ({0: "neg", 1: "neu", 2: "pos"}, [-1.0, 0.0, 1.0]),
        (
            {0: "1 star", 1: "2 stars", 2: "3 stars", 3: "4 stars", 4: "5 stars"},
            [-1.0, -0.5, 0.0, 0.5, 1.0],
        ),
        ({0: "LABEL_0", 1: "LABEL_1"}, [-1.0, 1.0]),
        ({0: "LABEL_0", 1: "LABEL_1", 2: "LABEL_2"}, [-1.0, 0.0, 1.0]),
        (
            {0: "very negative", 1: "negative", 2: "neutral", 3: "positive", 4: "very positive"},
            [-1.0, -0.5, 0.0, 0.5, 1.0],
        ),
    ],
    ids=["pos-neg", "pos-neu-neg", "short", "stars", "generic-2", "generic-3", "sst5"],
)
def test_label_values(id2label, expected):
    assert label_values(id2label) == pytest.approx(expected)


@pytest.mark.parametrize(
    "id2label", [{0: "LABEL_0", 1: "LABEL_1", 2: "LABEL_2", 3: "LABEL_3"}, {0: "joy", 1: "anger"}]
)
def test_unmappable_labels_raise_with_the_labels_listed(id2label):
    with pytest.raises(sentiment.SentimentModelError, match="label_values"):
        label_values(id2label)


def tiny_checkpoint(folder, id2label):
    """A randomly initialised 2-layer BERT classifier and a word-level tokenizer, saved."""
    from transformers import BertConfig, BertForSequenceClassification, BertTokenizerFast

    words = "good bad great awful job the cup pick up not".split()
    vocab = folder / "vocab.txt"
    folder.mkdir(parents=True, exist_ok=True)
    vocab.write_text("\n".join(["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]", *words]) + "\n")
    tokenizer = BertTokenizerFast(vocab_file=str(vocab))
    config = BertConfig(
        vocab_size=len(words) + 5,
        hidden_size=16,
        num_hidden_layers=2,
        num_attention_heads=2,
        intermediate_size=32,
        max_position_embeddings=32,
        num_labels=len(id2label),
        id2label=id2label,
        label2id={v: k for k, v in id2label.items()},
    )
    torch.manual_seed(0)
    model = BertForSequenceClassification(config).eval()
    model.save_pretrained(folder)
    tokenizer.save_pretrained(folder)
    return model, tokenizer


@pytest.mark.parametrize(
    "id2label, values",
    [
        ({0: "negative", 1: "positive"}, [-1.0, 1.0]),
        ({0: "negative", 1: "neutral", 2: "positive"}, [-1.0, 0.0, 1.0]),
        ({i: f"{i + 1} stars" for i in range(5)}, [-1.0, -0.5, 0.0, 0.5, 1.0]),
    ],
    ids=["pos-neg", "pos-neu-neg", "stars"],
)
def test_hf_checkpoint_score_is_the_expected_label_value(tmp_path, id2label, values):
    folder = tmp_path / "tiny"
    model, tokenizer = tiny_checkpoint(folder, id2label)
    scorer = load_sentiment(str(folder))
    texts = ["good job", "pick up the cup", "not bad"]
    with torch.no_grad():
        probabilities = model(**tokenizer(texts, padding=True, return_tensors="pt")).logits
    expected = (probabilities.softmax(-1) @ torch.tensor(values)).tolist()
    assert scorer.score_batch(texts) == pytest.approx(expected, abs=1e-5)
    assert scorer.score("") == 0.0 and scorer.name == str(folder)


def test_hf_checkpoint_explicit_label_values(tmp_path):
    folder = tmp_path / "tiny-custom"
    model, tokenizer = tiny_checkpoint(folder, {0: "joy", 1: "anger"})
    with pytest.raises(sentiment.SentimentModelError, match="cannot map"):
        load_sentiment(str(folder))
    scorer = load_sentiment(str(folder), label_values={"joy": 1.0, "anger": -1.0})
    with torch.no_grad():
        logits = model(**tokenizer(["good"], return_tensors="pt")).logits
    p_joy, p_anger = logits.softmax(-1)[0].tolist()
    assert scorer.score("good") == pytest.approx(p_joy - p_anger, abs=1e-5)


def test_missing_checkpoint_is_a_user_error(tmp_path):
    with pytest.raises(sentiment.SentimentModelError, match="cannot load"):
        load_sentiment(str(tmp_path / "nothing-here"))


# --- training data -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def training_set():
    return sentiment_train.build_training_set(sentiment_train.SIGNALS)


def test_training_data_excludes_dataset_and_heldout(training_set):
    dataset = {corpora.normalize(p.text) for p in corpora.load_dataset()}
    single_words = {p for p in dataset if " " not in p}
    heldout = {corpora.normalize(t.text) for t in sentiment_train.load_heldout()}
    assert len(single_words) == 50 and "good" in single_words
    texts = [corpora.normalize(e.text) for e in training_set.examples]
    assert not dataset & set(texts)
    assert not heldout & set(texts)
    assert not [t for t in texts if single_words & set(t.split())]
    assert training_set.excluded > 500  # the lexicons do hold these words: they were dropped


def test_exclusion_rule_drops_phrases_and_words_inside_texts():
    rule = sentiment_train.Exclusions.of(["Good", "Try again"], ["Spot on"])
    assert rule.excludes("GOOD") and rule.excludes("not good at all")
    assert rule.excludes("try   again!") and rule.excludes("spot on")
    assert not rule.excludes("try harder") and not rule.excludes("goodness")
    # Held-out phrases are excluded whole, their words are not.
    assert not rule.excludes("spot the difference")


def test_excluded_lexicon_words_never_reach_training():
    lexicon = {"good": 3, "fine": 2, "awful": -3, "dire": -3}
    rule = sentiment_train.Exclusions.of(["Good", "Awful"])
    built = sentiment_train.build_training_set(
        ("lexicon",), exclusions=rule, afinn=lexicon, huliu={}
    )
    assert [(e.text, e.label) for e in built.examples] == [("dire", -1), ("fine", 1)]
    assert built.excluded == 2


def test_training_set_has_every_signal_and_a_neutral_class(training_set):
    counts = training_set.counts()
    assert set(counts) == set(sentiment_train.SIGNALS)
    assert counts["neutral"]["0"] > 1000 and counts["negation"]["1"] > 100
    assert training_set.conflicts == 0


def test_negation_templates_flip_the_word_label(training_set):
    polarity = {
        a.word: a.polarity
        for a in sentiment_train.evaluative_adjectives(corpora.load_afinn(), corpora.load_huliu())
    }
    negated = [e for e in training_set.examples if e.text.startswith("not ")]
    flipped = [e for e in negated if e.text[4:] in polarity]
    assert len(flipped) > 100 and {e.label for e in flipped} == {-1, 1}
    assert all(e.label == -polarity[e.text[4:]] for e in flipped)
    framed = [e for e in training_set.examples if e.text.startswith("that was ")]
    assert all(e.label == polarity[e.text[9:]] for e in framed if e.text[9:] in polarity)


def test_negation_signal_is_balanced_between_labels(training_set):
    counts = training_set.counts()["negation"]
    assert counts["1"] == counts["-1"] and training_set.balanced_away > 0


def test_balance_signal_keeps_order_and_other_signals():
    examples = [sentiment_train.Example(f"n{i}", 1, "negation") for i in range(5)]
    examples += [sentiment_train.Example("m0", -1, "negation")]
    examples += [sentiment_train.Example(f"w{i}", 1, "lexicon") for i in range(3)]
    examples += [sentiment_train.Example("m1", -1, "negation")]
    kept, dropped = sentiment_train.balance_signal(examples, "negation", seed=0)
    assert dropped == 3 and [e for e in kept if e.signal == "lexicon"] == examples[6:9]
    assert sorted(e.label for e in kept if e.signal == "negation") == [-1, -1, 1, 1]
    assert kept == [e for e in examples if e in kept]  # original order
    assert sentiment_train.balance_signal(examples, "negation", seed=0)[0] == kept


def test_exhortation_uses_positive_adjectives_only(training_set):
    exhortations = [e for e in training_set.examples if e.signal == "exhortation"]
    assert exhortations and all(e.label == -1 for e in exhortations)
    assert "be more accurate" in {e.text for e in exhortations}
    assert "be more stupid" not in {e.text for e in exhortations}


def test_neutral_slots_skip_lexicon_words():
    kept, skipped = sentiment_train.neutral_slots(
        {"object": ["cup", "block", "bad box"]}, {"block": -1}, {"bad": -1}
    )
    assert kept == {"object": ["cup"]} and skipped == ["object=block", "object=bad box"]


def test_training_set_is_deterministic_and_seeded(training_set):
    again = sentiment_train.build_training_set(sentiment_train.SIGNALS)
    assert again.examples == training_set.examples
    other = sentiment_train.build_training_set(sentiment_train.SIGNALS, seed=1)
    assert other.examples != training_set.examples
    assert len(other.examples) == pytest.approx(len(training_set.examples), rel=0.05)


def test_fit_head_is_deterministic_and_separates_classes():
    generator = torch.Generator().manual_seed(0)
    centres = torch.eye(3, 8) * 3
    labels = [-1, 0, 1] * 20
    features = torch.stack([centres[y + 1] for y in labels]) + 0.3 * torch.randn(
        60, 8, generator=generator
    )
    first = sentiment_train.fit_head(features, labels, seed=3)
    second = sentiment_train.fit_head(features, labels, seed=3)
    assert torch.equal(first[0], second[0]) and torch.equal(first[1], second[1])
    scores = sentiment_train.head_predict(*first, features)
    assert sentiment_train.accuracy(scores, labels) == 1.0


class HashEncoder:
    """A stand-in encoder: deterministic pseudo-random unit vectors per text (fast)."""

    dimension = 8

    def __init__(self, path):
        self.path = path

    def embed(self, texts):
        rows = []
        for text in texts:
            generator = torch.Generator().manual_seed(zlib.crc32(text.encode()))
            rows.append(torch.nn.functional.normalize(torch.randn(8, generator=generator), dim=0))
        return torch.stack(rows) if rows else torch.zeros((0, 8))


def test_train_writes_head_and_metadata_reproducibly(tmp_path):
    encoder = HashEncoder(tmp_path)
    out = tmp_path / "head.safetensors"
    meta = sentiment_train.train(out=out, seed=0, signals=("lexicon",), encoder=encoder)
    first = out.read_bytes()
    sentiment_train.train(out=out, seed=0, signals=("lexicon",), encoder=encoder)
    assert out.read_bytes() == first
    written = json.loads(out.with_suffix(".json").read_text())
    assert written == meta and written["signals"] == ["lexicon"]
    assert written["counts"]["lexicon"]["1"] > 1000
    assert set(written["accuracy"]["heldout_by_category"]) >= {"negation", "idiom", "neutral"}
    weight, bias = sentiment.read_head(out)
    assert weight.shape == (3, 2 * 8 + 1) and bias.shape == (3,)
    assert not list(tmp_path.glob(".*.tmp"))


# --- CLI ---------------------------------------------------------------------------------


def test_cli_score_json():
    result = CliRunner().invoke(
        main, ["sentiment", "score", "--model", "vader", "--json", "great", "awful"]
    )
    assert result.exit_code == 0, result.output
    rows = [json.loads(line) for line in result.output.splitlines()]
    assert [r["text"] for r in rows] == ["great", "awful"]
    assert rows[0]["score"] > 0 > rows[1]["score"] and rows[0]["model"] == "vader"


def test_cli_score_default_model(minilm):
    result = CliRunner().invoke(main, ["sentiment", "score", "Well done indeed", "Pick up the cup"])
    assert result.exit_code == 0, result.output
    scores = [float(line.split("\t")[0]) for line in result.output.splitlines()]
    assert scores[0] > 0.5 and abs(scores[1]) < sentiment_train.NEUTRAL_MAX


def test_cli_score_bad_model_is_a_one_line_error(tmp_path):
    result = CliRunner().invoke(
        main, ["sentiment", "score", "--model", str(tmp_path / "missing"), "hi"]
    )
    assert result.exit_code == 2 and "error: cannot load" in result.output


def test_cli_train_unknown_signal_is_an_error(tmp_path):
    result = CliRunner().invoke(
        main,
        ["sentiment", "train", "--model", "minilm", "--out", str(tmp_path / "h.safetensors")]
        + ["--signals", "x"],
    )
    assert result.exit_code == 2 and "unknown or no signal" in result.output
