"""The manifest reader's errors and the evaluation figures (with stand-in components)."""

from __future__ import annotations

import pytest

from voicereward.reward import evaluation
from voicereward.reward.evaluation import Clip, ManifestError
from voicereward.reward.pipeline import Feedback

HEADER = "path,text,label,voice,condition\n"


def write_manifest(tmp_path, body: str, header: str = HEADER, files=("a.wav",)):
    for name in files:
        (tmp_path / name).write_bytes(b"RIFF")
    path = tmp_path / "manifest.csv"
    path.write_text(header + body, encoding="utf-8")
    return path


def test_manifest_paths_are_relative_to_the_csv(tmp_path):
    path = write_manifest(tmp_path, "a.wav,Well done,1,me,kitchen\n")
    (clip,) = evaluation.read_manifest(path)
    assert clip == Clip(tmp_path / "a.wav", "Well done", 1, "me", "kitchen")


def test_manifest_missing_csv(tmp_path):
    with pytest.raises(ManifestError, match="not found.*voicereward synth"):
        evaluation.read_manifest(tmp_path / "nope.csv")


def test_manifest_bad_header(tmp_path):
    path = write_manifest(tmp_path, "a.wav,Well done,1\n", header="file,text,label\n")
    with pytest.raises(ManifestError, match=r"lacks column\(s\) \['path', 'voice', 'condition'\]"):
        evaluation.read_manifest(path)


@pytest.mark.parametrize("label", ["good", "0", "2", ""])
def test_manifest_bad_label(tmp_path, label):
    path = write_manifest(tmp_path, f"a.wav,Well done,{label},me,clean\n")
    with pytest.raises(ManifestError, match="line 2: label must be 1 or -1"):
        evaluation.read_manifest(path)


def test_manifest_missing_audio_file_names_every_bad_line(tmp_path):
    path = write_manifest(
        tmp_path, "a.wav,Well done,1,me,clean\nb.wav,Try again,-1,me,clean\nc.wav,Bad,-1,x,y\n"
    )
    with pytest.raises(ManifestError, match="line 3: audio file .*b.wav.*line 4"):
        evaluation.read_manifest(path)


def fb(transcript: str, score: float | None, reward: float | None) -> Feedback:
    reason = None if reward is not None else "no speech detected"
    return Feedback(transcript, score, reward, None, reason, "a", "s", 0.1, 0.01, 0.11)


def test_summarize_counts_each_rate_over_the_right_clips(tmp_path):
    clips = [
        Clip(tmp_path / "1", "That's right", 1, "v1", "clean"),
        Clip(tmp_path / "2", "Try again", -1, "v1", "clean"),
        Clip(tmp_path / "3", "Try again", -1, "v2", "snr10"),
        Clip(tmp_path / "4", "Well done", 1, "v2", "snr10"),
    ]
    feedbacks = [
        fb("that is right.", 0.7, 0.7),  # exact after normalisation
        fb("try a gain", -0.4, -0.4),  # ASR wrong, sign right
        fb("", None, None),  # nothing heard
        fb("well done", -0.2, -0.2),  # ASR right, sentiment wrong
    ]
    reference = {"That's right": 0.9, "Try again": -0.5, "Well done": 0.8}
    result = evaluation.summarize(clips, feedbacks, reference)
    assert result["n"] == 4
    assert result["asr_sentence_rate"] == pytest.approx(2 / 4)
    assert result["sentiment_rate"] == pytest.approx(1.0)
    assert result["sentiment_asr_rate"] == pytest.approx(2 / 3)
    assert result["end_to_end_sign_rate"] == pytest.approx(2 / 4)
    assert result["none_rate"] == pytest.approx(1 / 4)
    assert result["by_condition"]["snr10"]["none_rate"] == pytest.approx(0.5)
    assert result["by_voice_condition"]["v1/clean"]["end_to_end_sign_rate"] == 1.0
    assert len(result["mistakes"]) == 3


def gated(score: float | None, confidence: float | None, threshold: float = 0.5) -> Feedback:
    """A clip's feedback under a confidence gate at ``threshold``."""
    if score is None:
        return Feedback("", None, None, None, "no speech detected", "a", "s", 0.1, 0.0, 0.1)
    withheld = confidence is not None and confidence < threshold
    reason = f"confidence {confidence:.2f} below {threshold:.2f}" if withheld else None
    reward = None if withheld else score
    return Feedback("t", score, reward, confidence, reason, "a", "s", 0.1, 0.01, 0.11)


def five_gated_feedbacks():
    """(reward, confidence) of five clips, shared by the harm-rate and risk-coverage tests."""
    return [
        gated(0.8, 0.9),
        gated(-0.3, 0.4),
        gated(0.5, 0.7),
        gated(None, None),
        gated(0.6, None),
    ]


def test_harm_rates_count_wrong_signs_and_abstentions_over_all_clips(tmp_path):
    clips = [
        Clip(tmp_path / str(i), "x", label, "v", "clean")
        for i, label in enumerate([1, 1, -1, -1, 1])
    ]
    feedbacks = five_gated_feedbacks()
    result = evaluation.summarize(clips, feedbacks, {"x": 0.5})
    assert result["correct_sign_rate"] == pytest.approx(2 / 5)  # clips 0 and 4
    assert result["wrong_sign_rate"] == pytest.approx(1 / 5)  # clip 2 answered wrongly
    assert result["abstain_rate"] == result["none_rate"] == pytest.approx(2 / 5)
    assert result["coverage"] == pytest.approx(3 / 5)
    assert result["wrong_when_answered"] == pytest.approx(1 / 3)
    assert result["by_voice"]["v"]["wrong_sign_rate"] == pytest.approx(1 / 5)
    assert result["asr_sentence_rate_clean"] == result["asr_sentence_rate"]


def test_risk_coverage_moves_the_threshold_over_every_heard_clip(tmp_path):
    labels = [1, 1, -1, -1, 1]
    feedbacks = five_gated_feedbacks()
    curve = {round(p["threshold"], 2): p for p in evaluation.risk_coverage(feedbacks, labels)}
    # at 0 every heard clip answers, the withheld one (confidence 0.4, wrong sign) included
    assert curve[0.0] == {"threshold": 0.0, "coverage": 4 / 5, "wrong_sign_rate": 2 / 5}
    assert curve[0.5]["coverage"] == pytest.approx(3 / 5)
    assert curve[0.8] == {"threshold": 0.8, "coverage": 2 / 5, "wrong_sign_rate": 0.0}
    coverages = [p["coverage"] for p in curve.values()]
    assert coverages == sorted(coverages, reverse=True)


def test_eval_plots(tmp_path):
    clips = [
        Clip(tmp_path / "1", "x", 1, "v", "clean"),
        Clip(tmp_path / "2", "x", -1, "v", "snr10"),
    ]
    result = evaluation.summarize(clips, [gated(0.8, 0.9), gated(0.4, 0.3)], {"x": 0.5})
    written = evaluation.write_plots(result, tmp_path / "plots")
    assert {p.name for p in written} == {"risk_coverage.png", "reliability.png"}
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in written)


def test_unreadable_clips_are_errors_not_abstentions(tmp_path):
    import numpy as np
    import soundfile as sf

    good = tmp_path / "good.wav"
    sf.write(good, np.zeros(1600, dtype=np.float32), 16000)
    (tmp_path / "bad.wav").write_bytes(b"RIFF but not audio at all")
    sf.write(tmp_path / "long.wav", np.zeros(16000 * 3, dtype=np.float32), 16000)
    clips = [
        Clip(tmp_path / name, "well done", 1, "me", "clean")
        for name in ("good.wav", "bad.wav", "long.wav")
    ]
    with pytest.raises(evaluation.UnreadableAudio, match="2 of 3 clips") as caught:
        evaluation.check_audio(clips, max_seconds=2.0)
    assert "bad.wav" in str(caught.value) and "long.wav" in str(caught.value)
    usable, skipped = evaluation.check_audio(clips, max_seconds=2.0, skip_unreadable=True)
    assert usable == clips[:1]
    assert [s["path"] for s in skipped] == [str(clips[1].path), str(clips[2].path)]
    with pytest.raises(evaluation.UnreadableAudio, match="none of the 1"):
        evaluation.check_audio(clips[1:2], skip_unreadable=True)
