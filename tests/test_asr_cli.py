"""The ``voicereward synth`` and ``voicereward transcribe`` commands."""

import csv
import json

from click.testing import CliRunner

from voicereward.cli import main

DATASET_HEADER = "id,text,label,source,source_score,rule\n"


def _small_dataset(tmp_path):
    path = tmp_path / "phrases.csv"
    path.write_text(
        DATASET_HEADER + "pos-01,Too high,-1,test,,x\nneg-01,Try again,-1,test,,x\n",
        encoding="utf-8",
    )
    return path


def test_synth_writes_a_manifest_and_is_reproducible(tmp_path):
    dataset = _small_dataset(tmp_path)
    args = ["--voices", "en-us,en-gb", "--snr", "clean,10", "--dataset", str(dataset)]
    runner = CliRunner()
    first = runner.invoke(main, ["synth", "--out", str(tmp_path / "a"), *args])
    second = runner.invoke(main, ["synth", "--out", str(tmp_path / "b"), *args])
    assert first.exit_code == 0 and second.exit_code == 0, first.output
    with open(tmp_path / "a" / "manifest.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 * 2 * 2
    for row in rows:
        assert (tmp_path / "a" / row["path"]).read_bytes() == (
            tmp_path / "b" / row["path"]
        ).read_bytes()


def test_synth_rejects_a_bad_snr(tmp_path):
    result = CliRunner().invoke(main, ["synth", "--out", str(tmp_path), "--snr", "loud"])
    assert result.exit_code == 2
    assert "--snr" in result.output


def test_transcribe_prints_json_per_file(tmp_path):
    dataset = _small_dataset(tmp_path)
    runner = CliRunner()
    runner.invoke(
        main,
        ["synth", "--out", str(tmp_path / "s"), "--voices", "en-us", "--dataset", str(dataset)],
    )
    vocabulary = tmp_path / "vocabulary.txt"
    vocabulary.write_text("Too high\nTry again\nWell done\n", encoding="utf-8")
    clip = tmp_path / "s" / "clean" / "en-us" / "0000.wav"
    result = runner.invoke(
        main,
        [
            "transcribe",
            str(clip),
            "--engine",
            "pocketsphinx",
            "--vocabulary",
            str(vocabulary),
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    record = json.loads(result.output.strip())
    assert record["text"] == "too high"
    assert record["engine"] == "pocketsphinx:grammar"


def test_transcribe_reports_bad_audio_without_a_traceback(tmp_path):
    bogus = tmp_path / "bogus.wav"
    bogus.write_text("not audio")
    result = CliRunner().invoke(main, ["transcribe", str(bogus), "--engine", "pocketsphinx"])
    assert result.exit_code == 1  # not usable audio (2 is for a missing file)
    assert "not a readable audio file" in result.output
    assert "Traceback" not in result.output
