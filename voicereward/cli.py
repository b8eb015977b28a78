"""The ``voicereward`` command line.

Each command is a thin wrapper: it parses options, calls the library, prints. Heavy imports
(torch, faster-whisper, transformers) happen inside the commands so that ``--help`` is instant.
Library errors that carry a user-facing message (:class:`voicereward.errors.UserError`) are
printed as one line and exit with status 2, without a traceback.
"""

from __future__ import annotations

import functools
import sys

import click

from voicereward.errors import UserError


def friendly_errors(func):
    """Turn a :class:`UserError` into ``error: ...`` on stderr and exit code 2."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except UserError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(2)

    return wrapper


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="voicereward")
def main() -> None:
    """Turn spoken feedback into a reinforcement-learning reward, fully offline."""


# --- dataset (voicereward.corpora) -------------------------------------------------------
# --- synth (voicereward.tts) -------------------------------------------------------------
# --- asr (voicereward.asr) ---------------------------------------------------------------
# --- sentiment / reward / eval (voicereward.sentiment, .reward, .evaluation) -------------
# --- images / train (voicereward.images, .env, .dqn) -------------------------------------
