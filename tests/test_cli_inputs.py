"""Bad command-line input gives a one-line error and a non-zero exit, before anything is
written and before any model loads: seeds, manifests, ports, voices, and the input files of
``reward`` / ``transcribe``."""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from click.testing import CliRunner

from voicereward.cli import main
from voicereward.speech.audio import SAMPLE_RATE, save_audio

BAD_SEEDS = ["-1", str(2**32), str(2**70), "1.5", "zero"]


@contextmanager
def busy_port() -> Iterator[int]:
    """A loopback port that another socket listens on, for as long as the block runs."""
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        yield busy.getsockname()[1]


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


# --- before any model loads ----------------------------------------------------------------


@pytest.fixture
def no_models(monkeypatch):
    """Every model loader (and the live server) fails the test if a command gets that far."""

    def refuse(*_args, **_kwargs):
        raise AssertionError("a model was loaded")

    for loader in (
        "voicereward.reward.pipeline.VoiceFeedback",
        "voicereward.speech.asr.load_engine",
        "voicereward.language.load_sentiment",
        "voicereward.live.server.serve",
    ):
        monkeypatch.setattr(loader, refuse)


def _exited(result, code: int) -> None:
    assert result.exit_code == code, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output


def _one_line_error(result) -> str:
    _exited(result, 2)
    assert "Traceback" not in result.output
    [error] = _error_lines(result.output)
    return error


@pytest.mark.parametrize("port", ["99999", "0", "-1", "65536"])
def test_live_refuses_a_port_out_of_range_before_loading(tmp_path, no_models, port):
    session = tmp_path / "session"
    result = CliRunner().invoke(main, ["live", "--port", port, "--session", str(session)])
    error = _one_line_error(result)
    assert "'--port'" in error and "1<=x<=65535" in error
    assert list(tmp_path.iterdir()) == []


def test_live_refuses_a_port_in_use_in_one_line_leaving_no_session(tmp_path, no_models):
    session = tmp_path / "session"
    with busy_port() as port:
        result = CliRunner().invoke(main, ["live", "--port", str(port), "--session", str(session)])
    _exited(result, 2)
    assert result.output == (
        f"error: cannot serve on 127.0.0.1 port {port}: the port is in use (another server?); "
        "give another --port\n"
    )
    assert list(tmp_path.iterdir()) == []


def test_eval_refuses_an_unreadable_clip_before_loading(tmp_path, no_models):
    (tmp_path / "bad.wav").write_bytes(b"not audio at all")
    manifest = tmp_path / "manifest.csv"
    manifest.write_text("path,text,label,voice,condition\nbad.wav,well done,1,me,mic\n")
    result = CliRunner().invoke(main, ["eval", "--manifest", str(manifest)])
    error = _one_line_error(result)
    assert "1 of 1 clips are not usable audio" in error and "bad.wav" in error


def test_eval_skip_bad_evaluates_the_rest_and_lists_the_skipped(tmp_path, monkeypatch):
    import numpy as np
    import soundfile as sf

    from voicereward.reward import evaluation

    sf.write(tmp_path / "good.wav", np.zeros(1600, dtype=np.float32), 16000)
    (tmp_path / "bad.wav").write_bytes(b"not audio at all")
    manifest = tmp_path / "manifest.csv"
    manifest.write_text(
        "path,text,label,voice,condition\n"
        "good.wav,well done,1,me,mic\nbad.wav,try again,-1,me,mic\n"
    )
    seen = []
    monkeypatch.setattr("voicereward.reward.pipeline.VoiceFeedback", lambda *a, **k: None)
    monkeypatch.setattr(
        evaluation, "evaluate", lambda _f, clips, **_k: seen.extend(clips) or {"mistakes": []}
    )
    result = CliRunner().invoke(main, ["eval", "--manifest", str(manifest), "--skip-bad", "--json"])
    assert result.exit_code == 0, result.output
    assert [clip.path.name for clip in seen] == ["good.wav"]
    figures = json.loads(result.stdout[result.stdout.index("{") :])
    assert [Path(s["path"]).name for s in figures["skipped_unreadable"]] == ["bad.wav"]


def test_record_refuses_a_port_in_use_before_writing_anything(tmp_path):
    out = tmp_path / "clips"
    with busy_port() as port:
        result = CliRunner().invoke(main, ["record", "--port", str(port), "--out", str(out)])
    _exited(result, 2)
    assert result.output.startswith(f"error: cannot serve on 127.0.0.1 port {port}: the port")
    assert list(tmp_path.iterdir()) == []


def test_live_refuses_an_address_not_of_this_machine(tmp_path, no_models):
    result = CliRunner().invoke(
        main, ["live", "--host", "nonexistent.invalid", "--session", str(tmp_path / "s")]
    )
    assert "cannot serve on nonexistent.invalid" in _one_line_error(result)
    assert list(tmp_path.iterdir()) == []


def test_live_checks_the_port_first_and_makes_no_folder_before_the_models(tmp_path, no_models):
    # a free port passes the check and the command goes on to load the models (refused here):
    # the port was checked before them, and a new session's folder is not made before them
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    session = tmp_path / "session"
    result = CliRunner().invoke(main, ["live", "--port", str(port), "--session", str(session)])
    assert isinstance(result.exception, AssertionError), result.output
    assert str(result.exception) == "a model was loaded"
    assert not session.exists()


@pytest.mark.parametrize(
    "voices, wrong",
    [("en-us,en-uss", "'en-uss'"), ("hibari:hart", "'hibari:hart'"), ("xx-yy", "'xx-yy'")],
)
def test_eval_refuses_an_unknown_voice_before_loading(no_models, voices, wrong):
    result = CliRunner().invoke(main, ["eval", "--voices", voices])
    assert wrong in _one_line_error(result)


@pytest.mark.parametrize(
    "voices, wrong",
    [(["en-us,en-uss"], "'en-uss'"), (["en-us", "en-uss"], "'en-uss'"), (["hibari:hart"], "'hi")],
)
def test_synth_refuses_an_unknown_voice_before_writing(tmp_path, no_models, voices, wrong):
    out = tmp_path / "set"
    args = [item for voice in voices for item in ("--voices", voice)]
    result = CliRunner().invoke(main, ["synth", "--out", str(out), *args])
    assert wrong in _one_line_error(result)
    assert not out.exists()


@pytest.mark.parametrize("snr", ["loud", "nan", "inf", "clean,x"])
@pytest.mark.parametrize("command", [["eval"], ["synth", "--out", "{folder}/set"]])
def test_a_bad_snr_is_refused_while_parsing(tmp_path, no_models, command, snr):
    args = [a.format(folder=tmp_path) for a in command]
    result = CliRunner().invoke(main, [*args, "--snr", snr])
    assert "'--snr'" in _one_line_error(result)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "command", [["reward", "--asr", "pocketsphinx"], ["transcribe", "--engine", "pocketsphinx"]]
)
def test_no_model_loads_when_no_input_file_is_there(tmp_path, no_models, command):
    missing, folder = str(tmp_path / "missing.wav"), str(tmp_path)
    result = CliRunner().invoke(main, [*command, missing, folder])
    _exited(result, 2)
    assert _error_lines(result.output) == [
        f"error: {missing}: not found",
        f"error: {folder}: is not a file",
    ]
