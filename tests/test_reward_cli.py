"""The ``voicereward reward`` and ``voicereward eval`` commands, on files from ``synth``."""

import csv
import json

import pytest
from click.testing import CliRunner

from voicereward.cli import main

DATASET_HEADER = "id,text,label,source,source_score,rule\n"


@pytest.fixture(scope="module")
def synthesized(tmp_path_factory):
    """Two dataset phrases spoken by one voice, as ``voicereward synth`` writes them."""
    folder = tmp_path_factory.mktemp("synth")
    dataset = folder / "phrases.csv"
    dataset.write_text(
        DATASET_HEADER + "pos-01,Well done,1,test,,x\nneg-01,Try again,-1,test,,x\n",
        encoding="utf-8",
    )
    out = folder / "set"
    args = ["synth", "--out", str(out), "--voices", "en-us", "--snr", "clean"]
    result = CliRunner().invoke(main, [*args, "--dataset", str(dataset)])
    assert result.exit_code == 0, result.output
    manifest = out / "manifest.csv"
    with open(manifest, newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    return manifest, {row["text"]: out / row["path"] for row in rows}


def _json_lines(output: str) -> list[dict]:
    """The JSON records of ``reward --json`` (model-loading messages share the output here)."""
    return [
        json.loads(line[line.index('{"path"') :])
        for line in output.splitlines()
        if '{"path"' in line
    ]


def test_reward_json_gives_one_record_per_file(synthesized):
    _manifest, files = synthesized
    paths = [str(files["Well done"]), str(files["Try again"])]
    result = CliRunner().invoke(main, ["reward", "--json", *paths])
    assert result.exit_code == 0, result.output
    records = _json_lines(result.output)
    assert [r["path"] for r in records] == paths
    assert records[0]["text"].lower().startswith("well done") and records[0]["reward"] > 0
    assert records[1]["reward"] < 0
    for r in records:  # understood, so no reason; the default --scale is 1
        assert r["reason"] is None and r["reward"] == pytest.approx(r["score"])


def test_reward_of_a_file_that_is_not_audio_is_none_with_a_reason(tmp_path):
    text = tmp_path / "notes.wav"
    text.write_text("not audio", encoding="utf-8")
    result = CliRunner().invoke(main, ["reward", "--json", str(text)])
    assert result.exit_code == 1, result.output  # printed, and the exit status says so
    [record] = _json_lines(result.output)
    assert record["reward"] is None and record["text"] == ""
    assert record["reason"].startswith("invalid audio: ") and "notes.wav" in record["reason"]


def test_snap_vocabulary_flag(synthesized):
    _manifest, files = synthesized
    runner = CliRunner()
    snapped = runner.invoke(main, ["reward", "--snap-vocabulary", "0.3", str(files["Well done"])])
    assert snapped.exit_code == 0, snapped.output
    assert "well done" in snapped.output.lower()
    other_engine = runner.invoke(
        main, ["reward", "--asr", "vosk", "--snap-vocabulary", "0.3", str(files["Well done"])]
    )
    assert other_engine.exit_code == 2 and "only the whisper engine" in other_engine.output
    out_of_range = runner.invoke(main, ["reward", "--snap-vocabulary", "2", "x.wav"])
    assert out_of_range.exit_code == 2
    assert "--snap-vocabulary" in out_of_range.output and "0.0<=x<=1.0" in out_of_range.output


def test_eval_on_a_manifest_prints_the_figures(synthesized):
    manifest, _files = synthesized
    result = CliRunner().invoke(main, ["eval", "--manifest", str(manifest), "--json"])
    assert result.exit_code == 0, result.output
    figures = json.loads(result.output[result.output.index("{") :])
    assert figures["n"] == 2 and figures["sentiment_rate"] == 1.0
    # both clips give a reward of the right sign (test_reward_json_gives_one_record_per_file)
    assert figures["end_to_end_sign_rate"] == 1.0 and figures["none_rate"] == 0.0
    assert list(figures["by_voice_condition"]) == ["en-us/clean"]
    only = figures["by_condition"]["clean"]  # one voice, one condition: the whole set
    assert list(figures["by_condition"]) == ["clean"] and only["n"] == 2
    for key in ("asr_sentence_rate", "sentiment_rate", "end_to_end_sign_rate", "none_rate"):
        assert only[key] == figures[key], key
    per_voice = figures["by_voice_condition"]["en-us/clean"]
    for key in ("wrong_sign_rate", "abstain_rate", "correct_sign_rate"):
        assert key in figures and key in per_voice and key in figures["by_voice"]["en-us"]
    assert figures["abstain_rate"] == figures["none_rate"] and figures["risk_coverage"]
    assert figures["asr_sentence_rate_clean"] is not None


def test_reward_reaches_every_engine_model_and_the_gate(synthesized, tmp_path):
    _manifest, files = synthesized
    well_done = str(files["Well done"])
    vocabulary = tmp_path / "phrases.txt"
    vocabulary.write_text("Well done\nTry again\n", encoding="utf-8")
    runner = CliRunner()
    grammar = runner.invoke(
        main,
        ["reward", "--json", "--asr", "pocketsphinx", "--vocabulary", str(vocabulary), well_done],
    )
    assert grammar.exit_code == 0, grammar.output
    [record] = _json_lines(grammar.output)
    assert record["asr_engine"] == "pocketsphinx:grammar" and record["text"] == "well done"
    tiny = runner.invoke(
        main, ["reward", "--json", "--model", "tiny.en", "--min-confidence", "none", well_done]
    )
    [record] = _json_lines(tiny.output)
    assert record["asr_engine"] == "whisper:tiny.en" and record["reward"] > 0
    strict = runner.invoke(main, ["reward", "--json", "--min-confidence", "1", well_done])
    [record] = _json_lines(strict.output)
    assert record["reward"] is None and "confidence" in record["reason"]
    for bad in ("2", "sure"):
        refused = runner.invoke(main, ["reward", "--min-confidence", bad, well_done])
        assert refused.exit_code == 2 and "--min-confidence" in refused.output
    no_model = runner.invoke(main, ["reward", "--asr", "pocketsphinx", "--model", "x", well_done])
    assert no_model.exit_code == 2 and "--model" in no_model.output


def test_transcribe_takes_the_same_engine_options(synthesized):
    _manifest, files = synthesized
    result = CliRunner().invoke(
        main,
        ["transcribe", "--json", "--asr", "whisper", "--model", "tiny.en", str(files["Try again"])],
    )
    assert result.exit_code == 0, result.output
    record = json.loads(result.output[result.output.index("{") :])
    assert record["engine"] == "whisper:tiny.en" and record["text"].lower().startswith("try again")
