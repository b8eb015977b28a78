"""The ``voicereward`` command line: the click group and the commands it holds.

Each command lives in the module of its concern (dataset, speech, sentiment, evaluate, rl,
live, experiment) and is a thin wrapper: it parses options, calls the library, prints. The
options several commands share are in :mod:`voicereward.cli.options`. Heavy imports (torch,
faster-whisper, transformers) happen inside the commands so that ``--help`` is instant.
Library errors that carry a user-facing message (:class:`voicereward.errors.UserError`) are
printed as one line and exit with status 2, without a traceback. ``-q``/``-v`` set how much
is printed besides the results (:mod:`voicereward.cli.quiet`).
"""

from __future__ import annotations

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


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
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
