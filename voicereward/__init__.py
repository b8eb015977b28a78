"""voicereward: spoken feedback -> a reward in [-1, 1], offline.

The code follows the data, one sub-package per stage; a lower layer never imports a higher
one (``tests/test_layout.py`` checks it):

- :mod:`voicereward.speech`      audio in: loading, VAD, enhancement, TTS voices, ASR engines
- :mod:`voicereward.language`    text in, a sentiment score out (``load_sentiment``)
- :mod:`voicereward.reward`      audio -> feedback (``to_reward``), calibration, ``eval``
- :mod:`voicereward.rl`          environment, images, DQN, ensembles, trainers, wrappers
- :mod:`voicereward.experiments` the paper's grids, the sweep, the feedback-error study
- :mod:`voicereward.live`        the live browser trainer
- :mod:`voicereward.cli`         the ``voicereward`` command

Below them: :mod:`voicereward.corpora` (lexicons, the 100-phrase dataset),
:mod:`voicereward.resources` (shipped files), :mod:`voicereward.text` (the one normaliser),
:mod:`voicereward.files`, :mod:`voicereward.plots`, :mod:`voicereward.errors`. The module
paths of 0.1 (``voicereward.env``, ``voicereward.wrappers``, ...) still import: see
:mod:`voicereward._moved`.
"""

import functools

from voicereward import _moved

_moved.install()


@functools.cache
def _version() -> str:
    """The installed distribution's version (pyproject.toml's, the one source); from a
    checkout that is not installed (``PYTHONPATH``, ``python cli.py``), read from its
    ``pyproject.toml``; ``0+unknown`` when neither is there."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("voicereward")
    except PackageNotFoundError:
        import tomllib
        from pathlib import Path

        pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
        try:
            project = tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]
        except (OSError, ValueError, KeyError):
            return "0+unknown"
        return project["version"] if project.get("name") == "voicereward" else "0+unknown"


def __getattr__(name: str) -> str:
    # read on first use, not at import: importlib.metadata scans the installed distributions
    # (~40 ms), which every CLI start and every spawned worker would pay for nothing
    if name == "__version__":
        return _version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
