"""The CLI's one error boundary (issue 33): bad options and unusable output folders stop a
command while its options are parsed, before a model loads, as one ``error:`` line and exit
2; NaN and infinities are refused by every float option; counts are bounded; a full disk or
a failing database is one line and exit 1, keeping what was complete; ``--json`` is JSON."""

from __future__ import annotations

import errno
import io
import json
import math
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from voicereward.cli import main, values
from voicereward.cli import options as opt
from voicereward.files import StorageError, write_atomic


def run(args, **kwargs):
    return CliRunner().invoke(main, [str(arg) for arg in args], **kwargs)


def assert_one_line_error(result, exit_code: int = 2, *words: str) -> str:
    """The command failed with ``exit_code``, one ``error:`` line on stderr, no traceback."""
    assert result.exit_code == exit_code, result.output
    assert isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def blocked(tmp_path) -> Path:
    """A path below a regular file: no folder can be made there."""
    (tmp_path / "a-file").write_text("")
    return tmp_path / "a-file" / "out"


@pytest.fixture
def no_model(monkeypatch):
    """Fail the test if a command gets as far as loading a model or training."""

    def refuse(*_args, **_kwargs):
        raise AssertionError("the command went on to load a model or train")

    import voicereward.reward.pipeline as pipeline
    import voicereward.rl.dqn as dqn
    import voicereward.rl.images as images
    import voicereward.speech.tts as tts

    monkeypatch.setattr(pipeline, "VoiceFeedback", refuse)
    monkeypatch.setattr(dqn, "train", refuse)
    monkeypatch.setattr(images, "render_bank", refuse)
    monkeypatch.setattr(tts, "write_synthesized_set", refuse)


# --- refused while parsing, before anything loads ------------------------------------------


UNWRITABLE_OUT = [
    ["train", "--episodes", "1", "--out"],
    ["synth", "--out"],
    ["experiment", "--runs", "1", "--episodes", "1", "--out"],
    ["experiment", "sweep", "--out"],
    ["experiment", "feedback-errors", "--out"],
    ["images", "--out"],
    ["live", "--session"],
    ["record", "--out"],
    ["eval", "--plots"],
]


@pytest.mark.parametrize("args", UNWRITABLE_OUT, ids=" ".join)
def test_an_output_folder_that_cannot_be_made_is_refused_up_front(args, blocked, no_model):
    line = assert_one_line_error(run([*args, blocked]), 2, "is not a folder")
    assert "a-file" in line
    assert not blocked.exists()


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc")
@pytest.mark.parametrize("args", UNWRITABLE_OUT[:3] + [["live", "--session"]], ids=" ".join)
def test_proc_nope_is_refused_up_front(args, no_model):
    assert_one_line_error(run([*args, "/proc/nope"]), 2, "/proc")


def test_the_experiment_groups_default_folder_is_not_checked_for_a_sub_command(
    blocked, monkeypatch, no_model
):
    probed = []
    real = opt.output_folder_problem

    def probe(path):
        probed.append(str(path))
        return real(path)

    monkeypatch.setattr(opt, "output_folder_problem", probe)
    monkeypatch.setattr(values, "output_folder_problem", probe)  # OutputFolder's own call
    line = assert_one_line_error(run(["experiment", "sweep", "--out", blocked]), 2)
    assert "a-file" in line and "experiment" not in probed
    assert_one_line_error(run(["experiment", "--runs", "1", "--out", blocked]), 2, "'--out'")


def test_dataset_build_refuses_an_output_file_it_cannot_write(blocked):
    assert_one_line_error(run(["dataset", "build", "--out", blocked / "x.csv"]), 2, "--out")


def test_train_refuses_its_default_output_folder_before_training(tmp_path, monkeypatch, no_model):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs").write_text("a file where the folder goes")
    assert_one_line_error(run(["train", "--episodes", "1"]), 2, "runs")


@pytest.mark.parametrize(
    "args",
    [
        ["live", "--port", "70000"],
        ["live", "--port", "-1"],
        ["live", "--wait-seconds", "inf"],
        ["live", "--wait-seconds", "nan"],
        ["live", "--wait-seconds", "1e309"],
        ["images", "--nuisance", "nan", "--out", "never-made"],
        ["train", "--nuisance", "nan"],
        ["train", "--nuisance", "-inf"],
        ["experiment", "--threshold", "nan"],
        ["experiment", "--flip-fraction", "nan"],
        ["experiment", "--snr", "inf"],
        ["experiment", "sweep", "--levels", "0,nan"],
        ["experiment", "--runs", "1000000000"],
        ["experiment", "--episodes", "10000000000"],
        ["experiment", "--train-images", "1000000000"],
        ["images", "--per-class", "1000000000", "--out", "never-made"],
        ["synth", "--pitch", "101", "--out", "never-made"],
        ["reward", "--scale", "nan", "x.wav"],
        ["reward", "--scale", "1e309", "x.wav"],
        ["reward", "--snap-vocabulary", "nan", "x.wav"],
        ["record", "--max-seconds", "nan", "--out", "never-made"],
        ["train", "--no-such-option"],
        ["no-such-command"],
    ],
    ids=" ".join,
)
def test_bad_values_are_one_line_and_exit_2_before_anything_loads(
    args, tmp_path, monkeypatch, no_model
):
    monkeypatch.chdir(tmp_path)
    assert_one_line_error(run(args), 2)
    assert not (tmp_path / "never-made").exists()
    assert not (tmp_path / "live-session").exists()


def test_a_usage_error_names_the_option_and_the_help():
    line = assert_one_line_error(run(["live", "--port", "70000"]), 2, "'--port'")
    assert "voicereward live --help" in line or "live --help" in line


# --- float and count types ----------------------------------------------------------------


@pytest.mark.parametrize("text", ["nan", "NaN", "inf", "-inf", "1e309", "-1e400", "infinity"])
def test_every_float_type_refuses_what_is_not_a_finite_number(text):
    import click

    for kind in (opt.FINITE_FLOAT, opt.finite_float(0.0, 1.0), opt.finite_float(low=0.0)):
        with pytest.raises(click.BadParameter, match="not a finite number"):
            kind.convert(text, None, None)


def test_no_float_option_of_any_command_is_a_plain_click_float():
    import click

    def commands(command):
        yield command
        for sub in getattr(command, "commands", {}).values():
            yield from commands(sub)

    loose = [
        f"{command.name} {param.name}"
        for command in commands(main)
        for param in command.params
        if isinstance(param.type, (click.types.FloatParamType, click.FloatRange))
        and not isinstance(param.type, (opt.FiniteFloat, opt.FiniteFloatRange))
    ]
    assert loose == []


# --- JSON -----------------------------------------------------------------------------------


def test_echo_json_never_prints_nan(capsys):
    opt.echo_json({"reward": math.nan, "x": [math.inf, np.float32("nan"), 1.5], "ok": None})
    printed = capsys.readouterr().out
    assert json.loads(printed) == {"reward": None, "x": [None, None, 1.5], "ok": None}
    assert "NaN" not in printed and "Infinity" not in printed


# --- the environment: exit 1, one line ------------------------------------------------------


@pytest.mark.parametrize(
    "error",
    [
        OSError(errno.ENOSPC, "No space left on device", "out/file.wav"),
        PermissionError(errno.EACCES, "Permission denied", "/root/x"),
        sqlite3.OperationalError("database or disk is full"),
        sf.LibsndfileError(0, "Error writing"),
        StorageError("cannot store a run in the run store x: database or disk is full"),
        MemoryError(),
    ],
    ids=lambda error: type(error).__name__,
)
def test_environment_errors_are_one_line_and_exit_1(error):
    import click

    @click.command()
    @opt.friendly_errors
    def failing():
        raise error

    result = CliRunner().invoke(failing, [])
    assert_one_line_error(result, 1)
    if getattr(error, "errno", None) == errno.ENOSPC:
        assert "disk is full" in result.stderr


class FullDisk:
    """A disk of ``capacity`` bytes under :func:`voicereward.files.write_atomic`: a write
    past it fails with ``ENOSPC``, as a full disk does (the bytes before it are written)."""

    def __init__(self, monkeypatch, capacity: int):
        import voicereward.files as files

        self.capacity, self.used = capacity, 0
        real_os = files.os
        disk = self

        class Handle(io.FileIO):
            def write(self, data):
                room = disk.capacity - disk.used
                if len(data) > room:
                    super().write(bytes(data[: max(room, 0)]))
                    disk.used = disk.capacity
                    raise OSError(errno.ENOSPC, "No space left on device")
                disk.used += len(data)
                return super().write(data)

        class OS:
            def __getattr__(self, name):
                return getattr(real_os, name)

            @staticmethod
            def fdopen(handle, mode="rb", *args, **kwargs):
                return Handle(handle, mode.replace("b", "") or "r")

        monkeypatch.setattr(files, "os", OS())


def no_temporaries(folder: Path) -> list[Path]:
    return [path for path in folder.rglob(".*") if path.is_file()]


def test_write_atomic_on_a_full_disk_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "data.csv"
    target.write_text("old")
    FullDisk(monkeypatch, capacity=2)
    with pytest.raises(OSError) as caught:
        write_atomic(target, "new contents")
    assert caught.value.errno == errno.ENOSPC
    assert target.read_text() == "old" and no_temporaries(tmp_path) == []


def test_dataset_build_on_a_full_disk_is_one_line_and_keeps_the_old_csv(tmp_path, monkeypatch):
    out = tmp_path / "phrases.csv"
    out.write_text("the old dataset\n")
    FullDisk(monkeypatch, capacity=100)
    line = assert_one_line_error(run(["dataset", "build", "--out", out]), 1, "No space left")
    assert "disk is full" in line
    assert out.read_text() == "the old dataset\n" and no_temporaries(tmp_path) == []


def test_synth_on_a_full_disk_keeps_the_clips_written_whole(tmp_path, monkeypatch):
    import voicereward.speech.tts as tts

    def tone(text, voice, rate, pitch):
        return (0.3 * np.sin(np.arange(8000) * 0.1)).astype(np.float32)

    monkeypatch.setattr(tts, "synthesize", tone)
    monkeypatch.setattr(tts, "check_voices", lambda voices: None)
    phrases = tmp_path / "phrases.csv"
    phrases.write_text("text,label\ngood job,1\nbad move,-1\nwell done,1\n")
    FullDisk(monkeypatch, capacity=2 * 16_044 + 1000)  # two 0.5 s clips fit, not three
    out = tmp_path / "out"
    args = ["synth", "--out", out, "--voices", "en-us", "--dataset", phrases]
    assert_one_line_error(run(args), 1, "No space left")
    clips = sorted(out.rglob("*.wav"))
    assert len(clips) == 2 and no_temporaries(out) == []
    for clip in clips:
        assert sf.info(str(clip)).frames == 8000  # whole, not torn


def test_train_on_a_full_disk_is_one_line_and_leaves_no_torn_checkpoint(tmp_path, monkeypatch):
    FullDisk(monkeypatch, capacity=1000)
    out = tmp_path / "run"
    args = ["train", "--episodes", "2", "--train-images", "1", "--test-images", "1", "--out", out]
    assert_one_line_error(run(args), 1, "No space left")
    assert not (out / "q_network.safetensors").exists() and no_temporaries(out) == []


def test_a_safetensors_failure_is_a_storage_error(tmp_path, monkeypatch):
    pytest.importorskip("safetensors")
    import safetensors
    import safetensors.torch

    from voicereward.rl.dqn import NetworkConfig, QNetwork, save_checkpoint

    def fail(*_args, **_kwargs):
        raise safetensors.SafetensorError("Error while serializing: IoError(No space left)")

    monkeypatch.setattr(safetensors.torch, "save", fail)
    with pytest.raises(StorageError, match="checkpoint"):
        save_checkpoint(QNetwork(NetworkConfig()), tmp_path / "q.safetensors")
    assert not (tmp_path / "q.safetensors").exists()


def small_store_pages(monkeypatch, pages: int | None):
    """Open every ResultStore with SQLite's page limit: a database that fills, like a disk."""
    from voicereward.experiments.store import ResultStore

    original = ResultStore.__init__

    def limited(self, path):
        original(self, path)
        if pages is not None:
            count = self._connection.execute("PRAGMA page_count").fetchone()[0]
            self._connection.execute(f"PRAGMA max_page_count = {count + pages}")

    monkeypatch.setattr(ResultStore, "__init__", limited)


def test_a_full_run_store_is_a_storage_error_and_keeps_the_stored_runs(tmp_path, monkeypatch):
    from voicereward.experiments.store import ResultStore, RunRecord

    def record(key: str) -> RunRecord:
        losses = np.random.default_rng(0).random(20_000).astype(np.float32)  # 80 kB
        return RunRecord(key, "sgd", "none", "none", 0, 1, True, {}, losses, "code")

    small_store_pages(monkeypatch, 40)  # 160 kB: one record and a bit
    with ResultStore(tmp_path / "runs.sqlite") as store:
        assert store.add(record("first"))
        with pytest.raises(StorageError, match="full"):
            for index in range(10):
                store.add(record(f"more-{index}"))
    monkeypatch.undo()
    with ResultStore(tmp_path / "runs.sqlite") as store:
        assert "first" in store.keys()
        assert store.add(record("after-space-returns"))


def test_experiment_on_a_full_store_stops_with_one_line_and_resumes(tmp_path, monkeypatch):
    out = tmp_path / "exp"
    args = ["experiment", "--runs", "2", "--episodes", "3", "--optimizers", "sgd"]
    args += ["--feedback", "none", "--trainer", "oracle", "--train-images", "1"]
    args += ["--test-images", "1", "--workers", "1", "--batch-size", "1", "--out", out]
    small_store_pages(monkeypatch, 0)  # no room for a single run
    assert_one_line_error(run(args), 1, "run store")
    monkeypatch.undo()
    again = run(args)
    assert again.exit_code == 0, again.output
    assert (out / "report.md").exists()


# --- fuzzing the option parsing -------------------------------------------------------------

# Each case: a command, its numeric options, and a last option that always fails to parse
# (an output folder below a file): options are converted in the order given, so a valid
# fuzzed value still stops the command at that last one, before anything loads.
FUZZ_CASES = [
    (["reward"], ["--scale", "--snap-vocabulary"], None),
    (["live"], ["--wait-seconds", "--port", "--episodes", "--feedback-budget"], "--session"),
    (["train"], ["--nuisance", "--episodes", "--train-images", "--eval-every"], "--out"),
    (["images"], ["--nuisance", "--per-class", "--sheet-columns"], "--out"),
    (["experiment"], ["--runs", "--episodes", "--threshold", "--snr", "--flip-fraction"], "--out"),
    (["experiment", "sweep"], ["--runs", "--episodes", "--threshold"], "--out"),
    (["synth"], ["--rate", "--pitch", "--seed"], "--out"),
    (["record"], ["--max-seconds", "--port"], "--out"),
]

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**12), 10**12).map(str),
    st.sampled_from(["nan", "-nan", "inf", "+inf", "1e309", "1_000", "0x10", " 3 ", "", "1e3"]),
    st.text(max_size=12),
)


@settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(case=st.sampled_from(FUZZ_CASES), data=st.data())
def test_fuzzed_numeric_options_are_parsed_or_refused_in_one_line(case, data, blocked, no_model):
    command, options, stopper = case
    option = data.draw(st.sampled_from(options))
    value = data.draw(numbers)
    args = [*command, f"{option}={value}"]
    args += [stopper, str(blocked)] if stopper else []  # reward: FILES missing stops it
    result = run(args)
    assert result.exit_code in (0, 2), result.output
    assert isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    refused_here = f"'{option}'" in lines[0]
    try:
        number = float(value)
    except ValueError:
        number = None
    if number is None or not math.isfinite(number):
        assert refused_here, (args, lines[0])  # not a finite number: always refused
    if not refused_here:
        assert ("'" + (stopper or "FILES") + "'") in lines[0] or "FILES" in lines[0], lines[0]


def test_the_fuzz_stopper_is_what_stops_a_valid_invocation(blocked, no_model):
    for command, options, stopper in FUZZ_CASES:
        args = [*command, f"{options[0]}=1"] + ([stopper, str(blocked)] if stopper else [])
        line = assert_one_line_error(run(args), 2)
        assert f"'{options[0]}'" not in line, line


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
