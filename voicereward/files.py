"""Files: written so that nothing is ever half-written, and hashed."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path


class StorageError(OSError):
    """A file or database could not be written (a full disk, a read-only folder): the
    machine's problem, not the input's. The CLI prints it as one line and exits 1; what was
    complete before it is kept (the files here are written atomically)."""


def write_atomic(path: str | os.PathLike, data: str | bytes, durable: bool = True) -> Path:
    """Replace ``path`` with ``data``: readers see the old file or the new one, never half.

    The data goes to a temporary file beside ``path``, is fsync'ed, then renamed over it; the
    folder is fsync'ed too so that the rename survives a crash (``durable=False`` skips both
    fsyncs, for files that are cheap to make again: the rename is still atomic, so a
    process that dies or a disk that fills leaves no half file). Text is written as UTF-8;
    a failed write (``ENOSPC``...) removes the temporary file and raises the ``OSError``.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.")
    try:
        with os.fdopen(handle, "wb") as file:
            file.write(payload)
            file.flush()
            if durable:
                os.fsync(file.fileno())
        os.chmod(temporary, 0o644)  # mkstemp's 0600 would stick to the final file
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    if durable:
        fsync_directory(target.parent)
    return target


def write_json(path: str | os.PathLike, value: object, indent: int = 2) -> Path:
    """:func:`write_atomic` of ``value`` as indented JSON with a final newline."""
    return write_atomic(path, json.dumps(value, indent=indent) + "\n")


def fsync_directory(folder: str | os.PathLike) -> None:
    """Make a rename or a new file in ``folder`` durable."""
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file, read in chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def files_sha256(paths: Iterable[str | os.PathLike]) -> str:
    """Hex SHA-256 of several files, each one's name and bytes, in the order of their paths.

    The run keys and clip caches of the experiments hold it for the data files a run depends
    on (sentiment weights, dataset, calibrator), so its definition must not change."""
    digest = hashlib.sha256()
    for path in sorted(Path(p) for p in paths):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()
