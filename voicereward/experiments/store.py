"""Where an experiment's finished runs live: one SQLite file, one transaction per run.

Each run is stored the moment its batch returns, under its configuration hash
(:func:`voicereward.experiments.grid.run_key`), in its own committed transaction with
``synchronous=FULL``: a crash, Ctrl-C or ``kill -9`` loses at most the batches still being
trained, never a stored run, and a stored run is never overwritten (``INSERT OR IGNORE``:
the key says it is the same configuration, so it is the same result up to noise). A write
that fails (a full disk, a read-only folder) raises :class:`voicereward.files.StorageError`
and leaves the runs stored before it as they were: rerun to resume once there is room. Runs of
different configurations have different keys, so one store can hold several grids (e.g.
``--episodes 2000`` and ``20000``) without mixing them: readers ask for the keys they want.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import sqlite3
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from voicereward.files import StorageError
from voicereward.rl.dqn import TrainResult

_COLUMNS = {
    "key": "TEXT PRIMARY KEY",
    "optimizer": "TEXT NOT NULL",
    "feedback": "TEXT NOT NULL",
    "trainer": "TEXT NOT NULL",
    "seed": "INTEGER NOT NULL",
    "episodes": "INTEGER NOT NULL",
    "converged": "INTEGER NOT NULL",
    "summary": "TEXT NOT NULL",
    "episode_losses": "BLOB NOT NULL",
    "code_fingerprint": "TEXT NOT NULL",
    "finished_at": "REAL NOT NULL",
}
"""The ``runs`` table's columns in their stored order, each with its SQL type: one per
:class:`RunRecord` field, of the same name (:func:`_row` and :func:`_record` convert)."""

_SCHEMA = (
    "CREATE TABLE IF NOT EXISTS runs (\n"
    + ",\n".join(f"    {name} {sql_type}" for name, sql_type in _COLUMNS.items())
    + "\n)"
)
_INSERT = f"INSERT OR IGNORE INTO runs VALUES ({', '.join('?' * len(_COLUMNS))})"
_SELECT = f"SELECT {', '.join(_COLUMNS)} FROM runs"


@dataclass
class RunRecord:
    """One finished run as stored.

    :param key: hash of the run's full configuration
    :param summary: :meth:`voicereward.rl.dqn.TrainResult.summary` (accuracy, steps, feedback,
        the whole configuration)
    :param episode_losses: mean training loss of each episode (float32)
    :param code_fingerprint: hash of the training code that produced it
    :param finished_at: Unix time the run was stored
    """

    key: str
    optimizer: str
    feedback: str
    trainer: str
    seed: int
    episodes: int
    converged: bool
    summary: dict[str, Any]
    episode_losses: np.ndarray
    code_fingerprint: str
    finished_at: float = 0.0

    @classmethod
    def from_result(
        cls, key: str, trainer: str, result: TrainResult, code_fingerprint: str
    ) -> RunRecord:
        """The record of a finished :class:`~voicereward.rl.dqn.TrainResult`."""
        config = result.config
        return cls(
            key=key,
            optimizer=config.optimizer,
            feedback=config.feedback,
            trainer=trainer,
            seed=config.seed,
            episodes=config.episodes,
            converged=result.converged,
            summary=result.summary() | {"feedback_values": result.feedback_values},
            episode_losses=result.episode_losses.astype(np.float32),
            code_fingerprint=code_fingerprint,
        )

    def to_json(self) -> dict[str, Any]:
        """JSON-ready, without the loss curve (it is in the store and the figures)."""
        fields = asdict(self)
        del fields["episode_losses"]
        return fields


class ResultStore:
    """The SQLite store of finished runs.

    :param path: the database file (created with its folder if missing)
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        with self._errors("open"):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._connection = sqlite3.connect(self.path, isolation_level=None, timeout=30)
            self._connection.execute("PRAGMA journal_mode=WAL")
            self._connection.execute("PRAGMA synchronous=FULL")
            self._connection.execute(_SCHEMA)

    def keys(self) -> set[str]:
        """Keys of every stored run."""
        with self._errors("read"):
            return {row[0] for row in self._connection.execute("SELECT key FROM runs")}

    def add(self, record: RunRecord) -> bool:
        """Store a run in its own transaction; False if its key was already stored."""
        return self.add_together([record]) == 1

    def add_together(self, records: list[RunRecord]) -> int:
        """Store records in one transaction (e.g. one training's verdicts on each split, so
        a kill never leaves half of them); return how many were new."""
        added = 0
        with self._errors("store a run in"), self._transaction():
            for record in records:
                stored = dataclasses.replace(record, finished_at=time.time())
                cursor = self._connection.execute(_INSERT, _row(stored))
                added += cursor.rowcount
        return added

    def get(self, keys: list[str]) -> list[RunRecord]:
        """The stored runs among ``keys``, in the order of ``keys`` (missing ones left out)."""
        wanted = set(keys)
        with self._errors("read"):
            rows = {row[0]: row for row in self._connection.execute(_SELECT) if row[0] in wanted}
        return [_record(rows[key]) for key in keys if key in rows]

    def close(self) -> None:
        """Close the database."""
        self._connection.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def _transaction(self) -> _Transaction:
        return _Transaction(self._connection)

    @contextlib.contextmanager
    def _errors(self, doing: str) -> Iterator[None]:
        """SQLite's and the file system's failures as one :class:`StorageError` that says
        which store and why (a full disk: free space and rerun; nothing stored is lost)."""
        try:
            yield
        except StorageError:
            raise
        except (sqlite3.OperationalError, OSError) as exc:
            raise StorageError(self._message(doing, exc)) from exc
        except sqlite3.DatabaseError as exc:
            if type(exc) is not sqlite3.DatabaseError:  # integrity, programming: a bug
                raise
            raise StorageError(self._message(doing, exc)) from exc  # not a database

    def _message(self, doing: str, exc: Exception) -> str:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        text = f"cannot {doing} the run store {self.path}: {why}"
        if "full" in why.lower() or "no space" in why.lower():
            text += " (free some disk space and rerun: the runs stored so far are kept)"
        return text


class _Transaction:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (``ROLLBACK`` on error)."""

    def __init__(self, connection: sqlite3.Connection) -> None:
        self.connection = connection

    def __enter__(self) -> sqlite3.Connection:
        self.connection.execute("BEGIN IMMEDIATE")
        return self.connection

    def __exit__(self, exc_type: type | None, *_: object) -> None:
        if exc_type is None:
            try:
                self.connection.execute("COMMIT")
                return
            except sqlite3.Error:  # a full disk can fail the commit itself: undo, then raise
                if self.connection.in_transaction:
                    self.connection.execute("ROLLBACK")
                raise
        if self.connection.in_transaction:  # SQLite may have rolled back already
            self.connection.execute("ROLLBACK")


def _losses_to_bytes(losses: np.ndarray) -> bytes:
    return losses.astype(np.float32).tobytes()


def _losses_from_bytes(blob: bytes) -> np.ndarray:
    return np.frombuffer(blob, dtype=np.float32).copy()


# How a field is written to its column and read back; the other fields are stored as they are.
_TO_SQL = {"converged": int, "summary": json.dumps, "episode_losses": _losses_to_bytes}
_FROM_SQL = {"converged": bool, "summary": json.loads, "episode_losses": _losses_from_bytes}


def _unchanged(value: Any) -> Any:
    return value


def _row(record: RunRecord) -> tuple:
    """A record as the ``runs`` table's row."""
    return tuple(_TO_SQL.get(name, _unchanged)(getattr(record, name)) for name in _COLUMNS)


def _record(row: tuple) -> RunRecord:
    """A ``runs`` row (columns as :data:`_SELECT` lists them) as its record."""
    return RunRecord(
        **{
            name: _FROM_SQL.get(name, _unchanged)(value)
            for name, value in zip(_COLUMNS, row, strict=True)
        }
    )
