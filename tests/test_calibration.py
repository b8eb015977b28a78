"""voicereward.reward.calibration: the committed calibrator (loading, monotonicity, metadata), the
logistic fit, the calibration error, the SNR estimate, and the threshold rule."""

from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pytest

from voicereward.corpora import CORPORA_DIR, NATURAL_VOICES, normalize
from voicereward.reward import calibration_fit
from voicereward.reward.calibration import (
    SIGNALS,
    CalibrationError,
    Calibrator,
    default_calibrator,
    estimate_snr_db,
    expected_calibration_error,
    fit_logistic,
    reliability_bins,
)
from voicereward.speech.audio import add_noise
from voicereward.speech.tts import synthesize


@pytest.fixture(scope="module")
def committed() -> Calibrator:
    return default_calibrator()


def _at_mean(model: Calibrator, **changes: float) -> dict[str, float]:
    values = dict(zip(model.signals, model.mean, strict=True))
    values.update(changes)
    return values


@pytest.mark.parametrize(
    ("signal", "direction"),
    [("avg_logprob", 1), ("nbest_agreement", 1), ("magnitude", 1)],
)
def test_the_committed_calibrator_rises_with_the_signals_of_a_sure_answer(
    committed, signal, direction
):
    index = committed.signals.index(signal)
    mean, scale = committed.mean[index], committed.scale[index]
    steps = [mean + k * scale for k in (-2, -1, 0, 1, 2)]
    probabilities = [committed.probability(_at_mean(committed, **{signal: x})) for x in steps]
    assert all(np.diff(probabilities) * direction > 0), (signal, probabilities)


def test_every_signal_moves_the_estimate_one_way_only(committed):
    rng = np.random.default_rng(0)
    for index, signal in enumerate(committed.signals):
        base = _at_mean(
            committed,
            **{
                s: m + rng.normal() * sc
                for s, m, sc in zip(committed.signals, committed.mean, committed.scale, strict=True)
            },
        )
        xs = committed.mean[index] + committed.scale[index] * np.linspace(-3, 3, 13)
        ps = [committed.probability({**base, signal: x}) for x in xs]
        signs = set(np.sign(np.diff(ps)).tolist()) - {0.0}
        assert len(signs) <= 1, signal


def test_the_committed_calibrator_records_what_it_was_fitted_for(committed):
    assert committed.signals == SIGNALS
    assert committed.asr_engine.startswith("whisper:") and committed.sentiment_model
    assert 0.0 <= committed.min_confidence <= 1.0
    meta = committed.metadata
    splits = meta["splits"]
    # fitted on the natural fit voices and the dataset's; chosen on the validation voices;
    # the evaluation split's voices are in no split (corpora/natural/README.md)
    assert tuple(splits["fit"]["natural_voices"]) == NATURAL_VOICES["fit"]
    assert tuple(splits["validation"]["voices"]) == NATURAL_VOICES["validation"]
    used = {
        v
        for split in ("fit", "validation", "dataset_check")
        for key, voices in splits[split].items()
        if "voices" in key
        for v in voices
    }
    assert not used & set(NATURAL_VOICES["evaluation"])
    # the threshold is the one the rule chose, and its recorded figures meet the rule
    figures = meta["figures"]
    assert meta["rule_met"] and figures["threshold"] == committed.min_confidence
    validation = figures["validation"]["by_condition"]
    assert validation["clean"]["gated"]["wrong_sign_rate"] <= 0.03
    assert validation["snr10"]["gated"]["wrong_sign_rate"] <= 0.05
    assert figures["dataset"]["all"]["gated"]["wrong_sign_rate"] <= 0.04
    assert set(figures["validation"]["by_condition_bucket"]["clean"]) == {"1-3", "4-9", "10+"}
    assert 0.0 <= figures["validation"]["ece"] <= 1.0
    # the sentiment model it was fitted with, by hash
    assert len(meta["sentiment_files"]["weights_sha256"]) == 64


def test_save_and_load_round_trip(tmp_path, committed):
    path = committed.save(tmp_path / "c.json")
    assert Calibrator.load(path) == committed


@pytest.mark.parametrize(
    "content", ["not json", json.dumps({"signals": ["avg_logprob"]}), json.dumps([1, 2])]
)
def test_a_broken_calibrator_file_says_how_to_make_one(tmp_path, content):
    path = tmp_path / "c.json"
    path.write_text(content)
    with pytest.raises(CalibrationError, match="voicereward calibrate"):
        Calibrator.load(path)
    with pytest.raises(CalibrationError, match="voicereward calibrate"):
        Calibrator.load(tmp_path / "missing.json")


def test_mismatched_coefficients_are_refused(tmp_path, committed):
    broken = dataclasses.replace(committed, coefficients=committed.coefficients[:-1])
    with pytest.raises(CalibrationError, match="do not match"):
        Calibrator.load(broken.save(tmp_path / "c.json"))


def test_fit_logistic_recovers_known_weights():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(4000, 2))
    truth = np.array([2.0, -1.0])
    y = (rng.random(4000) < 1 / (1 + np.exp(-(x @ truth + 0.5)))).astype(float)
    weights, intercept = fit_logistic(x, y, l2=0.0)
    assert weights == pytest.approx(truth, abs=0.15) and intercept == pytest.approx(0.5, abs=0.1)


def test_calibration_error_and_reliability_bins():
    assert expected_calibration_error([0.75] * 4, [True, True, True, False]) == pytest.approx(0)
    assert expected_calibration_error([0.9] * 10, [False] * 10) == pytest.approx(0.9)
    rows = reliability_bins([0.05, 0.15, 0.95, 0.95], [False, False, True, False])
    assert [r["n"] for r in rows] == [1, 1, 2] and rows[-1]["accuracy"] == 0.5


def test_the_snr_estimate_falls_with_added_noise():
    clean = synthesize("That is not how you do it")
    estimates = [estimate_snr_db(clean)] + [
        estimate_snr_db(add_noise(clean, snr, seed=0)) for snr in (20, 10, 0)
    ]
    assert estimates == sorted(estimates, reverse=True) and estimates[0] > estimates[-1] + 10


def test_the_threshold_is_the_lowest_that_meets_every_wrong_sign_limit():
    def record(condition, wrong):
        return {
            "condition": condition,
            "score": 1.0,
            "heard": True,
            "right": not wrong,
            "wrong": wrong,
        }

    # clean: one wrong clip of 10 at confidence 0.4; noisy: one wrong of 10 at 0.2
    records = [record("clean", i == 0) for i in range(10)] + [
        record("snr10", i == 0) for i in range(10)
    ]
    confidences = [0.4] + [0.9] * 9 + [0.2] + [0.8] * 9
    assert calibration_fit.choose_threshold(records, confidences) == pytest.approx(0.41)


def test_the_threshold_is_chosen_on_the_neural_validation_clips_and_no_fit_clip_is_reported():
    seen, other = calibration_fit.SEEN_NEURAL_VOICE, "piper:joe"
    espeak_validation = calibration_fit.VALIDATION_VOICES[0]
    records = [
        {"split": split, "voice": voice}
        for split, voice in (
            ("fit", seen),
            ("fit", calibration_fit.FIT_VOICES[0]),
            ("validation", seen),
            ("validation", espeak_validation),
            ("test", seen),
            ("test", other),
            ("test", calibration_fit.TEST_ESPEAK_VOICES[0]),
        )
    ]
    groups = calibration_fit.report_groups(records, held_out_family=(other,))
    assert groups[calibration_fit.THRESHOLD_GROUP] == [{"split": "validation", "voice": seen}]
    assert groups["test_heldout_family"] == [{"split": "test", "voice": other}]
    assert groups["validation_espeak"] == [{"split": "validation", "voice": espeak_validation}]
    reported = [r for members in groups.values() for r in members]
    assert len(reported) == 5 and not [r for r in reported if r["split"] == "fit"]


def test_the_calibration_phrases_are_in_no_other_list():
    def texts(path):
        with open(path, newline="", encoding="utf-8") as handle:
            return {normalize(row["text"]) for row in csv.DictReader(handle)}

    mine = texts(calibration_fit.CALIBRATION_PHRASES_PATH)
    for other in ("feedback_phrases.csv", "heldout_feedback.csv", "task_feedback_eval.csv"):
        if (CORPORA_DIR / other).exists():
            assert not mine & texts(CORPORA_DIR / other), other
