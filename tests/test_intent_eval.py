"""``voicereward eval --intents SPLIT`` (voicereward.reward.intent_eval): the figures'
arithmetic on hand-made records (wrong directions counted apart from misses), manifests with
intents, the CLI's refusals, and the command end to end.

No test here reads or scores the frozen evaluation list: the refusals stop before any file is
read (checked), and the end-to-end runs use the validation list."""

from __future__ import annotations

import json
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import soundfile as sf
from click.testing import CliRunner

from voicereward.cli import main
from voicereward.language.intent import DIRECTIONS, INTENTS
from voicereward.reward import evaluation, intent_eval
from voicereward.reward.evaluation import Clip, ManifestError
from voicereward.reward.pipeline import Feedback


def fb(reward, intent, advice=None, transcript="t") -> Feedback:
    reason = None if reward is not None else "confidence 0.10 below 0.79"
    return Feedback(
        transcript, 0.0 if reward is None else reward, reward, None, reason, "a", "s",
        0.1, 0.01, 0.11, intent=intent, advice=advice, intent_confidence=0.9,
    )  # fmt: skip


def clip(name, intent, advice=None, condition="clean", voice="v") -> Clip:
    label = intent_eval.SIGN_OF.get(intent, 0)
    return Clip(Path(name), f"text {name}", label, voice, condition, intent=intent, advice=advice)


@pytest.fixture
def records():
    """Eight clips, what was heard of each, and the gate's verdict."""
    return [
        (clip("a", "praise"), fb(0.8, "praise")),  # answered, right
        (clip("b", "criticism"), fb(0.5, "praise")),  # answered, wrong intent and sign
        (clip("c", "correction", "lower"), fb(-0.3, "correction", "raise")),  # wrong direction
        (clip("d", "correction", "lower", "10dB"), fb(None, "correction", "lower")),  # abstained
        (clip("e", "hold", None, "10dB"), fb(None, "correction", "more")),  # wrong, withheld
        (clip("f", "none"), fb(0.1, "hold")),  # advice where none was given: wrong
        (clip("g", "correction", "raise", "10dB"), fb(-0.7, "criticism")),  # a miss, not wrong
        (clip("h", "praise", None, "10dB"), fb(None, None, transcript="")),  # nothing heard
    ]


def test_the_figures_count_answered_clips_and_wrong_directions_apart(records):
    figures = intent_eval.intent_figures(records)
    assert figures["n"] == 8 and figures["answered"] == 5
    assert figures["coverage"] == 5 / 8 and figures["abstain_rate"] == 3 / 8
    assert figures["intent_rate"] == 1 / 5  # a only, of a b c f g
    assert figures["intent_rate_all"] == 2 / 8  # a, and d (right but withheld)
    assert figures["wrong_direction_rate"] == 2 / 8  # c, f: answered
    assert figures["wrong_direction_ungated_rate"] == 3 / 8  # and e, which the gate withheld
    sign = figures["sign"]  # praise a, h; criticism b
    assert sign["n"] == 3
    assert sign["correct_sign_rate"] == pytest.approx(1 / 3)
    assert sign["wrong_sign_rate"] == pytest.approx(1 / 3)
    assert sign["abstain_rate"] == pytest.approx(1 / 3)


def test_the_summary_groups_by_condition_voice_and_intent(records):
    clips, feedbacks = zip(*records, strict=True)
    result = intent_eval.summarize_intents(clips, feedbacks)
    assert result["intent_rate"] == 1 / 5 and result["target_met"] is False
    assert list(result["by_condition"]) == ["10dB", "clean"]
    assert result["by_condition"]["clean"]["n"] == 4
    assert result["by_condition"]["clean"]["wrong_direction_rate"] == 2 / 4
    assert result["by_condition"]["10dB"]["wrong_direction_ungated_rate"] == 1 / 4
    assert result["by_voice_condition"]["v/10dB"]["answered"] == 1
    assert list(result["by_intent"]) == [
        "praise",
        "criticism",
        "correction",
        "correction:raise",
        "correction:lower",
        "hold",
        "none",
    ]
    assert result["by_intent"]["correction"]["n"] == 3
    assert result["by_intent"]["correction:lower"]["intent_rate_all"] == 1 / 2
    assert result["by_intent"]["hold"]["wrong_direction_rate"] == 0.0  # withheld
    assert result["confusion"]["correction:lower"] == {"correction:raise": 1, "correction:lower": 1}
    assert result["confusion"]["praise"] == {"praise": 1, "-": 1}
    assert [m["label"] for m in result["mistakes"]] == [
        "criticism",
        "correction:lower",
        "hold",
        "none",
        "correction:raise",
        "praise",
    ]
    assert [m["wrong_direction"] for m in result["mistakes"]] == [False, True, True, True] + [
        False,
        False,
    ]
    report = intent_eval.format_intent_report(result)
    assert "intent right on answered clips: 20.0% (target >= 90%: MISSED)" in report
    assert "correction:lower" in report and "v/10dB" in report


@pytest.mark.parametrize(
    "label, heard, wrong",
    [
        (("correction", "raise"), ("correction", "lower"), True),
        (("correction", "raise"), ("hold", None), True),  # keep is not up
        (("hold", None), ("correction", "less"), True),
        (("praise", None), ("correction", "more"), True),
        (("none", None), ("hold", None), True),
        (("correction", "more"), ("correction", "more"), False),
        (("hold", None), ("hold", None), False),
        (("correction", "less"), ("criticism", None), False),  # a miss of its advice
        (("correction", "less"), ("correction", None), False),  # no direction heard
        (("criticism", None), ("praise", None), False),  # a wrong sign, not a direction
        (("praise", None), (None, None), False),
    ],
)
def test_what_counts_as_a_wrong_direction(label, heard, wrong):
    assert intent_eval.wrong_direction(clip("x", *label), fb(0.5, *heard)) is wrong


def test_no_clip_answered_gives_no_intent_rate():
    figures = intent_eval.intent_figures([(clip("a", "hold"), fb(None, "hold"))])
    assert figures["intent_rate"] is None and figures["intent_rate_all"] == 1.0
    assert figures["sign"]["n"] == 0 and figures["sign"]["wrong_sign_rate"] is None


def test_the_lists_are_read_with_their_labels():
    rows = intent_eval.load_intent_list("validation")
    assert len(rows) == 151
    assert {r.intent for r in rows} == set(INTENTS)
    assert {r.advice for r in rows if r.intent == "correction"} == set(DIRECTIONS)
    chosen = intent_eval.first_per_label(rows, 1)
    names = [intent_eval.label_name(r.intent, r.advice) for r in chosen]
    assert len(names) == len(set(names)) == len(INTENTS) - 1 + len(DIRECTIONS)
    with pytest.raises(intent_eval.UserError, match="no intent list 'train'"):
        intent_eval.load_intent_list("train")


def test_the_default_voices_leave_piper_out_with_a_note(monkeypatch):
    monkeypatch.setattr("voicereward.speech.tts.neural_voices", lambda: ("piper:joe",))
    assert intent_eval.default_voices() == (("piper:joe", "en-us+m7"), None)
    monkeypatch.setattr("voicereward.speech.tts.neural_voices", lambda: ())
    voices, note = intent_eval.default_voices()
    assert voices == ("en-us+m7",) and "piper:joe is not installed" in note


# --- manifests with intents -----------------------------------------------------------------


def _manifest(folder: Path, header: str, rows: list[str]) -> Path:
    for row in rows:
        name = row.split(",")[0]
        sf.write(folder / name, np.zeros(1600, dtype=np.float32), 16000)
    path = folder / "manifest.csv"
    path.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")
    return path


HEADER = "path,text,label,voice,condition,intent,advice"


def test_a_manifest_may_carry_intent_and_advice(tmp_path):
    manifest = _manifest(
        tmp_path,
        HEADER,
        ["a.wav,Lower it,0,me,mic,correction,lower", "b.wav,Good,1,me,mic,praise,"],
    )
    clips = evaluation.read_manifest(manifest)
    assert [(c.intent, c.advice, c.label) for c in clips] == [
        ("correction", "lower", 0),
        ("praise", None, 1),
    ]
    plain = _manifest(tmp_path, "path,text,label,voice,condition", ["c.wav,Good,1,me,mic"])
    assert evaluation.read_manifest(plain)[0].intent is None


@pytest.mark.parametrize(
    "row, message",
    [
        ("a.wav,Hm,0,me,mic,shrug,", "line 2: intent must be one of praise"),
        ("a.wav,Up,0,me,mic,correction,", "line 2: a correction's advice must be one of raise"),
        ("a.wav,Up,0,me,mic,correction,sideways", "got 'sideways'"),
        ("a.wav,Good,1,me,mic,praise,raise", "only a correction has advice"),
        ("a.wav,Good,1,me,mic,,", "line 2: empty intent"),
        ("a.wav,Good,0.5,me,mic,praise,", "label must be 1 or -1 (or 0, no verdict)"),
    ],
)
def test_a_bad_intent_row_names_its_line(tmp_path, row, message):
    manifest = _manifest(tmp_path, HEADER, [row])
    with pytest.raises(ManifestError, match=message.replace("(", r"\(").replace(")", r"\)")):
        evaluation.read_manifest(manifest)
    result = CliRunner().invoke(main, ["eval", "--manifest", str(manifest)])
    assert result.exit_code == 2, result.output


# --- the command ----------------------------------------------------------------------------


@pytest.fixture
def nothing_read(monkeypatch):
    """Fail the test if the command reads a list, synthesizes or loads a model."""

    def refuse(*_args, **_kwargs):
        raise AssertionError("the command went on to read, speak or load")

    monkeypatch.setattr("voicereward.reward.pipeline.VoiceFeedback", refuse)
    monkeypatch.setattr(intent_eval, "load_intent_list", refuse)
    monkeypatch.setattr("voicereward.speech.tts.write_synthesized_set", refuse)


@pytest.mark.parametrize(
    "args, words",
    [
        (["--intents", "evaluation", "--natural", "validation"], "--natural or --intents"),
        (["--intents", "evaluation", "--manifest", "m.csv"], "--intents or --manifest"),
        (["--intents", "evaluation", "--runs", "2"], "leave out --runs and --plots"),
        (["--intents", "evaluation", "--plots", "out"], "leave out --runs and --plots"),
        (["--intents", "train"], "'train'"),
        (["--limit", "2"], "--intents list"),
        (["--intents", "evaluation", "--voices", "xx-nonsense"], "xx-nonsense"),
    ],
)
def test_bad_combinations_are_refused_before_anything_is_read(
    tmp_path, monkeypatch, nothing_read, args, words
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "m.csv").write_text("path,text,label,voice,condition\n", encoding="utf-8")
    result = CliRunner().invoke(main, ["eval", *args])
    assert result.exit_code == 2, result.output
    assert words in result.output, result.output


class StandIn:
    """The pipeline, hearing every clip as "lower your end", confidently."""

    min_confidence = 0.79
    asr = SimpleNamespace(name="stand-in")
    sentiment = SimpleNamespace(name="stand-in")

    def __init__(self, *args, **kwargs) -> None:
        self.options = kwargs

    def batch(self, paths):
        return [fb(-0.5, "correction", "lower") for _ in paths]


QUICK = ["eval", "--intents", "validation", "--limit", "1", "--snr", "clean"]
"""One utterance of each intent and direction of the validation list, clean."""
VOICE = ["--voices", "en-us"]


def _figures(output: str) -> dict:
    return json.loads(output[output.index("{") :])


def test_eval_intents_speaks_the_list_and_scores_what_was_understood(monkeypatch):
    """Real synthesis, a stand-in pipeline that hears "lower" everywhere: the figures follow."""
    made = []
    monkeypatch.setattr(
        "voicereward.reward.pipeline.VoiceFeedback",
        lambda *a, **k: made.append(StandIn(*a, **k)) or made[-1],
    )
    result = CliRunner().invoke(main, [*QUICK, *VOICE, "--json"])
    assert result.exit_code == 0, result.output
    assert made[0].options["intents"] is True  # the intent reader is required, not optional
    figures = _figures(result.stdout)
    assert figures["intent_list"] == "validation" and figures["limit_per_label"] == 1
    assert figures["n"] == 9 and figures["answered"] == 9  # 4 intents + 5 directions
    assert figures["intent_rate"] == pytest.approx(1 / 9)  # only the "lower" clip is right
    assert figures["wrong_direction_rate"] == pytest.approx(8 / 9)  # advice on every other
    assert figures["by_intent"]["correction:lower"]["intent_rate"] == 1.0
    assert figures["sign"]["wrong_sign_rate"] == 0.5  # the praise clip got -0.5
    assert list(figures["by_voice"]) == ["en-us"] and list(figures["by_condition"]) == ["clean"]
    assert "mistakes" not in figures
    text = CliRunner().invoke(main, [*QUICK, *VOICE, "--mistakes"])
    assert text.exit_code == 0, text.output
    assert "intent right on answered clips: 11.1%" in text.stdout
    assert "heard correction:lower" in text.stdout


def test_eval_on_a_manifest_with_intents_gives_the_intent_figures(tmp_path, monkeypatch):
    manifest = _manifest(
        tmp_path, HEADER, ["a.wav,Lower it,0,me,mic,correction,lower", "b.wav,Up,0,me,mic,hold,"]
    )
    monkeypatch.setattr("voicereward.reward.pipeline.VoiceFeedback", StandIn)
    result = CliRunner().invoke(main, ["eval", "--manifest", str(manifest), "--json"])
    assert result.exit_code == 0, result.output
    figures = _figures(result.stdout)
    assert figures["intent_rate"] == 0.5 and figures["wrong_direction_rate"] == 0.5
    assert figures["skipped_unreadable"] == []


@pytest.mark.slow  # about a minute on a 2-core machine; the stand-in test covers the command
def test_eval_intents_end_to_end_with_the_real_pipeline():
    """The default pipeline on one utterance of each validation label (never evaluation)."""
    started = time.monotonic()
    result = CliRunner().invoke(main, [*QUICK, *VOICE, "--json", "--mistakes"])
    assert result.exit_code == 0, result.output
    figures = _figures(result.stdout)
    assert figures["n"] == 9 and figures["by_condition"]["clean"]["n"] == 9
    assert figures["asr_engine"].startswith("whisper")
    assert figures["coverage"] + figures["abstain_rate"] == pytest.approx(1.0)
    assert sum(g["n"] for k, g in figures["by_intent"].items() if ":" not in k) == 9
    assert sum(sum(h.values()) for h in figures["confusion"].values()) == 9
    # the intent head read every transcript: no clip with a transcript lacks an intent
    heard = sum(n for h in figures["confusion"].values() for k, n in h.items() if k != "-")
    assert heard >= 8, figures["confusion"]
    assert figures["intent_rate_all"] >= 0.5, figures["mistakes"]
    print(f"eval --intents validation --limit 1: {time.monotonic() - started:.1f} s")
