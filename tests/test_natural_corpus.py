"""The natural-feedback corpus (issue 28): its loaders, its frozen split by text and by voice,
and the builder's check (eval/build_natural_corpus.py)."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from voicereward import corpora
from voicereward.corpora import NATURAL_SPLITS, NATURAL_VOICES, NaturalUtterance, load_natural
from voicereward.errors import UserError
from voicereward.text import normalize

REPO = Path(__file__).resolve().parent.parent
SCRIPT = REPO / "eval" / "build_natural_corpus.py"


def _builder():
    spec = importlib.util.spec_from_file_location("build_natural_corpus", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def splits() -> dict[str, list[NaturalUtterance]]:
    return {name: load_natural(name) for name in NATURAL_SPLITS}


def test_load_natural_reads_each_split_and_refuses_an_unknown_one(splits):
    assert load_natural() == splits["fit"]  # the default split is fit
    for rows in splits.values():
        assert rows and all(isinstance(u, NaturalUtterance) for u in rows)
        assert {u.sign for u in rows} <= {-1, 0, 1}
        assert all(u.words == corpora.count_words(u.text) for u in rows)
    with pytest.raises(UserError, match="no split 'test'.*fit, validation, evaluation"):
        load_natural("test")


def test_a_malformed_corpus_file_names_its_line(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("text,sign,kind,words\nGood lift.,1,praise,2\nOops,2,praise,1\n")
    with pytest.raises(corpora.LexiconError, match="line 3: need a text, a kind and sign"):
        corpora.read_natural_csv(path)
    path.write_text("text,sign,kind,words\nGood lift.,1,praise,two\n")
    with pytest.raises(corpora.LexiconError, match="line 2: words must be a whole number"):
        corpora.read_natural_csv(path)


@pytest.mark.parametrize(
    "words, bucket", [(1, "1-3"), (3, "1-3"), (4, "4-9"), (9, "4-9"), (10, "10+"), (19, "10+")]
)
def test_length_buckets(words, bucket):
    assert corpora.length_bucket(words) == bucket


def test_length_bucket_refuses_no_words():
    with pytest.raises(ValueError):
        corpora.length_bucket(0)


def test_words_count_tokens_holding_a_letter():
    assert corpora.count_words("Um, okay.") == 2  # a filler is spoken
    assert corpora.count_words("That was so-so.") == 3
    assert corpora.count_words("One, two - three!") == 3


def test_the_evaluation_split_holds_no_fit_or_validation_text(splits):
    seen = {u.text for name in ("fit", "validation") for u in splits[name]}
    seen_said = {normalize(text) for text in seen} - {""}
    for utterance in splits["evaluation"]:
        assert utterance.text not in seen
        # also after normalising case, punctuation, contractions (a filler-only text says
        # nothing: its own text was checked above)
        assert normalize(utterance.text) not in seen_said
    validation_said = {normalize(u.text) for u in splits["validation"]} - {""}
    assert not validation_said & {normalize(u.text) for u in splits["fit"]}


def test_the_splits_partition_the_corpus(splits):
    corpus = corpora.read_natural_csv(corpora.NATURAL_DIR / "utterances.csv")
    together = [u for name in NATURAL_SPLITS for u in splits[name]]
    assert len(together) == len(set(together)) == len(corpus)
    assert set(together) == set(corpus)


def test_no_split_holds_a_dataset_phrase(splits):
    dataset = {normalize(p.text) for p in corpora.load_dataset()}
    for name, rows in splits.items():
        assert not [u.text for u in rows if normalize(u.text) in dataset], name


def test_the_generators_texts_are_in_fit_only(splits):
    """Validation and evaluation hold texts no model of the project was trained on."""
    from voicereward.language.training.utterances import generate

    generated = {u.text for u in generate().utterances}
    assert any(normalize(u.text) in generated for u in splits["fit"])  # the rule had work
    for name in ("validation", "evaluation"):
        assert not [u.text for u in splits[name] if normalize(u.text) in generated], name


def _family(voice: str) -> str:
    return voice.split(":")[0] if ":" in voice else "espeak-ng"


def test_the_voice_split_holds():
    assert tuple(NATURAL_VOICES) == NATURAL_SPLITS
    chosen = NATURAL_VOICES["fit"] + NATURAL_VOICES["validation"]
    assert (
        "piper:joe" in NATURAL_VOICES["evaluation"] and "en-us+m7" in NATURAL_VOICES["evaluation"]
    )
    assert not {"piper"} & {_family(v) for v in chosen}  # the held-out family
    assert "en-us+m7" not in chosen
    # no voice speaks both validation and evaluation, or fit and evaluation
    assert not set(NATURAL_VOICES["evaluation"]) & set(chosen)


def test_the_counts_are_the_readmes(splits):
    table = _builder().readme_counts((corpora.NATURAL_DIR / "README.md").read_text())
    assert set(table) == set(NATURAL_SPLITS)
    for name, rows in splits.items():
        signs = Counter(u.sign for u in rows)
        buckets = Counter(corpora.length_bucket(u.words) for u in rows)
        assert table[name] == (
            len(rows),
            (signs[1], signs[-1], signs[0]),
            (buckets["1-3"], buckets["4-9"], buckets["10+"]),
        ), name


def _check(folder: Path | None = None) -> subprocess.CompletedProcess:
    extra = [] if folder is None else ["--folder", str(folder)]
    return subprocess.run(
        [sys.executable, str(SCRIPT), "--check", *extra], capture_output=True, text=True
    )


def test_the_builders_check_passes():
    done = _check()
    assert done.returncode == 0, done.stderr
    assert "up to date" in done.stdout


def test_the_builders_check_fails_on_a_changed_source_a_lost_row_or_a_wrong_count(tmp_path):
    folder = tmp_path / "natural"
    shutil.copytree(corpora.NATURAL_DIR, folder)
    source = folder / "utterances.txt"
    source.write_text(source.read_text() + "## praise +1\nThe parrot carried it well.\n")
    done = _check(folder)
    assert done.returncode == 1 and "utterances.csv would change" in done.stderr
    shutil.copy(corpora.NATURAL_DIR / "utterances.txt", source)
    fit = folder / "fit.csv"
    lines = fit.read_text().splitlines(keepends=True)
    fit.write_text("".join(lines[:1] + lines[2:]))  # one row lost
    done = _check(folder)
    assert done.returncode == 1 and "is in no split" in done.stderr
    assert "README.md's counts for fit" in done.stderr


def test_the_builder_keeps_filler_only_strays_and_drops_repeats_and_dataset_phrases():
    builder = _builder()
    source = builder.parse_source(
        "## stray 0\nUm.\nHmm.\nSo.\nErm, so.\n## praise +1\nGood.\nThat's lovely.\n"
        "## hedge +1\nthat is lovely\n"
    )
    kept, repeats, in_dataset = builder.build_utterances(source, ["Good."])
    assert [u.text for u in kept] == ["Um.", "Hmm.", "So.", "That's lovely."]
    assert repeats == ["Erm, so.", "that is lovely"] and in_dataset == ["Good."]
    with pytest.raises(builder.SourceError, match="line 1"):
        builder.parse_source("Good.\n")
