"""``voicereward eval``: recognition rates measured the way the paper does (section 4.1).

The paper reports a sentence recognition rate of 86% for its ASR on the feedback-phrase
dataset, and 96% for its sentiment step. Here, on a set of clips (the dataset spoken by
synthesized voices, or a user's recordings listed in a manifest):

- ``asr_sentence_rate``: the transcript equals the reference text after
  :func:`voicereward.corpora.normalize` (case, punctuation and contractions ignored);
- ``sentiment_rate``: the sign of the sentiment score of the *reference text* matches the
  label (the paper's 96% figure), over the distinct phrases;
- ``sentiment_asr_rate``: the same on the *transcripts*, over clips with a transcript;
- ``end_to_end_sign_rate``: the sign of :class:`voicereward.reward.pipeline.VoiceFeedback`'s reward
  matches the label, over all clips (no feedback counts as a miss);
- what matters to an RL learner, over all clips: ``correct_sign_rate`` (the same as
  ``end_to_end_sign_rate``), ``wrong_sign_rate`` (a reward of the wrong sign: the harmful
  failure), ``abstain_rate`` (no feedback, which only costs the trainer a repeat; ``none_rate``
  is the old name), ``coverage`` (1 - abstain) and ``wrong_when_answered``;
- ``risk_coverage``: the wrong-sign rate and coverage as the confidence threshold moves
  (``min_confidence`` from 0 to 1), from each clip's calibrated confidence;
- ``asr_sentence_rate_clean``: the ASR rate on clean clips only, the figure to set beside
  the paper's 86% (which was measured on clean speech).

Every figure is also given per condition, per voice and per voice and condition
(``by_condition``, ``by_voice``, ``by_voice_condition``). The pipeline is deterministic
(greedy/beam decoding at temperature 0, fixed sentiment weights), so one run is the
measurement; ``runs > 1`` repeats it and reports the spread, for backends that sample.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from voicereward.corpora import count_words, normalize
from voicereward.errors import UserError
from voicereward.reward.calibration import expected_calibration_error, reliability_bins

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
    label: int  # +1 / -1; 0 (no verdict) only in a manifest with a kind column
    voice: str
    condition: str
    kind: str | None = None  # the kind of feedback, for the per-kind breakdown
    words: int | None = None  # spoken words, for the per-length breakdown
    intent: str | None = None  # what the trainer wanted (voicereward.reward.intent_eval)
    advice: str | None = None  # a correction's direction


def read_manifest(path: str | os.PathLike) -> list[Clip]:
    """Read a manifest CSV with columns ``path,text,label,voice,condition``.

    ``path`` is relative to the CSV's folder (or absolute); ``label`` is 1 or -1 (``+1`` and
    ``-1.0`` are accepted). Every problem is reported with its line number. Two columns are
    optional, for :mod:`voicereward.reward.natural_eval`'s breakdown: ``kind`` (the kind of
    feedback; with it, label 0 marks a clip that gives no verdict) and ``words`` (spoken
    words; counted from the text when the column is absent or the value empty). Two more,
    for :mod:`voicereward.reward.intent_eval`'s figures: ``intent`` (one of
    :data:`voicereward.language.intent.INTENTS`; with it, label 0 is allowed too) and
    ``advice`` (a correction's direction; empty for the other intents).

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


class UnreadableAudio(ManifestError):
    """Some clips of a manifest are not usable audio: an evaluation that counted them as
    abstentions would report a rate that was never measured."""


def check_audio(
    clips: Sequence[Clip], max_seconds: float = 30.0, skip_unreadable: bool = False
) -> tuple[list[Clip], list[dict[str, str]]]:
    """Decode every clip once, before any model loads: ``(usable clips, skipped ones)``.

    Args:
        clips: a manifest's clips.
        max_seconds: the pipeline's limit (:class:`~voicereward.reward.pipeline.VoiceFeedback`
            refuses longer audio as invalid, so such a clip is unreadable here too).
        skip_unreadable: leave unreadable clips out and name them (``{"path", "error"}``)
            instead of raising.

    Raises:
        UnreadableAudio: a clip is not usable audio and ``skip_unreadable`` is false; the
            message names every such file and the reason.
    """
    from voicereward.speech.audio import AudioError, load_audio

    usable, bad = [], []
    for clip in clips:
        try:
            load_audio(clip.path, max_seconds=max_seconds)
        except AudioError as exc:
            bad.append({"path": str(clip.path), "error": str(exc)})
        else:
            usable.append(clip)
    if bad and not skip_unreadable:
        shown = "; ".join(f"{b['path']}: {b['error']}" for b in bad[:5])
        more = f"; and {len(bad) - 5} more" if bad[5:] else ""
        raise UnreadableAudio(
            f"{len(bad)} of {len(clips)} clips are not usable audio ({shown}{more}); fix or "
            "remove them, or pass --skip-bad to evaluate the rest and list them"
        )
    if not usable:
        raise UnreadableAudio(f"none of the {len(clips)} clips is usable audio")
    return usable, bad


def read_manifest_table(
    manifest: str | os.PathLike,
) -> tuple[list[str], list[str], list[dict[str, str]]]:
    """A manifest CSV as ``(header, missing, rows)``: its column names, the
    :data:`MANIFEST_COLUMNS` it lacks (in their order; the caller words the refusal) and its
    rows, names and values stripped (a missing value is ``""``); shared with
    :mod:`voicereward.live.recording`.

    :raises UnicodeDecodeError, csv.Error, OSError: as the file's reading does
    """
    with Path(manifest).open(newline="", encoding="utf-8-sig") as handle:
        reader = csv.DictReader(handle)
        header = [name.strip() for name in reader.fieldnames or ()]
        missing = [c for c in MANIFEST_COLUMNS if c not in header]
        rows = [
            {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}
            for row in reader
        ]
    return header, missing, rows


def first_per(items: Iterable[Any], key: Callable[[Any], str], limit: int | None) -> list[Any]:
    """The first ``limit`` items of each ``key``, in their order (all when None): a quick run
    that still holds every kind (of a corpus) or label (of an intent list)."""
    if limit is None:
        return list(items)
    taken: dict[str, int] = defaultdict(int)
    chosen = []
    for item in items:
        if taken[key(item)] < limit:
            taken[key(item)] += 1
            chosen.append(item)
    return chosen


def grouped(
    pairs: Sequence[tuple[Clip, Any]], key: Callable[[Clip], str], order: Sequence[str] = ()
) -> dict[str, list[tuple[Clip, Any]]]:
    """``(clip, feedback)`` pairs by ``key(clip)``: the names in ``order`` first, the others as
    they first come."""
    groups: dict[str, list[tuple[Clip, Any]]] = defaultdict(list)
    for clip, feedback in pairs:
        groups[key(clip)].append((clip, feedback))
    names = [name for name in order if name in groups] + [n for n in groups if n not in order]
    return {name: groups[name] for name in names}


def pct(value: float | None) -> str:
    """A share as a report cell: ``"12.5"`` (per cent), ``"-"`` for none."""
    return "-" if value is None else f"{100 * value:.1f}"


def add_manifest_columns(
    manifest: str | os.PathLike, columns: Sequence[str], values: Callable[[str], dict[str, Any]]
) -> None:
    """Append ``columns`` to a synthesized manifest, each row's values ``values(text)`` of
    its clip's text (the natural corpus's kind and words, an intent list's intent and
    advice), so that ``eval --manifest`` reads the file back with them."""
    from voicereward.files import write_atomic

    header, _missing, rows = read_manifest_table(manifest)
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=[*header, *columns])
    writer.writeheader()
    for row in rows:
        writer.writerow({**row, **values(row["text"])})
    write_atomic(manifest, text.getvalue(), durable=False)


def _read_manifest_rows(manifest: Path) -> list[Clip]:
    header, missing, rows = read_manifest_table(manifest)
    if missing:
        raise ManifestError(
            f"manifest {manifest}: header {header} lacks column(s) {missing}; the first "
            f"line must be {','.join(MANIFEST_COLUMNS)}"
        )
    clips = []
    problems = []
    has_kind = "kind" in header
    has_intent = "intent" in header
    labels = (1.0, -1.0, 0.0) if has_kind or has_intent else (1.0, -1.0)
    for line, row in enumerate(rows, 2):
        try:
            label = float(row["label"])
        except ValueError:
            label = math.nan
        audio = manifest.parent / row["path"]
        words = _manifest_words(row) if has_kind or "words" in header else None
        intent, advice = row.get("intent") or None, row.get("advice") or None
        bad_intent = intent_label_problem(intent, advice) if has_intent else None
        if label not in labels:
            zero = " (or 0, no verdict)" if has_kind or has_intent else ""
            problems.append(f"line {line}: label must be 1 or -1{zero}, got {row['label']!r}")
        elif not row["text"]:
            problems.append(f"line {line}: empty text")
        elif words is not None and words < 1:
            given = row.get("words") or ""
            problems.append(
                f"line {line}: words must be a whole number >= 1, got {given!r}"
                if given
                else f"line {line}: the text has no word to count; give its words"
            )
        elif bad_intent:
            problems.append(f"line {line}: {bad_intent}")
        elif not row["path"] or not audio.is_file():
            problems.append(f"line {line}: audio file {audio} not found")
        else:
            clips.append(
                Clip(
                    audio,
                    row["text"],
                    int(label),
                    row["voice"] or "?",
                    row["condition"] or "?",
                    row.get("kind") or None,
                    words,
                    intent,
                    advice,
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


def intent_label_problem(intent: str | None, advice: str | None) -> str | None:
    """What is wrong with an intent label (None when it is valid): the intent must be one of
    :data:`~voicereward.language.intent.INTENTS`, and only a correction has advice, one of
    :data:`~voicereward.language.intent.DIRECTIONS`."""
    from voicereward.language.intent import CORRECTION, DIRECTIONS, INTENTS

    if not intent:
        return "empty intent (the intent column needs a value on every row)"
    if intent not in INTENTS:
        return f"intent must be one of {', '.join(INTENTS)}, got {intent!r}"
    if intent == CORRECTION and advice not in DIRECTIONS:
        return f"a correction's advice must be one of {', '.join(DIRECTIONS)}, got {advice!r}"
    if intent != CORRECTION and advice:
        return f"only a correction has advice; {intent!r} has {advice!r}"
    return None


def _manifest_words(row: dict[str, str]) -> int:
    """A manifest row's spoken words: its ``words`` value, else counted from its text; -1
    for a value that is not a whole number."""
    value = row.get("words", "")
    if not value:
        return count_words(row["text"])
    return int(value) if value.isdigit() else -1


def synthesize_dataset(
    out_dir: str | os.PathLike,
    voices: Sequence[str] | None = None,
    snrs_db: Sequence[float | None] = DEFAULT_SNRS_DB,
    seed: int = 0,
) -> list[Clip]:
    """Speak the 100 dataset phrases with synthesized voices (default: :func:`default_voices`)
    and return the clips."""
    from voicereward.corpora import load_dataset
    from voicereward.speech import tts

    phrases = [tts.SpokenPhrase(p.text, p.label) for p in load_dataset()]
    manifest = tts.write_synthesized_set(
        phrases, out_dir, voices=voices or default_voices(), snrs_db=snrs_db, seed=seed
    )
    return read_manifest(manifest)


def default_voices() -> tuple[str, ...]:
    """The voices of the default synthesized set: the espeak-ng defaults and every
    installed neural voice (:func:`voicereward.speech.tts.neural_voices`)."""
    from voicereward.speech import tts

    return (*tts.DEFAULT_VOICES, *tts.neural_voices())


def _rate(hits: Iterable[bool]) -> float | None:
    values = list(hits)
    return sum(values) / len(values) if values else None


def _sign_matches(value: float | None, label: int) -> bool:
    return value is not None and value * label > 0


def _sign_wrong(value: float | None, label: int) -> bool:
    return value is not None and value * label < 0


THRESHOLDS = tuple(round(0.01 * i, 2) for i in range(101))
"""The confidence thresholds of a risk-coverage curve."""


def _candidate(feedback: Any) -> bool:
    """Whether the clip would give feedback with no confidence gate (it was heard, and was
    withheld, if at all, only for low confidence)."""
    if feedback.score is None:
        return False
    return feedback.reward is not None or (feedback.reason or "").startswith("confidence")


def risk_coverage(
    feedbacks: Sequence[Any], labels: Sequence[int], thresholds: Sequence[float] = THRESHOLDS
) -> list[dict[str, float]]:
    """Coverage and wrong-sign rate (both over all clips) at each confidence threshold.

    A clip answers at threshold ``t`` when it was heard and its confidence is at least ``t``
    (a clip without a confidence always answers); its sign is that of its score.
    """
    n = max(len(feedbacks), 1)
    points = []
    for t in thresholds:
        answered = [
            (f, label)
            for f, label in zip(feedbacks, labels, strict=True)
            if _candidate(f) and (f.confidence is None or f.confidence >= t)
        ]
        wrong = sum(_sign_wrong(f.score, label) for f, label in answered)
        points.append({"threshold": t, "coverage": len(answered) / n, "wrong_sign_rate": wrong / n})
    return points


def harm_rates(feedbacks: Sequence[Any], labels: Sequence[int]) -> dict[str, float | None]:
    """Correct-sign, wrong-sign and abstention rates over all clips, and the coverage."""
    n = len(feedbacks)
    if n == 0:
        return dict.fromkeys(
            (
                "correct_sign_rate",
                "wrong_sign_rate",
                "abstain_rate",
                "none_rate",
                "coverage",
                "wrong_when_answered",
            )
        )
    pairs = list(zip(feedbacks, labels, strict=True))
    answered = [(f, label) for f, label in pairs if f.reward is not None]
    wrong = sum(_sign_wrong(f.reward, label) for f, label in answered)
    abstain = (n - len(answered)) / n
    return {
        "correct_sign_rate": sum(_sign_matches(f.reward, label) for f, label in pairs) / n,
        "wrong_sign_rate": wrong / n,
        "abstain_rate": abstain,
        "none_rate": abstain,  # the old name, kept
        "coverage": len(answered) / n,
        "wrong_when_answered": wrong / len(answered) if answered else None,
    }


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
            **harm_rates([feedbacks[i] for i in indices], [clips[i].label for i in indices]),
        }

    groups: dict[str, list[int]] = defaultdict(list)
    for i, clip in enumerate(clips):
        groups[f"{clip.voice}/{clip.condition}"].append(i)
    per_condition: dict[str, list[int]] = defaultdict(list)
    for i, clip in enumerate(clips):
        per_condition[clip.condition].append(i)
    per_voice: dict[str, list[int]] = defaultdict(list)
    for i, clip in enumerate(clips):
        per_voice[clip.voice].append(i)
    result = figures(list(range(len(clips))))
    clean = per_condition.get("clean", [])
    result["asr_sentence_rate_clean"] = figures(clean)["asr_sentence_rate"] if clean else None
    result["risk_coverage"] = risk_coverage(feedbacks, [c.label for c in clips])
    scored = [
        (f.confidence, _sign_matches(f.score, c.label))
        for f, c in zip(feedbacks, clips, strict=True)
        if f.confidence is not None and f.score is not None
    ]
    result["ece"] = (
        expected_calibration_error([p for p, _ in scored], [y for _, y in scored])
        if scored
        else None
    )
    result["reliability"] = reliability_bins([p for p, _ in scored], [y for _, y in scored])
    result["risk_coverage_by_condition"] = {
        key: risk_coverage([feedbacks[i] for i in idx], [clips[i].label for i in idx])
        for key, idx in sorted(per_condition.items())
    }
    result["by_condition"] = {key: figures(idx) for key, idx in sorted(per_condition.items())}
    result["by_voice"] = {key: figures(idx) for key, idx in sorted(per_voice.items())}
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
            "correct_sign_rate",
            "wrong_sign_rate",
            "abstain_rate",
            "none_rate",
            "asr_sentence_rate_clean",
        ):
            values = [r[key] for r in per_run]
            result[f"{key}_runs"] = values
            known = [v for v in values if v is not None]
            result[key] = sum(known) / len(known) if known else None
    result["runs"] = runs
    result["min_confidence"] = feedback.min_confidence
    result["asr_engine"] = feedback.asr.name
    result["sentiment_model"] = feedback.sentiment.name
    result["paper"] = PAPER
    return result


def format_report(result: dict[str, Any]) -> str:
    """A plain-text table of the figures, with the paper's beside ours."""

    def pct(value: float | None) -> str:
        return "   -  " if value is None else f"{100 * value:5.1f}%"

    rows = [
        ("ASR sentence rate, clean", "asr_sentence_rate_clean", "asr_sentence_rate"),
        ("ASR, all conditions", "asr_sentence_rate", None),
        ("sentiment (reference)", "sentiment_rate", "sentiment_rate"),
        ("sentiment (ASR text)", "sentiment_asr_rate", None),
        ("correct sign", "correct_sign_rate", None),
        ("wrong sign", "wrong_sign_rate", None),
        ("abstained", "abstain_rate", None),
    ]
    gate = result.get("min_confidence")
    lines = [
        f"ASR: {result['asr_engine']}   sentiment: {result['sentiment_model']}   "
        f"clips: {result['n']}   runs: {result['runs']}   min_confidence: "
        + ("none" if gate is None else f"{gate:.2f}"),
        "",
        f"{'':<28}{'ours':>8}{'paper':>8}",
    ]
    for title, key, paper_key in rows:
        paper = pct(PAPER[paper_key]) if paper_key in PAPER else ""
        lines.append(f"{title:<28}{pct(result[key]):>8}{paper:>8}")
    lines += [
        "",
        f"{'voice/condition':<30}{'n':>5}{'ASR':>8}{'right':>8}{'wrong':>8}{'abstain':>8}",
    ]
    groups = {**result["by_condition"], **result.get("by_voice", {})}
    groups.update(result["by_voice_condition"])
    for key, fig in groups.items():
        lines.append(
            f"{key:<30}{fig['n']:>5}{pct(fig['asr_sentence_rate']):>8}"
            f"{pct(fig['correct_sign_rate']):>8}{pct(fig['wrong_sign_rate']):>8}"
            f"{pct(fig['abstain_rate']):>8}"
        )
    return "\n".join(lines)


def write_plots(result: dict[str, Any], folder: str | os.PathLike) -> list[Path]:
    """``risk_coverage.png`` (per condition) and, when clips had a calibrated confidence,
    ``reliability.png`` of an :func:`evaluate` result."""
    folder = Path(folder)
    written = [
        plot_risk_coverage(result["risk_coverage_by_condition"], folder / "risk_coverage.png")
    ]
    if result.get("reliability"):
        ece = result["ece"]
        written.append(
            plot_reliability(
                {"all clips": result["reliability"]},
                folder / "reliability.png",
                f"reliability of the calibrated confidence (ECE {ece:.3f})",
            )
        )
    return written


def plot_risk_coverage(
    curves: dict[str, list[dict[str, float]]],
    path: str | os.PathLike,
    marks: dict[str, tuple[float, float]] | None = None,
    title: str = "wrong-sign rate vs coverage as min_confidence moves",
) -> Path:
    """Write a risk-coverage PNG: one curve per group, optional target boxes ``marks``
    (group -> (max wrong-sign rate, min coverage))."""
    from voicereward import plots

    figure, axes = plots.subplots(figsize=(6, 4.2))
    for name, points in curves.items():
        axes.plot(
            [p["coverage"] for p in points],
            [100 * p["wrong_sign_rate"] for p in points],
            marker=".",
            markersize=3,
            label=name,
        )
    for name, (max_wrong, min_coverage) in (marks or {}).items():
        axes.plot([min_coverage, 1.0], [100 * max_wrong] * 2, "k:", linewidth=1)
        axes.plot([min_coverage] * 2, [0, 100 * max_wrong], "k:", linewidth=1)
        axes.annotate(f"target {name}", (min_coverage, 100 * max_wrong), fontsize=7)
    axes.set_xlabel("coverage (share of clips given feedback)")
    axes.set_ylabel("wrong-sign rate (% of all clips)")
    axes.set_xlim(0, 1.02)
    axes.set_ylim(bottom=0)
    return _save_plot(figure, axes, title, path)


def _save_plot(figure: Any, axes: Any, title: str, path: str | os.PathLike) -> Path:
    """Title, grid and legend as every evaluation plot has them; write the PNG, free it."""
    from voicereward import plots

    axes.set_title(title, fontsize=9)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=7)
    return plots.save(figure, path, dpi=120)


def plot_reliability(
    groups: dict[str, list[dict[str, float]]], path: str | os.PathLike, title: str
) -> Path:
    """Write a reliability diagram PNG from :func:`voicereward.reward.calibration.reliability_bins`
    rows per group (accuracy against mean confidence; the diagonal is perfect calibration)."""
    from voicereward import plots

    figure, axes = plots.subplots(figsize=(5, 5))
    axes.plot([0, 1], [0, 1], "k:", linewidth=1, label="perfectly calibrated")
    for name, rows in groups.items():
        axes.plot(
            [r["confidence"] for r in rows],
            [r["accuracy"] for r in rows],
            marker="o",
            markersize=3,
            label=name,
        )
    axes.set_xlabel("calibrated confidence (mean per bin)")
    axes.set_ylabel("share of clips whose sign was right")
    axes.set_xlim(0, 1)
    axes.set_ylim(0, 1.02)
    return _save_plot(figure, axes, title, path)
