"""Every command and sub-command of ``voicereward`` is registered and its ``--help`` renders.

The commands live in one module per group (voicereward/cli/); a group left out of ``main``, a
sub-command lost on the way or an option decorator that breaks the help fails here.
"""

from __future__ import annotations

import subprocess
import sys

import click
import pytest
from click.testing import CliRunner

from voicereward.cli import main

COMMANDS = {
    "",
    "calibrate",
    "dataset",
    "dataset build",
    "dataset show",
    "eval",
    "experiment",
    "experiment feedback-errors",
    "experiment sweep",
    "experiment teach",
    "images",
    "live",
    "record",
    "reward",
    "sentiment",
    "sentiment llm-prompts",
    "sentiment score",
    "sentiment train",
    "session",
    "session export",
    "synth",
    "train",
    "transcribe",
}
"""Every command path (``""`` is ``voicereward`` itself)."""


def command_paths(command: click.Command, path: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """``path`` and, for a group, every command below it, as argument lists."""
    paths = [path]
    if isinstance(command, click.Group):
        for name, sub in command.commands.items():
            paths += command_paths(sub, (*path, name))
    return paths


def test_every_command_is_registered():
    assert {" ".join(path) for path in command_paths(main)} == COMMANDS


@pytest.mark.parametrize("path", command_paths(main), ids=lambda p: " ".join(p) or "voicereward")
def test_the_help_of_every_command_renders(path):
    result = CliRunner().invoke(main, [*path, "--help"], terminal_width=100)
    assert result.exit_code == 0, result.output
    assert result.exception is None
    assert result.output.startswith(f"Usage: main {' '.join(path)}".rstrip())
    if path:  # the parent lists it with its one-line summary
        parent = CliRunner().invoke(main, [*path[:-1], "--help"], terminal_width=100).output
        assert f"  {path[-1]} " in parent


def test_the_cli_starts_without_torch():
    # --help must stay instant: the commands import torch and the models when they run
    code = "import sys, voicereward.cli; print('torch' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_the_root_group_takes_quiet_and_verbose():
    text = CliRunner().invoke(main, ["--help"], terminal_width=100).output
    assert "-q, --quiet" in text and "-v, --verbose" in text


def test_every_multi_value_option_says_how_to_give_several():
    for path in command_paths(main):
        command = main
        for name in path:
            command = command.commands[name]
        for param in command.params:
            if getattr(param, "multiple", False):
                assert "comma-separated or repeated" in param.help.lower(), (path, param.opts)
