"""Quiet by default: no third-party progress bar in a ``--json`` run or when stderr is not a
terminal; ``-q`` prints results and errors only, ``-v`` logs more; a command leaves logging
and the progress-bar switches as it found them."""

from __future__ import annotations

import json
import logging
import os
import socket
import subprocess
import sys

import click
import pytest
from click.testing import CliRunner

from voicereward.cli import main, quiet

OFFLINE = {**os.environ, "HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1"}
OFFLINE.pop("HF_HUB_DISABLE_PROGRESS_BARS", None)


def _run(code: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *code], capture_output=True, text=True, env=OFFLINE, timeout=300
    )


def test_a_json_run_that_loads_the_sentiment_model_prints_no_loading_bar():
    # transformers draws "Loading weights" when the model loads (here, stderr a pipe) ...
    load = "from voicereward.language import load_sentiment; load_sentiment(None)"
    control = _run(["-c", load])
    assert control.returncode == 0, control.stderr
    if "Loading weights" not in control.stderr:  # pragma: no cover - a later transformers
        pytest.skip("transformers draws no loading bar: nothing to hide")
    # ... and the command hides it: stdout is the JSON alone, stderr empty
    done = _run(["-m", "voicereward.cli", "sentiment", "score", "--json", "well done"])
    assert done.returncode == 0, done.stderr
    assert "Loading weights" not in done.stdout + done.stderr
    assert done.stderr == ""
    record = json.loads(done.stdout)
    assert record["text"] == "well done" and record["score"] > 0


def test_quiet_and_verbose_together_are_refused():
    result = CliRunner().invoke(main, ["-q", "-v", "dataset", "show"])
    assert result.exit_code == 2 and "-q or -v, not both" in result.output


@pytest.fixture
def free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize("flags, shown", [([], True), (["-q"], False)])
def test_quiet_hides_the_status_lines(tmp_path, monkeypatch, free_port, flags, shown):
    def stop(*_args, **_kwargs):
        raise click.ClickException("stopped before the models")

    monkeypatch.setattr("voicereward.reward.pipeline.VoiceFeedback", stop)
    args = ["live", "--port", str(free_port), "--session", str(tmp_path / "s")]
    result = CliRunner().invoke(main, [*flags, *args])
    assert result.exit_code == 1 and "stopped before the models" in result.output
    assert ("loading the speech and sentiment models" in result.output) == shown


def test_our_progress_bars_show_on_a_terminal_unless_quiet(monkeypatch):
    monkeypatch.setattr(quiet, "stderr_is_terminal", lambda: True)
    for verbosity, shown in ((quiet.DEFAULT, True), (quiet.VERBOSE, True), (quiet.QUIET, False)):
        with click.Context(main) as ctx:
            quiet.configure(ctx, verbosity)
            assert quiet.progress() == shown
    monkeypatch.setattr(quiet, "stderr_is_terminal", lambda: False)
    with click.Context(main) as ctx:
        quiet.configure(ctx, quiet.DEFAULT)
        assert not quiet.progress()


def _switches() -> tuple:
    from huggingface_hub import utils as hub

    root = logging.getLogger()
    return (
        root.level,
        list(root.handlers),
        logging.getLogger("transformers").level,
        hub.are_progress_bars_disabled(),
        os.environ.get("HF_HUB_DISABLE_PROGRESS_BARS"),
        os.environ.get("TRANSFORMERS_VERBOSITY"),
    )


@pytest.mark.parametrize("verbosity", [quiet.QUIET, quiet.DEFAULT, quiet.VERBOSE, quiet.DEBUG])
def test_a_command_leaves_logging_and_the_bars_as_it_found_them(verbosity):
    from huggingface_hub import utils as hub

    before = _switches()
    levels = {quiet.QUIET: logging.ERROR, quiet.VERBOSE: logging.INFO, quiet.DEBUG: logging.DEBUG}
    with click.Context(main) as ctx:
        quiet.configure(ctx, verbosity)
        quiet.json_run(ctx)
        assert hub.are_progress_bars_disabled()
        assert logging.getLogger().level == levels.get(verbosity, before[0])
        if verbosity >= quiet.VERBOSE:
            assert len(logging.getLogger().handlers) == len(before[1]) + 1
        if verbosity == quiet.QUIET:
            assert logging.getLogger("transformers").level == logging.ERROR
    assert _switches() == before


def test_quiet_keeps_the_results():
    result = CliRunner().invoke(main, ["-q", "dataset", "show", "--json"])
    assert result.exit_code == 0
    assert len(json.loads(result.output)) == 100
