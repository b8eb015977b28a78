"""The ``voicereward`` command line: the click group and the commands it holds.

Each command lives in the module of its concern (dataset, speech, sentiment, evaluate, rl,
live, experiment) and is a thin wrapper: it parses options, calls the library, prints. The
options several commands share are in :mod:`voicereward.cli.options`. Heavy imports (torch,
faster-whisper, transformers) happen inside the commands so that ``--help`` is instant.
Every error is one line on stderr, without a traceback: a wrong option (click's usage errors,
:class:`OneLineErrors`) or a library error that carries a user-facing message
(:class:`voicereward.errors.UserError`) exits with status 2; what the environment causes (a
full disk, an unwritable folder; :func:`voicereward.cli.options.friendly_errors`) with 1.
``-q``/``-v`` set how much is printed besides the results (:mod:`voicereward.cli.quiet`).
"""

from __future__ import annotations

import contextlib

import click

from voicereward.cli import quiet as _quiet
from voicereward.cli.dataset import dataset
from voicereward.cli.evaluate import calibrate_command, eval_command
from voicereward.cli.experiment import experiment_command
from voicereward.cli.live import live_command
from voicereward.cli.recordings import record_command, session_group
from voicereward.cli.rl import images_command, train_command
from voicereward.cli.sentiment import sentiment
from voicereward.cli.speech import reward_command, synth_command, transcribe_command


class _OneLineUsageError(click.ClickException):
    """A usage error (a bad option, a missing argument) as one ``error: ...`` line."""

    def __init__(self, error: click.ClickException):
        super().__init__(" ".join(error.format_message().split()))
        self.exit_code = error.exit_code
        context = getattr(error, "ctx", None)
        self.hint = f" (see '{context.command_path} --help')" if context is not None else ""

    def show(self, file=None) -> None:
        click.echo(f"error: {self.message}{self.hint}", err=True)


@contextlib.contextmanager
def _one_line_usage_errors():
    try:
        yield
    except (click.exceptions.NoArgsIsHelpError, _OneLineUsageError):
        raise
    except click.ClickException as error:
        raise _OneLineUsageError(error) from error


class OneLineErrors(click.Group):
    """The root group: click's usage errors, raised while any command's options are parsed
    or while it runs, print as one line (click's own are four: usage, hint, blank, error)."""

    def make_context(self, *args, **kwargs) -> click.Context:
        with _one_line_usage_errors():
            return super().make_context(*args, **kwargs)

    def invoke(self, ctx: click.Context):
        with _one_line_usage_errors():
            return super().invoke(ctx)


@click.group(cls=OneLineErrors, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="voicereward")
@click.option(
    "-q",
    "--quiet",
    is_flag=True,
    help="Print results and errors only: no warnings, status lines or progress bars.",
)
@click.option(
    "-v",
    "--verbose",
    count=True,
    help="Also log what the library does (-vv: debug), and show the model libraries' "
    "progress bars on a terminal.",
)
@click.pass_context
def main(ctx: click.Context, quiet: bool, verbose: int) -> None:
    """Turn spoken feedback into a reinforcement-learning reward, fully offline."""
    if quiet and verbose:
        raise click.UsageError("give -q or -v, not both")
    _quiet.configure(ctx, _quiet.QUIET if quiet else verbose)


# The order commands were first registered in (help lists them sorted by name).
for command in (
    dataset,
    synth_command,
    transcribe_command,
    sentiment,
    images_command,
    train_command,
    reward_command,
    eval_command,
    calibrate_command,
    live_command,
    experiment_command,
    record_command,
    session_group,
):
    main.add_command(command)
del command

if __name__ == "__main__":  # python -m voicereward.cli.main
    main()
