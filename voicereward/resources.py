"""Where the package's own data files are, in a checkout and in an installed wheel alike.

Every reader of a shipped file asks this module, which finds it through
:mod:`importlib.resources` (the package's location, never the current directory or a path
relative to a checkout):

- :data:`CORPORA_DIR`: the project's corpora (the feedback-phrase dataset, the classroom list,
  the held-out lists, the sentiment templates). The one source is the repository's top-level
  ``corpora/`` folder; ``voicereward/_corpora`` is a symbolic link to it, so a checkout (an
  editable install, or ``PYTHONPATH`` pointing at it) reads ``corpora/`` itself, and building
  a wheel or sdist copies the files into the package (``pyproject.toml``'s package data).
- :data:`DATA_DIR`: trained artefacts (the sentiment head).
- :data:`STATIC_DIR`: the live trainer page (HTML, JavaScript, CSS).

And the one writable place, :func:`cache_dir` (assembled models, transcripts, clip values).
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

from voicereward.errors import UserError


def package_path(*parts: str) -> Path:
    """A file or folder inside the installed ``voicereward`` package, as a real path.

    pip unpacks wheels, so the package is always a folder on disk; a zipped install (where
    files cannot be opened by path) gets a clear error instead of a missing file later.
    """
    resource = files("voicereward").joinpath(*parts)
    if not isinstance(resource, Path):
        raise UserError(
            f"voicereward is installed in a form whose files have no path ({resource!r}); "
            "install it unpacked, e.g. with pip install voicereward"
        )
    return resource


CORPORA_DIR = package_path("_corpora")
DATA_DIR = package_path("data")
STATIC_DIR = package_path("live", "static")


def corpus_file(name: str) -> Path:
    """A corpus file by name, e.g. ``corpus_file("feedback_phrases.csv")``."""
    return CORPORA_DIR / name


def cache_dir() -> Path:
    """The writable folder for caches (assembled models, transcripts, clip values):
    ``$VOICEREWARD_CACHE``, else ``$XDG_CACHE_HOME/voicereward``, else
    ``~/.cache/voicereward``."""
    if os.environ.get("VOICEREWARD_CACHE"):
        return Path(os.environ["VOICEREWARD_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "voicereward"
