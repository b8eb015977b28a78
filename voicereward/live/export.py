"""``voicereward session export``: a live session's recordings as a manifest for
``voicereward eval --manifest``.

One row per logged feedback event whose audio file is in the session folder (see
:mod:`voicereward.live.record`), in the order they were spoken:

- ``path``: the clip, relative to the manifest;
- ``text``: the transcript the pipeline heard. It is *not* what the person said: every text
  must be checked and corrected by hand before the manifest measures the speech recognizer
  (as exported, the ASR rate compares the recognizer with itself);
- ``label``: the sign the task's outcome asked for at that step (+1 when the robot reached
  the target, as :class:`voicereward.rl.feedback.OracleTrainer` says), logged with the event
  as ``target_reached``. Events without it (sessions recorded before it was logged, or an
  utterance about a step that was no longer waiting) are left out and counted, unless
  ``guess_labels``: then they take the sign of the reward the pipeline itself gave, and on
  those rows eval's sign rates measure nothing (the pipeline graded against its own answer)
  until the labels are checked by hand;
- ``voice`` ``me``, ``condition`` ``live``.

Utterances in which the pipeline heard nothing have no text to start from: they are left out
and counted, or with ``keep_unheard`` written with an empty text to fill in (``eval`` refuses
the manifest until every text is there).
"""

from __future__ import annotations

import csv
import io
import os
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from voicereward.errors import UserError
from voicereward.files import write_atomic
from voicereward.live.record import AUDIO_DIR, EVENTS_FILE, read_events
from voicereward.live.recording import MANIFEST_COLUMNS

VOICE = "me"
CONDITION = "live"

_AUDIO_NAME = re.compile(rf"{AUDIO_DIR}/\d+\.wav")


@dataclass
class ExportSummary:
    """What :func:`export_session` wrote and what it left out, and why."""

    manifest: str
    rows: int = 0
    labelled_by_outcome: int = 0
    labelled_by_reward: int = 0
    """Rows whose label is the pipeline's own reward sign (``guess_labels``)."""
    without_outcome: int = 0
    """Events left out: no ``target_reached`` (and no usable reward to guess from)."""
    unheard: int = 0
    """Events left out: the pipeline heard nothing (``keep_unheard`` writes them instead)."""
    unheard_kept: int = 0
    """Rows written with an empty text to fill in."""
    missing_audio: int = 0
    """Events left out: their audio file is not in the session folder."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _relative(path: Path, folder: Path) -> str:
    """``path`` relative to ``folder`` with ``/`` separators (absolute across drives)."""
    try:
        return Path(os.path.relpath(path, folder)).as_posix()
    except ValueError:  # another drive (Windows)
        return path.as_posix()


def export_session(
    session_dir: str | os.PathLike,
    out: str | os.PathLike | None = None,
    *,
    guess_labels: bool = False,
    keep_unheard: bool = False,
    overwrite: bool = False,
) -> ExportSummary:
    """Write the manifest of a session folder's recordings (see the module docstring).

    :param out: the manifest to write (default: ``manifest.csv`` in the session folder)
    :param overwrite: replace an existing manifest (its hand corrections are lost)
    :raises UserError: not a session folder, ``out`` exists, or no event makes a row
    """
    folder = Path(session_dir)
    if not (folder / EVENTS_FILE).is_file():
        what = "not found" if not folder.exists() else f"holds no {EVENTS_FILE}"
        raise UserError(f"session folder {folder} {what}: give the folder of `voicereward live`")
    manifest = Path(out) if out is not None else folder / "manifest.csv"
    if manifest.is_dir():
        raise UserError(f"{manifest} is a folder; give the manifest's file name")
    if manifest.exists() and not overwrite:
        raise UserError(
            f"{manifest} exists (with your corrections?); give another --out, or --force to "
            "replace it"
        )
    base = manifest.parent.resolve()
    summary = ExportSummary(str(manifest))
    rows = []
    for event in read_events(folder):
        if event.get("type") != "feedback" or not isinstance(event.get("audio"), str):
            continue
        audio = event["audio"]
        if not _AUDIO_NAME.fullmatch(audio) or not (folder / audio).is_file():
            summary.missing_audio += 1
            continue
        label = _label_of(event, guess_labels)
        if label is None:
            summary.without_outcome += 1
            continue
        text = str(event.get("transcript") or "").strip()
        if not text:
            if not keep_unheard:
                summary.unheard += 1
                continue
            summary.unheard_kept += 1
        if isinstance(event.get("target_reached"), bool):
            summary.labelled_by_outcome += 1
        else:
            summary.labelled_by_reward += 1
        rows.append(
            {
                "path": _relative((folder / audio).resolve(), base),
                "text": text,
                "label": str(label),
                "voice": VOICE,
                "condition": CONDITION,
            }
        )
    summary.rows = len(rows)
    if not rows:
        raise UserError(_nothing_to_write(folder, summary, guess_labels, keep_unheard))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=MANIFEST_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(manifest, buffer.getvalue())
    return summary


def _label_of(event: dict[str, Any], guess_labels: bool) -> int | None:
    """The clip's label: the task's outcome, else (``guess_labels``) the reward's sign."""
    reached = event.get("target_reached")
    if isinstance(reached, bool):
        return 1 if reached else -1
    reward = event.get("reward")
    if guess_labels and isinstance(reward, int | float) and reward != 0:
        return 1 if reward > 0 else -1
    return None


def _nothing_to_write(
    folder: Path, summary: ExportSummary, guess_labels: bool, keep_unheard: bool
) -> str:
    reasons = []
    if summary.without_outcome:
        hint = "" if guess_labels else " (recorded before it was logged? see --guess-labels)"
        reasons.append(f"{summary.without_outcome} without the task's outcome{hint}")
    if summary.unheard:
        hint = "" if keep_unheard else " (see --keep-unheard)"
        reasons.append(f"{summary.unheard} in which nothing was heard{hint}")
    if summary.missing_audio:
        reasons.append(f"{summary.missing_audio} whose audio file is missing")
    why = "; ".join(reasons) if reasons else "it logged no feedback with a recording"
    return f"no clip of session {folder} can go in a manifest: {why}; nothing was written"
