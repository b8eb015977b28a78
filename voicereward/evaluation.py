"""``voicereward eval``: recognition rates measured the way the paper does (section 4.1).

The paper reports a sentence recognition rate of 86% for its ASR on the feedback-phrase
dataset, and 96% for its sentiment step. Here, on a set of clips (the dataset spoken by
synthesized voices, or a user's recordings listed in a manifest):

- ``asr_sentence_rate``: the transcript equals the reference text after
  :func:`voicereward.corpora.normalize` (case, punctuation and contractions ignored);
- ``sentiment_rate``: the sign of the sentiment score of the *reference text* matches the
  label (the paper's 96% figure), over the distinct phrases;
- ``sentiment_asr_rate``: the same on the *transcripts*, over clips with a transcript;
- ``end_to_end_sign_rate``: the sign of :class:`voicereward.reward.VoiceFeedback`'s reward
  matches the label, over all clips (no feedback counts as a miss);
- ``none_rate``: how often there was no feedback.

Every figure is also given per voice and condition (``by_condition``). The pipeline is
deterministic (greedy/beam decoding at temperature 0, fixed sentiment weights), so one run is
the measurement; ``runs > 1`` repeats it and reports the spread, for backends that sample.
"""

from __future__ import annotations

import csv
import math
import os
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from voicereward.corpora import normalize
from voicereward.errors import UserError

MANIFEST_COLUMNS = ("path", "text", "label", "voice", "condition")
PAPER = {"asr_sentence_rate": 0.86, "sentiment_rate": 0.96}
DEFAULT_SNRS_DB: tuple[float | None, ...] = (None, 10.0)


class ManifestError(UserError):
    """A manifest CSV cannot be used; the message names the file, line and fix."""


@dataclass(frozen=True)
class Clip:
    """One recorded or synthesized utterance to evaluate."""

    path: Path
    text: str
    label: int
    voice: str
    condition: str


def read_manifest(path: str | os.PathLike) -> list[Clip]:
    """Read a manifest CSV with columns ``path,text,label,voice,condition``.

    ``path`` is relative to the CSV's folder (or absolute); ``label`` is 1 or -1 (``+1`` and
    ``-1.0`` are accepted). Every problem is reported with its line number.

    Raises:
        ManifestError: the CSV is missing, unreadable or not UTF-8, has a bad header, a bad
            label, an empty text, or names an audio file that does not exist.
    """
    manifest = Path(path)
    if not manifest.is_file():
        raise ManifestError(f"manifest {manifest} not found; make one with `voicereward synth`")
    try:
        return _read_manifest_rows(manifest)
    except UnicodeDecodeError as exc:
        raise ManifestError(
            f"manifest {manifest} is not UTF-8 text (byte {exc.object[exc.start]:#04x}: "
            f"{exc.reason}); save it as a UTF-8 CSV"
        ) from exc
    except csv.Error as exc:
        raise ManifestError(f"manifest {manifest} is not a readable CSV ({exc})") from exc
    except OSError as exc:
        raise ManifestError(f"cannot read manifest {manifest} ({exc.strerror})") from exc


def _read_manifest_rows(manifest: Path) -> list[Clip]:
    with manifest.open(newline="", encoding="utf-8-sig") as handle:
        reader = csv.DictReader(handle)
        header = [name.strip() for name in reader.fieldnames or ()]
        missing = [c for c in MANIFEST_COLUMNS if c not in header]
        if missing:
            raise ManifestError(
                f"manifest {manifest}: header {header} lacks column(s) {missing}; the first "
                f"line must be {','.join(MANIFEST_COLUMNS)}"
            )
        clips = []
        problems = []
        for line, row in enumerate(reader, 2):
            row = {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}
            try:
                label = float(row["label"])
            except ValueError:
                label = math.nan
            audio = manifest.parent / row["path"]
            if label not in (1.0, -1.0):
                problems.append(f"line {line}: label must be 1 or -1, got {row['label']!r}")
            elif not row["text"]:
                problems.append(f"line {line}: empty text")
            elif not row["path"] or not audio.is_file():
                problems.append(f"line {line}: audio file {audio} not found")
            else:
                clips.append(
                    Clip(
                        audio, row["text"], int(label), row["voice"] or "?", row["condition"] or "?"
                    )
                )
    if problems:
        shown = "; ".join(problems[:5]) + (
            f"; and {len(problems) - 5} more" if problems[5:] else ""
        )
        raise ManifestError(f"manifest {manifest}: {shown}")
    if not clips:
        raise ManifestError(f"manifest {manifest} lists no clips")
    return clips


def synthesize_dataset(
    out_dir: str | os.PathLike,
    voices: Sequence[str] | None = None,
    snrs_db: Sequence[float | None] = DEFAULT_SNRS_DB,
    seed: int = 0,
) -> list[Clip]:
    """Speak the 100 dataset phrases with synthesized voices and return the clips."""
    from voicereward import tts
    from voicereward.corpora import load_dataset

    phrases = [tts.SpokenPhrase(p.text, p.label) for p in load_dataset()]
    manifest = tts.write_synthesized_set(
        phrases, out_dir, voices=voices or tts.DEFAULT_VOICES, snrs_db=snrs_db, seed=seed
    )
    return read_manifest(manifest)


def _rate(hits: Iterable[bool]) -> float | None:
    values = list(hits)
    return sum(values) / len(values) if values else None


def _sign_matches(value: float | None, label: int) -> bool:
    return value is not None and value * label > 0


def summarize(
    clips: Sequence[Clip], feedbacks: Sequence[Any], reference_scores: dict[str, float]
) -> dict[str, Any]:
    """The figures of one run: overall, and per ``voice/condition`` group."""

    def figures(indices: list[int]) -> dict[str, Any]:
        asr_hits = [normalize(feedbacks[i].transcript) == normalize(clips[i].text) for i in indices]
        heard = [i for i in indices if feedbacks[i].transcript]
        label_of = {clips[i].text: clips[i].label for i in indices}
        return {
            "n": len(indices),
            "asr_sentence_rate": _rate(asr_hits),
            "sentiment_rate": _rate(
                _sign_matches(reference_scores[text], label) for text, label in label_of.items()
            ),
            "sentiment_asr_rate": _rate(
                _sign_matches(feedbacks[i].score, clips[i].label) for i in heard
            ),
            "end_to_end_sign_rate": _rate(
                _sign_matches(feedbacks[i].reward, clips[i].label) for i in indices
            ),
            "none_rate": _rate(feedbacks[i].reward is None for i in indices),
        }

    groups: dict[str, list[int]] = defaultdict(list)
    for i, clip in enumerate(clips):
        groups[f"{clip.voice}/{clip.condition}"].append(i)
    per_condition: dict[str, list[int]] = defaultdict(list)
    for i, clip in enumerate(clips):
        per_condition[clip.condition].append(i)
    result = figures(list(range(len(clips))))
    result["by_condition"] = {key: figures(idx) for key, idx in sorted(per_condition.items())}
    result["by_voice_condition"] = {key: figures(idx) for key, idx in sorted(groups.items())}
    mistakes = [
        {
            "path": str(clips[i].path),
            "text": clips[i].text,
            "transcript": f.transcript,
            "reward": f.reward,
            "reason": f.reason,
            "voice": clips[i].voice,
            "condition": clips[i].condition,
        }
        for i, f in enumerate(feedbacks)
        if not _sign_matches(f.reward, clips[i].label)
        or normalize(f.transcript) != normalize(clips[i].text)
    ]
    result["mistakes"] = mistakes
    return result


def evaluate(
    feedback: Any,
    clips: Sequence[Clip],
    *,
    runs: int = 1,
    batch_size: int = 8,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Run ``feedback`` (a :class:`VoiceFeedback`) on every clip and compute the figures.

    Args:
        feedback: the pipeline under test.
        clips: what to evaluate.
        runs: how many times to repeat the whole measurement; with ``runs > 1`` each figure
            gets a ``<name>_runs`` list beside the mean.
        batch_size: clips per :meth:`VoiceFeedback.batch` call.
        progress: called with the number of clips just finished (for a progress bar).
    """
    if not clips:
        raise UserError("nothing to evaluate: no clips")
    texts = sorted({c.text for c in clips})
    per_run = []
    for _ in range(runs):
        reference_scores = dict(zip(texts, feedback.sentiment.score_batch(texts), strict=True))
        feedbacks = []
        for start in range(0, len(clips), batch_size):
            chunk = clips[start : start + batch_size]
            feedbacks.extend(feedback.batch([str(c.path) for c in chunk]))
            if progress is not None:
                progress(len(chunk))
        per_run.append(summarize(clips, feedbacks, reference_scores))
    result = dict(per_run[0])
    if runs > 1:
        for key in (
            "asr_sentence_rate",
            "sentiment_rate",
            "sentiment_asr_rate",
            "end_to_end_sign_rate",
            "none_rate",
        ):
            values = [r[key] for r in per_run]
            result[f"{key}_runs"] = values
            known = [v for v in values if v is not None]
            result[key] = sum(known) / len(known) if known else None
    result["runs"] = runs
    result["asr_engine"] = feedback.asr.name
    result["sentiment_model"] = feedback.sentiment.name
    result["paper"] = PAPER
    return result


def format_report(result: dict[str, Any]) -> str:
    """A plain-text table of the figures, with the paper's beside ours."""

    def pct(value: float | None) -> str:
        return "   -  " if value is None else f"{100 * value:5.1f}%"

    rows = [
        ("ASR sentence rate", "asr_sentence_rate"),
        ("sentiment (reference)", "sentiment_rate"),
        ("sentiment (ASR text)", "sentiment_asr_rate"),
        ("end-to-end sign", "end_to_end_sign_rate"),
        ("no feedback", "none_rate"),
    ]
    lines = [
        f"ASR: {result['asr_engine']}   sentiment: {result['sentiment_model']}   "
        f"clips: {result['n']}   runs: {result['runs']}",
        "",
        f"{'':<24}{'ours':>8}{'paper':>8}",
    ]
    for title, key in rows:
        paper = pct(PAPER[key]) if key in PAPER else ""
        lines.append(f"{title:<24}{pct(result[key]):>8}{paper:>8}")
    lines += [
        "",
        f"{'voice/condition':<28}{'n':>5}{'ASR':>8}{'sent.':>8}{'e2e':>8}{'none':>8}",
    ]
    for key, fig in result["by_voice_condition"].items():
        lines.append(
            f"{key:<28}{fig['n']:>5}{pct(fig['asr_sentence_rate']):>8}"
            f"{pct(fig['sentiment_asr_rate']):>8}{pct(fig['end_to_end_sign_rate']):>8}"
            f"{pct(fig['none_rate']):>8}"
        )
    return "\n".join(lines)
