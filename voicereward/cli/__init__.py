"""The ``voicereward`` command: a thin layer over library calls, one module per group."""

from voicereward.cli.main import main

__all__ = ["main"]
