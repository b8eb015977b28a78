"""The gate fitted to natural speech (issue 28): its signal set, old calibrator files, the
phoneme distance computed only for a calibrator that uses it, the corpus rule's threshold,
and long clear sentences passing the committed gate end to end (espeak-ng + Whisper)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from voicereward.corpora import NATURAL_VOICES, load_dataset, load_natural, normalize
from voicereward.errors import UserError
from voicereward.reward import natural_fit
from voicereward.reward.calibration import (
    ALL_SIGNALS,
    PHRASES_CALIBRATOR_PATH,
    PHRASES_SIGNALS,
    SIGNALS,
    Calibrator,
    default_calibrator,
    measure_signals,
)
from voicereward.reward.pipeline import VoiceFeedback
from voicereward.speech.asr import Transcript
from voicereward.speech.audio import SAMPLE_RATE

OLD_SIGNALS = PHRASES_SIGNALS
"""The signals of the calibrator committed before issue 28."""


def test_the_earlier_gate_lists_its_signals():
    data = json.loads(PHRASES_CALIBRATOR_PATH.read_text())
    assert tuple(data["signals"]) == PHRASES_SIGNALS


def test_the_fitted_signal_set_has_no_phrase_distance():
    assert "phrase_distance" not in SIGNALS and set(SIGNALS) <= set(ALL_SIGNALS)
    assert default_calibrator().signals == SIGNALS


def test_an_old_calibrator_file_with_phrase_distance_still_loads(tmp_path):
    n = len(OLD_SIGNALS)
    old = {
        "signals": list(OLD_SIGNALS),
        "mean": [0.0] * n,
        "scale": [1.0] * n,
        "coefficients": [0.5, 0.0, 0.6, 0.4, -0.7, -0.3, 0.2],
        "intercept": 2.4,
        "min_confidence": 0.79,
        "asr_engine": "whisper:tiny.en",
        "sentiment_model": "student",
        "metadata": {"created_by": "voicereward calibrate"},
    }
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    loaded = Calibrator.load(path)
    assert loaded.signals == OLD_SIGNALS and loaded.uses("phrase_distance")
    values = dict.fromkeys(OLD_SIGNALS, 0.0)
    assert loaded.probability(values) == pytest.approx(1 / (1 + np.exp(-2.4)))
    # a farther phrase lowers the estimate, as that file's coefficient says
    assert loaded.probability({**values, "phrase_distance": 1.0}) < loaded.probability(values)


class _ASR:
    name = "stand-in-asr"

    def transcribe(self, audio, sample_rate=None):
        return Transcript("well done", 0.9, self.name, 0.01, None, -0.1, 0.01, ("well done",))

    def transcribe_batch(self, audios, sample_rate=None):
        return [self.transcribe(a, sample_rate) for a in audios]


class _Lexicon:
    name = "lexicon"

    def score_batch(self, texts):
        return [0.9 for _ in texts]


def _calibrator(signals) -> Calibrator:
    return Calibrator(
        signals=tuple(signals),
        mean=tuple(0.0 for _ in signals),
        scale=tuple(1.0 for _ in signals),
        coefficients=tuple(0.1 for _ in signals),
        intercept=1.0,
        min_confidence=0.5,
        asr_engine=_ASR.name,
        sentiment_model=_Lexicon.name,
    )


class _CountingSnapper:
    built = 0

    def __init__(self, phrases, threshold):
        type(self).built += 1

    def sounds(self, texts):
        return texts

    def nearest(self, text):
        return text, 0.25


@pytest.mark.parametrize("signals", [SIGNALS, OLD_SIGNALS])
def test_the_snapper_is_built_only_for_a_calibrator_that_uses_phrase_distance(monkeypatch, signals):
    from voicereward.speech.asr import snap

    monkeypatch.setattr(snap, "PhraseSnapper", _CountingSnapper)
    _CountingSnapper.built = 0
    feedback = VoiceFeedback(_ASR(), _Lexicon(), calibrator=_calibrator(signals))
    clip = (0.3 * np.sin(np.linspace(0, 900, SAMPLE_RATE))).astype(np.float32)
    result = feedback(clip, SAMPLE_RATE)
    uses = "phrase_distance" in signals
    assert _CountingSnapper.built == int(uses)
    assert ("phrase_distance" in result.signals) == uses
    assert result.confidence is not None and set(signals) <= set(result.signals)


def test_words_per_second_is_a_rate_not_a_length():
    def speech(seconds):
        t = np.arange(int(seconds * SAMPLE_RATE)) / SAMPLE_RATE
        return (0.3 * np.sin(2 * np.pi * 220 * t)).astype(np.float32)

    def heard(text):
        return Transcript(text, 0.9, "x", 0.0, None, -0.1, 0.0, ())

    short = measure_signals(speech(1.0), heard("well done there"), 0.9, [])
    long = measure_signals(speech(4.0), heard("well done there " * 4), 0.9, [])
    assert "phrase_distance" not in short
    assert long["log_seconds"] > short["log_seconds"] + 1  # four times the length
    assert long["words_per_second"] == pytest.approx(short["words_per_second"], rel=0.25)
    few = measure_signals(speech(4.0), heard("well"), 0.9, [])  # speech missed
    assert few["words_per_second"] < long["words_per_second"] / 5


def test_the_evaluation_split_is_refused():
    with pytest.raises(UserError, match="evaluation"):
        natural_fit.load_split("evaluation")
    assert not set(NATURAL_VOICES["evaluation"]) & {
        v for voices in natural_fit.SPLIT_VOICES.values() for v in voices
    }


def _record(condition, label, wrong, p):
    return {
        "condition": condition,
        "label": label,
        "score": 1.0,
        "heard": True,
        "right": not wrong and label != 0,
        "wrong": wrong,
        "p": p,
    }


def test_the_rules_threshold_meets_every_limit_and_is_the_lowest_that_does():
    def confidence(r):
        return r["p"]

    # clean: 1 wrong of 20 (5% > 3%) at 0.40; 10 dB: 1 wrong of 20 (5%, allowed) at 0.30
    validation = [_record("clean", 1, i == 0, 0.4 if i == 0 else 0.9) for i in range(20)]
    validation += [_record("snr10", -1, i == 0, 0.3 if i == 0 else 0.9) for i in range(20)]
    validation += [_record("clean", 0, False, 0.1)]  # no verdict: never counted
    assert natural_fit.choose_threshold(validation, [], confidence) == pytest.approx(0.41)
    # the dataset: 1 wrong of 10 (10% > 4%) at 0.6 raises the threshold past it
    dataset = [_record("clean", 1, i == 0, 0.6 if i == 0 else 0.95) for i in range(10)]
    assert natural_fit.choose_threshold(validation, dataset, confidence) == pytest.approx(0.61)
    never = [_record("clean", 1, True, 1.0)]
    assert natural_fit.choose_threshold(never, [], confidence) is None


LONG_CLEAR = (
    ("Great job, you carried the table all the way across the room without tipping it.", 1),
    ("Well done, that was a really steady lift and you kept everything level the whole time.", 1),
    ("That was terrible, you dropped the table and banged it into the wall again.", -1),
)
"""Long clear feedback in no corpus split and not a dataset phrase."""


def test_the_long_sentences_are_in_no_corpus_list():
    known = {normalize(p.text) for p in load_dataset()}
    for split in ("fit", "validation", "evaluation"):
        known |= {normalize(u.text) for u in load_natural(split)}
    assert not {normalize(text) for text, _ in LONG_CLEAR} & known


def test_long_clear_sentences_get_feedback_of_the_right_sign():
    pytest.importorskip("faster_whisper")
    from voicereward.speech.tts import synthesize

    feedback = VoiceFeedback()  # the defaults: Whisper, the student, the committed gate
    assert feedback.calibrated
    clips = [synthesize(text, "en-us") for text, _ in LONG_CLEAR]
    results = feedback.batch(clips, sample_rate=SAMPLE_RATE)
    for (text, sign), result in zip(LONG_CLEAR, results, strict=True):
        assert result.reward is not None, (text, result.transcript, result.reason)
        assert result.reward * sign > 0, (text, result.transcript, result.reward)
