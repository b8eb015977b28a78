"""``voicereward eval --natural SPLIT`` (voicereward.reward.natural_eval): the per-kind and
per-length breakdown, the no-verdict clips kept apart, manifests with kinds, and the CLI.

No test here reads or scores the evaluation split: the CLI refusals below stop before any
file is read (checked), and the end-to-end runs use the validation split."""

from __future__ import annotations

import json
import time
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import soundfile as sf
from click.testing import CliRunner

from voicereward import corpora
from voicereward.cli import main
from voicereward.errors import UserError
from voicereward.reward import evaluation, natural_eval
from voicereward.reward.evaluation import Clip, ManifestError
from voicereward.reward.pipeline import Feedback


def fb(reward: float | None) -> Feedback:
    reason = None if reward is not None else "confidence 0.10 below 0.79"
    score = 0.0 if reward is None else reward
    return Feedback("t", score, reward, None, reason, "a", "s", 0.1, 0.01, 0.11)


def clip(name, label, kind, words, condition="clean") -> Clip:
    return Clip(Path(name), f"text {name}", label, "v", condition, kind, words)


# --- the breakdown's arithmetic -------------------------------------------------------------


@pytest.fixture
def records():
    """(clips, feedbacks) of a hand-made run: two kinds, three lengths, two no-verdict clips."""
    rows = [
        (clip("a", 1, "praise", 2), fb(0.8)),  # right
        (clip("b", 1, "praise", 5), fb(-0.6)),  # wrong sign
        (clip("c", 1, "praise", 12), fb(None)),  # abstained
        (clip("d", -1, "retry", 3), fb(-0.9)),  # right
        (clip("e", -1, "retry", 4, "snr10"), fb(0.2)),  # wrong sign, however weak
        (clip("f", 0, "stray", 1), fb(0.7)),  # no verdict, given feedback
        (clip("g", 0, "stray", 1, "snr10"), fb(-0.3)),  # a weak reward: right for no verdict
        (clip("h", 0, "no_verdict", 6), fb(None)),  # no feedback: right
    ]
    return [c for c, _ in rows], [f for _, f in rows]


def test_the_breakdown_counts_verdict_clips_per_kind_and_length(records):
    table = natural_eval.breakdown(*records)["all"]
    assert table["verdict"] == {
        "n": 5,
        "coverage": pytest.approx(4 / 5),
        "wrong_sign_rate": pytest.approx(2 / 5),
        "abstain_rate": pytest.approx(1 / 5),
        "correct_sign_rate": pytest.approx(2 / 5),
    }
    praise, retry = table["by_kind"]["praise"], table["by_kind"]["retry"]
    assert list(table["by_kind"]) == ["praise", "retry"]  # no-verdict kinds are not here
    assert praise["n"] == 3 and praise["wrong_sign_rate"] == pytest.approx(1 / 3)
    assert praise["abstain_rate"] == pytest.approx(1 / 3)
    assert praise["coverage"] == pytest.approx(2 / 3)
    assert retry == {
        "n": 2,
        "coverage": 1.0,
        "wrong_sign_rate": 0.5,
        "abstain_rate": 0.0,
        "correct_sign_rate": 0.5,
    }
    lengths = table["by_length"]
    assert list(lengths) == ["1-3", "4-9", "10+"]
    assert [lengths[b]["n"] for b in lengths] == [2, 2, 1]
    assert lengths["1-3"]["wrong_sign_rate"] == 0.0 and lengths["4-9"]["wrong_sign_rate"] == 1.0
    assert lengths["10+"]["abstain_rate"] == 1.0


def test_a_no_verdict_clip_is_never_right_or_wrong_only_given_feedback_or_not(records):
    clips, feedbacks = records
    result = natural_eval.breakdown(clips, feedbacks)
    silent = result["all"]["no_verdict"]
    assert silent["n"] == 3
    assert silent["feedback_rate"] == pytest.approx(1 / 3)  # only |0.7| >= 0.5
    assert silent["any_reward_rate"] == pytest.approx(2 / 3)
    assert silent["by_kind"]["stray"] == {"n": 2, "feedback_rate": 0.5, "any_reward_rate": 1.0}
    assert silent["by_kind"]["no_verdict"]["feedback_rate"] == 0.0
    # the verdict figures are the same with or without the no-verdict clips
    alone = natural_eval.breakdown(clips[:5], feedbacks[:5])["all"]
    assert alone["verdict"] == result["all"]["verdict"]
    assert alone["no_verdict"]["n"] == 0 and alone["no_verdict"]["feedback_rate"] is None


def test_the_breakdown_is_also_given_per_condition(records):
    result = natural_eval.breakdown(*records)
    assert list(result) == ["all", "clean", "snr10"]
    assert result["clean"]["verdict"]["n"] == 4 and result["snr10"]["verdict"]["n"] == 1
    assert result["snr10"]["by_kind"] == {
        "retry": {
            "n": 1,
            "coverage": 1.0,
            "wrong_sign_rate": 1.0,
            "abstain_rate": 0.0,
            "correct_sign_rate": 0.0,
        }
    }
    assert result["snr10"]["no_verdict"]["feedback_rate"] == 0.0
    assert result["clean"]["no_verdict"]["feedback_rate"] == 0.5


def test_first_per_kind_keeps_corpus_order():
    rows = corpora.load_natural("validation")
    first = natural_eval.first_per_kind(rows, 2)
    counts = Counter(u.kind for u in first)
    assert set(counts) == {u.kind for u in rows} and max(counts.values()) == 2
    assert first == [u for u in rows if u in set(first)]
    assert natural_eval.first_per_kind(rows, None) == rows


class StandIn:
    """A pipeline that gives each clip the reward its file name maps to (a stand-in for
    VoiceFeedback: the same attributes evaluation.evaluate reads)."""

    min_confidence = None

    def __init__(self, rewards: dict[str, float | None] | None = None, default=0.9):
        self.rewards, self.default = rewards or {}, default
        self.asr = SimpleNamespace(name="stand-in")
        self.sentiment = SimpleNamespace(
            name="stand-in", score_batch=lambda texts: [self.default] * len(texts)
        )
        self.heard: list[str] = []

    def batch(self, paths):
        self.heard += list(paths)
        return [fb(self.rewards.get(Path(p).name, self.default)) for p in paths]


def test_evaluate_natural_measures_verdict_clips_and_hears_the_others_apart(records):
    clips, feedbacks = records
    rewards = {c.path.name: f.reward for c, f in zip(clips, feedbacks, strict=True)}
    pipeline = StandIn(rewards)
    done = []
    result = natural_eval.evaluate_natural(pipeline, clips, batch_size=3, progress=done.append)
    assert sorted(pipeline.heard) == sorted(str(c.path) for c in clips)  # each clip once
    assert sum(done) == len(clips)
    assert result["n"] == 5  # evaluation.evaluate's figures: the verdict clips only
    assert result["wrong_sign_rate"] == pytest.approx(2 / 5)
    assert result["abstain_rate"] == pytest.approx(1 / 5)
    assert result["breakdown"] == natural_eval.breakdown(clips, feedbacks)
    flagged = [m["path"] for m in result["mistakes"] if "no verdict" in (m["reason"] or "")]
    assert flagged == ["f"]
    report = natural_eval.format_report(result)
    assert "verdict clips, kind" in report and "no-verdict clips given feedback" in report
    assert "praise" in report and "10+" in report
    with pytest.raises(UserError, match="none of the 3 clips gives a verdict"):
        natural_eval.evaluate_natural(pipeline, clips[5:])


# --- manifests with kind and words ----------------------------------------------------------


def _manifest(tmp_path, header: str, rows: list[str]) -> Path:
    for name in ("a.wav", "b.wav", "c.wav"):
        sf.write(tmp_path / name, np.zeros(1600, dtype=np.float32), 16000)
    path = tmp_path / "manifest.csv"
    path.write_text(header + "\n" + "\n".join(rows) + "\n", encoding="utf-8")
    return path


def test_a_manifest_may_carry_kind_and_words(tmp_path):
    path = _manifest(
        tmp_path,
        "path,text,label,voice,condition,kind,words",
        ["a.wav,Well done you,1,me,mic,praise,", "b.wav,Um,0,me,mic,stray,1"],
    )
    a, b = evaluation.read_manifest(path)
    assert (a.kind, a.words, a.label) == ("praise", 3, 1)  # words counted from the text
    assert (b.kind, b.words, b.label) == ("stray", 1, 0)  # label 0: no verdict, with a kind
    plain = _manifest(tmp_path, "path,text,label,voice,condition", ["a.wav,Well done,1,me,mic"])
    (c,) = evaluation.read_manifest(plain)
    assert c.kind is None and c.words is None  # an old manifest reads as before
    assert not natural_eval.has_kinds([c]) and natural_eval.has_kinds([a])


@pytest.mark.parametrize(
    "header, row, message",
    [
        ("path,text,label,voice,condition", "a.wav,Um,0,me,mic", "label must be 1 or -1,"),
        ("path,text,label,voice,condition,kind", "a.wav,Um,2,me,mic,x", "(or 0, no verdict)"),
        ("path,text,label,voice,condition,words", "a.wav,Good,1,me,mic,two", "whole number"),
        ("path,text,label,voice,condition,kind,words", "a.wav,Good,1,me,mic,x,0", "whole number"),
        ("path,text,label,voice,condition,kind", "a.wav,123,1,me,mic,x", "no word to count"),
    ],
)
def test_a_bad_kind_manifest_row_names_its_line(tmp_path, header, row, message):
    with pytest.raises(ManifestError, match="line 2") as caught:
        evaluation.read_manifest(_manifest(tmp_path, header, [row]))
    assert message in str(caught.value)


# --- the command ----------------------------------------------------------------------------


def _one_line_error(result) -> str:
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


@pytest.fixture
def nothing_read(monkeypatch):
    """Fail the test if the command reads the corpus, synthesizes or loads a model."""

    def refuse(*_args, **_kwargs):
        raise AssertionError("the command went on to read, speak or load")

    monkeypatch.setattr("voicereward.reward.pipeline.VoiceFeedback", refuse)
    monkeypatch.setattr(corpora, "load_natural", refuse)
    monkeypatch.setattr(natural_eval, "load_natural", refuse)
    monkeypatch.setattr("voicereward.speech.tts.write_synthesized_set", refuse)


def test_natural_and_manifest_are_exclusive(tmp_path, nothing_read):
    manifest = _manifest(tmp_path, "path,text,label,voice,condition", ["a.wav,Good,1,me,mic"])
    result = CliRunner().invoke(
        main, ["eval", "--natural", "evaluation", "--manifest", str(manifest)]
    )
    assert "--natural or --manifest, not both" in _one_line_error(result)


@pytest.mark.parametrize(
    "args, words",
    [
        (["--natural", "test"], ["'--natural'", "'test'", "validation"]),
        (["--limit", "2"], ["--limit", "--natural"]),
        (["--natural", "fit", "--limit", "0"], ["'--limit'"]),
    ],
)
def test_an_unknown_split_or_a_stray_limit_is_a_usage_error(nothing_read, args, words):
    line = _one_line_error(CliRunner().invoke(main, ["eval", *args]))
    for word in words:
        assert word in line, line


def test_the_natural_options_parse():
    command = main.commands["eval"]
    with command.make_context("eval", ["--natural", "validation", "--limit", "3"]) as ctx:
        assert ctx.params["natural"] == "validation" and ctx.params["limit"] == 3
    with command.make_context("eval", []) as ctx:
        assert ctx.params["natural"] is None and ctx.params["limit"] is None


QUICK = ["eval", "--natural", "validation", "--limit", "1", "--snr", "clean"]
"""One utterance of each kind of the validation split, one espeak-ng voice, clean."""
VOICE = ["--voices", "en-gb-scotland+m3"]


def _figures(output: str) -> dict:
    return json.loads(output[output.index("{") :])


def test_eval_natural_speaks_the_split_and_breaks_it_down(monkeypatch):
    """Real synthesis, a stand-in pipeline that praises everything: the figures follow."""
    monkeypatch.setattr("voicereward.reward.pipeline.VoiceFeedback", lambda *a, **k: StandIn())
    result = CliRunner().invoke(main, [*QUICK, *VOICE, "--json"])
    assert result.exit_code == 0, result.output
    figures = _figures(result.stdout)
    chosen = natural_eval.first_per_kind(corpora.load_natural("validation"), 1)
    verdict = [u for u in chosen if u.sign != 0]
    assert figures["natural_split"] == "validation" and figures["limit_per_kind"] == 1
    assert figures["n"] == len(verdict)
    assert list(figures["by_voice"]) == ["en-gb-scotland+m3"]
    table = figures["breakdown"]["all"]
    assert list(table["by_kind"]) == [u.kind for u in verdict]
    for u in verdict:  # always praising: right on praise, wrong on criticism, never abstains
        assert table["by_kind"][u.kind]["wrong_sign_rate"] == (1.0 if u.sign < 0 else 0.0)
    assert table["verdict"]["coverage"] == 1.0
    assert table["no_verdict"]["n"] == len(chosen) - len(verdict)
    assert table["no_verdict"]["feedback_rate"] == 1.0  # 0.9 on a no-verdict clip is feedback


def test_eval_on_a_manifest_with_kinds_gives_the_breakdown(tmp_path, monkeypatch):
    manifest = _manifest(
        tmp_path,
        "path,text,label,voice,condition,kind",
        [
            "a.wav,Well done,1,me,mic,praise",
            "b.wav,Too far,-1,me,mic,correction",
            "c.wav,Um,0,me,mic,stray",
        ],
    )
    pipeline = StandIn({"b.wav": 0.6, "c.wav": None})
    monkeypatch.setattr("voicereward.reward.pipeline.VoiceFeedback", lambda *a, **k: pipeline)
    result = CliRunner().invoke(main, ["eval", "--manifest", str(manifest)])
    assert result.exit_code == 0, result.output
    assert "verdict clips, kind" in result.stdout and "correction" in result.stdout
    json_run = CliRunner().invoke(main, ["eval", "--manifest", str(manifest), "--json"])
    table = _figures(json_run.stdout)["breakdown"]["mic"]
    assert table["by_kind"]["correction"]["wrong_sign_rate"] == 1.0
    assert table["no_verdict"] == {
        "n": 1,
        "feedback_rate": 0.0,
        "any_reward_rate": 0.0,
        "by_kind": {"stray": {"n": 1, "feedback_rate": 0.0, "any_reward_rate": 0.0}},
    }


@pytest.mark.slow  # 50 s on a 2-core machine; the stand-in test above covers the command
def test_eval_natural_end_to_end_with_the_real_pipeline():
    """The default pipeline on one utterance of each validation kind (never evaluation)."""
    started = time.monotonic()
    result = CliRunner().invoke(main, [*QUICK, *VOICE, "--json"])
    assert result.exit_code == 0, result.output
    figures = _figures(result.stdout)
    table = figures["breakdown"]["clean"]
    assert table == figures["breakdown"]["all"]
    assert sum(g["n"] for g in table["by_kind"].values()) == figures["n"] == table["verdict"]["n"]
    assert sum(g["n"] for g in table["by_length"].values()) == figures["n"]
    for group in [*table["by_kind"].values(), *table["by_length"].values()]:
        assert group["coverage"] + group["abstain_rate"] == pytest.approx(1.0)
        signed = group["correct_sign_rate"] + group["wrong_sign_rate"]
        assert signed <= group["coverage"] + 1e-9  # a reward of exactly 0 has no sign
    assert table["verdict"]["wrong_sign_rate"] == pytest.approx(figures["wrong_sign_rate"])
    assert table["no_verdict"]["n"] == 2
    print(f"eval --natural validation --limit 1: {time.monotonic() - started:.1f} s")
