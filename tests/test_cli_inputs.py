"""Bad command-line input gives a one-line error and a non-zero exit, before anything is
written: seeds, manifests, and the input files of ``reward`` / ``transcribe``."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from voicereward.cli import main
from voicereward.speech.audio import SAMPLE_RATE, save_audio

BAD_SEEDS = ["-1", str(2**32), str(2**70), "1.5", "zero"]


def _error_lines(output: str) -> list[str]:
    return [line for line in output.splitlines() if line.startswith(("Error", "error"))]


@pytest.mark.parametrize("seed", BAD_SEEDS)
@pytest.mark.parametrize(
    "command",
    [
        ["train", "--episodes", "1"],
        ["live", "--session", "{folder}/session"],
        ["synth", "--out", "{folder}/synth"],
        ["images", "--out", "{folder}/images", "--per-class", "1"],
        ["sentiment", "train", "--out", "{folder}/head"],
    ],
    ids=lambda c: c[0] if isinstance(c, list) else c,
)
def test_bad_seeds_are_refused_before_anything_is_written(tmp_path, monkeypatch, command, seed):
    monkeypatch.chdir(tmp_path)  # train writes runs/... in the working directory

    def serve(*_args, **_kwargs):  # were the seed taken, `live` would fail here, not serve
        raise AssertionError("the live command got as far as serving")

    monkeypatch.setattr("voicereward.live.server.serve", serve)
    args = [a.format(folder=tmp_path) for a in command]
    result = CliRunner().invoke(main, [*args, "--seed", seed])
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    [error] = _error_lines(result.output)
    assert "'--seed'" in error and "seed" in error.split("'--seed'")[1], error
    assert list(tmp_path.iterdir()) == []


def test_the_largest_seed_is_accepted(tmp_path):
    out = tmp_path / "images"
    result = CliRunner().invoke(
        main, ["images", "--out", str(out), "--per-class", "1", "--seed", str(2**32 - 1)]
    )
    assert result.exit_code == 0, result.output
    assert any(out.iterdir())


@pytest.mark.parametrize(
    "content, expected",
    [
        ("path,text,label,voice,condition\na.wav,Très bien,1,x,clean\n".encode("latin-1"), "UTF-8"),
        ("path,text,label,voice,condition\n".encode("utf-16"), "UTF-8"),
        (b'path,text,label,voice,condition\na.wav,"' + b"x" * 200_000 + b'",1,x,clean\n', "CSV"),
    ],
    ids=["latin-1", "utf-16", "huge-field"],
)
def test_an_unreadable_manifest_is_a_one_line_error(tmp_path, content, expected):
    manifest = tmp_path / "manifest.csv"
    manifest.write_bytes(content)
    result = CliRunner().invoke(
        main, ["eval", "--manifest", str(manifest), "--asr", "pocketsphinx"]
    )
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    [error] = _error_lines(result.output)
    assert str(manifest) in error and expected in error


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """One file of each kind: silence (valid audio), empty, text named .wav, a folder."""
    folder = tmp_path_factory.mktemp("inputs")
    save_audio(folder / "silence.wav", [0.0] * SAMPLE_RATE)
    (folder / "empty.wav").write_bytes(b"")
    (folder / "notes.wav").write_text("not audio", encoding="utf-8")
    (folder / "folder.wav").mkdir()
    return folder


@pytest.mark.parametrize(
    "command", [["reward", "--asr", "pocketsphinx"], ["transcribe", "--engine", "pocketsphinx"]]
)
def test_missing_and_non_file_inputs_exit_2_after_printing_the_others(inputs, command):
    good = str(inputs / "silence.wav")
    missing, folder = str(inputs / "missing.wav"), str(inputs / "folder.wav")
    result = CliRunner().invoke(main, [*command, missing, good, folder])
    assert result.exit_code == 2, result.output
    assert f"error: {missing}: not found" in result.output
    assert f"error: {folder}: is not a file" in result.output
    assert any(line.startswith(f"{good}\t") for line in result.output.splitlines())


@pytest.mark.parametrize(
    "command", [["reward", "--asr", "pocketsphinx"], ["transcribe", "--engine", "pocketsphinx"]]
)
def test_inputs_that_are_not_audio_exit_1_and_good_ones_exit_0(inputs, command):
    good = str(inputs / "silence.wav")
    bad = [str(inputs / "empty.wav"), str(inputs / "notes.wav")]
    result = CliRunner().invoke(main, [*command, *bad, good])
    assert result.exit_code == 1, result.output
    for path in bad:
        assert path in result.output
    assert any(line.startswith(f"{good}\t") for line in result.output.splitlines())
    assert CliRunner().invoke(main, [*command, good]).exit_code == 0


@pytest.mark.parametrize("command", ["reward", "transcribe"])
def test_the_exit_codes_are_in_the_help(command):
    text = CliRunner().invoke(main, [command, "--help"]).output
    assert "Exit status: 0 when every FILE was read" in " ".join(text.split())


def test_python_dash_m_runs_the_cli():
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-m", "voicereward.cli", "--help"], capture_output=True, text=True
    )
    assert done.returncode == 0 and "Usage:" in done.stdout and "calibrate" in done.stdout
