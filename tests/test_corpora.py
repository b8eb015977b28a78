"""Lexicon loaders, the classroom list, the dataset builder and the `dataset` CLI."""

from __future__ import annotations

import gzip
import json
from collections import Counter
from pathlib import Path

import pytest
from click.testing import CliRunner

from voicereward import corpora, files
from voicereward.cli import main


def write_huliu(folder: Path, positive: str, negative: str, gz: bool = False) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in (("positive-words.txt", positive), ("negative-words.txt", negative)):
        if gz:
            (folder / f"{name}.gz").write_bytes(gzip.compress(text.encode("latin-1")))
        else:
            (folder / name).write_text(text, encoding="latin-1")
    return folder


# --- loaders -----------------------------------------------------------------------------


def test_load_afinn_reads_tab_separated_scores(tmp_path):
    path = tmp_path / "afinn.txt"
    path.write_text("good\t3\nnot good\t-2\n\nawful\t-3\n", encoding="utf-8")
    assert corpora.load_afinn(path) == {"good": 3, "not good": -2, "awful": -3}


def test_load_afinn_default_is_the_installed_package_file():
    lexicon = corpora.load_afinn()
    assert len(lexicon) > 3000
    assert lexicon["outstanding"] == 5 and lexicon["bad"] == -3


@pytest.mark.parametrize(
    "content", ["good 3\n", "good\tvery\n", "good\t9\n", "\tgood\n", ""], ids=repr
)
def test_load_afinn_garbled_file_names_file_and_line(tmp_path, content):
    path = tmp_path / "afinn.txt"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(corpora.LexiconError, match="afinn.txt") as info:
        corpora.load_afinn(path)
    if content:
        assert "line 1" in str(info.value)


def test_load_afinn_missing_file_says_how_to_provide_it(tmp_path):
    with pytest.raises(corpora.LexiconError, match="not found.*pip install afinn"):
        corpora.load_afinn(tmp_path / "nope.txt")


@pytest.mark.parametrize("gz", [False, True], ids=["plain", "gzip"])
def test_load_huliu_skips_comment_lines(tmp_path, gz):
    folder = write_huliu(
        tmp_path / "ol",
        ";;; Opinion Lexicon: Positive\n;\ngood\nsuperb\n",
        "; comment\nawful\n\nbad\n",
        gz=gz,
    )
    assert corpora.load_huliu(folder) == {"good": 1, "superb": 1, "awful": -1, "bad": -1}


def test_load_huliu_default_is_the_installed_package_copy():
    lexicon = corpora.load_huliu()
    counts = Counter(lexicon.values())
    assert counts[1] > 1900 and counts[-1] > 4700
    assert lexicon["excellent"] == 1 and lexicon["terrible"] == -1


def test_load_huliu_missing_folder_and_missing_file(tmp_path):
    with pytest.raises(corpora.LexiconError, match="does not exist.*--huliu"):
        corpora.load_huliu(tmp_path / "missing")
    folder = tmp_path / "half"
    folder.mkdir()
    (folder / "positive-words.txt").write_text("good\n")
    with pytest.raises(corpora.LexiconError, match="negative-words.txt"):
        corpora.load_huliu(folder)


@pytest.mark.parametrize(
    "negative", [b"\x00\x01\x02binary", b";only comments\n", b"two words\n"], ids=repr
)
def test_load_huliu_garbled_file(tmp_path, negative):
    folder = write_huliu(tmp_path / "ol", "good\n", "")
    (folder / "negative-words.txt").write_bytes(negative)
    with pytest.raises(corpora.LexiconError, match="negative-words.txt"):
        corpora.load_huliu(folder)


def test_load_huliu_corrupt_gzip(tmp_path):
    folder = write_huliu(tmp_path / "ol", "good\n", "bad\n")
    (folder / "negative-words.txt").unlink()
    (folder / "negative-words.txt.gz").write_bytes(b"\x1f\x8bnot really gzip")
    with pytest.raises(corpora.LexiconError, match="not a valid gzip"):
        corpora.load_huliu(folder)


def test_classroom_list_has_categories_and_both_labels():
    phrases = corpora.load_classroom()
    assert {p.label for p in phrases} == {1, -1}
    assert {"praise", "correction", "retry"} <= {p.category for p in phrases}
    assert all(corpora.is_speakable(p.text) for p in phrases)


def test_classroom_bad_label_is_reported(tmp_path):
    path = tmp_path / "c.csv"
    path.write_text("text,label,category\nWell done,2,praise\n")
    with pytest.raises(corpora.LexiconError, match="line 2"):
        corpora.load_classroom(path)


# --- normalisation and rules -------------------------------------------------------------


def test_normalize_unifies_contractions_case_and_punctuation():
    assert corpora.normalize("That's right!") == corpora.normalize("that is  right")
    assert corpora.normalize("Don\u2019t do THAT.") == "do not do that"


def test_adverb_forms():
    assert "terribly" in corpora.adverb_forms("terrible")
    assert "clumsily" in corpora.adverb_forms("clumsy")
    assert "fantastically" in corpora.adverb_forms("fantastic")


def test_lexicon_word_rules_reject_non_feedback_words():
    afinn, huliu = corpora.load_afinn(), corpora.load_huliu()
    excluded = set(corpora.load_exclusions())
    assert corpora.lexicon_word_ok("terrible", -1, afinn, huliu, excluded)
    assert corpora.lexicon_word_ok("excellent", 1, afinn, huliu, excluded)
    for word in ("abortion", "cancer", "kill", "accessable"):  # nouns, verbs, misspellings
        polarity = huliu.get(word) or (1 if afinn.get(word, -1) > 0 else -1)
        assert not corpora.lexicon_word_ok(word, polarity, afinn, huliu, excluded), word
    assert not corpora.lexicon_word_ok("happy", 1, afinn, huliu, excluded)  # exclusion file


# --- the builder -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def built():
    return corpora.build_dataset()


def test_dataset_has_50_per_label_from_all_three_sources(built):
    assert len(built) == 100
    assert Counter(p.label for p in built) == {1: 50, -1: 50}
    per_source = Counter((p.source, p.label) for p in built)
    # The documented balance (README's dataset table), stated here rather than read from the
    # code's constants: 25 classroom + 13 AFINN + 12 Hu & Liu per label.
    for label in (1, -1):
        assert per_source["classroom", label] == 25
        assert per_source["afinn", label] == 13
        assert per_source["huliu", label] == 12


def test_dataset_rows_are_unique_speakable_and_consistent(built):
    assert len({corpora.normalize(p.text) for p in built}) == 100
    assert len({p.id for p in built}) == 100
    afinn, huliu = corpora.load_afinn(), corpora.load_huliu()
    for p in built:
        assert corpora.is_speakable(p.text), p
        if p.source == "afinn":
            assert afinn[p.text.lower()] == p.source_score and p.source_score * p.label >= 2
        elif p.source == "huliu":
            assert huliu[p.text.lower()] == p.source_score == p.label
        else:
            assert p.source_score is None and p.rule == "classroom-list-order"


def test_dataset_contains_the_papers_examples(built):
    texts = {p.text for p in built}
    assert {"Well done", "Fine", "That is not how you do it", "Try again"} <= texts


def test_builder_is_deterministic(built):
    assert corpora.build_dataset() == built


def test_committed_dataset_equals_rebuild(built):
    committed = corpora.DATASET_PATH.read_text(encoding="utf-8")
    assert corpora.dataset_to_csv(built) == committed
    assert corpora.load_dataset() == built


def test_builder_reports_a_source_too_small_to_fill_the_balance(tmp_path):
    folder = write_huliu(tmp_path / "ol", "good\n", "bad\n")
    with pytest.raises(corpora.LexiconError, match=r"only \d+ of \d+ \w+ phrases with label"):
        corpora.build_dataset(huliu_path=folder)


def test_write_atomic_leaves_no_partial_file(tmp_path, monkeypatch):
    target = tmp_path / "out.csv"
    target.write_text("old\n")

    def boom(*_):
        raise OSError("disk full")

    monkeypatch.setattr(files.os, "fsync", boom)
    with pytest.raises(OSError):
        files.write_atomic(target, "new\n")
    assert target.read_text() == "old\n"
    assert list(tmp_path.iterdir()) == [target]


# --- CLI ---------------------------------------------------------------------------------


def test_cli_show_json_lists_100_rows_with_all_fields():
    result = CliRunner().invoke(main, ["dataset", "show", "--json"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert len(rows) == 100
    assert set(rows[0]) == set(corpora.DATASET_FIELDS)
    assert {r["source"] for r in rows} == {"classroom", "afinn", "huliu"}


def test_cli_show_table_has_counts():
    result = CliRunner().invoke(main, ["dataset", "show"])
    assert result.exit_code == 0
    assert "total" in result.output and "Well done" in result.output


def test_cli_build_writes_the_same_file(tmp_path):
    out = tmp_path / "d.csv"
    result = CliRunner().invoke(main, ["dataset", "build", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert out.read_text() == corpora.DATASET_PATH.read_text()


def test_cli_build_bad_lexicon_is_a_clear_error_and_keeps_old_output(tmp_path):
    out = tmp_path / "d.csv"
    out.write_text("keep me\n")
    result = CliRunner().invoke(
        main, ["dataset", "build", "--out", str(out), "--huliu", str(tmp_path / "none")]
    )
    assert result.exit_code == 2
    assert "error:" in result.output and "--huliu" in result.output
    assert "Traceback" not in result.output
    assert out.read_text() == "keep me\n"


@pytest.mark.parametrize("args", [[], ["dataset"], ["dataset", "build"], ["dataset", "show"]])
def test_cli_help(args):
    result = CliRunner().invoke(main, [*args, "--help"])
    assert result.exit_code == 0 and "Usage" in result.output
