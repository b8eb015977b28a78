"""``voicereward eval --natural SPLIT``: the natural-feedback corpus spoken, heard, and broken
down by kind of feedback and by length.

The corpus (``corpora/natural/``, :func:`voicereward.corpora.load_natural`) holds what a
trainer might say, each utterance with its sign (+1 praise, -1 criticism, 0 no verdict), its
kind and its word count. :func:`synthesize_natural` speaks a split with that split's voices
(:data:`voicereward.corpora.NATURAL_VOICES`) in the same conditions and the same way as the
dataset (:func:`voicereward.reward.evaluation.synthesize_dataset`); a user's manifest with a
``kind`` column gets the same treatment (:func:`voicereward.reward.evaluation.read_manifest`).

:func:`evaluate_natural` measures the verdict clips (sign +/-1) with
:func:`voicereward.reward.evaluation.evaluate`, so every figure of ``voicereward eval`` means
what it means there, over the verdict clips only; it then adds ``breakdown``: per kind and per
length bucket (1-3, 4-9, 10+ words), for all conditions together and for each one, the
verdict clips' ``n``, ``coverage``, ``wrong_sign_rate`` (harm), ``abstain_rate`` (a miss)
and ``correct_sign_rate``; and the no-verdict clips' figures. A no-verdict clip has no right
sign, so it is never counted right or wrong: its right output is no feedback or a reward
with ``|reward| <`` :data:`NO_VERDICT_LIMIT`; ``feedback_rate`` is the share that got more.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from voicereward.corpora import (
    LENGTH_BUCKETS,
    NATURAL_VOICES,
    NaturalUtterance,
    length_bucket,
    load_natural,
)
from voicereward.errors import UserError
from voicereward.reward import evaluation
from voicereward.reward.evaluation import DEFAULT_SNRS_DB, Clip, grouped, pct

NO_VERDICT_LIMIT = 0.5
"""A no-verdict clip (sign 0) is answered rightly by no feedback or ``|reward|`` below this."""

FIGURES = ("n", "coverage", "wrong_sign_rate", "abstain_rate", "correct_sign_rate")
"""The figures of each breakdown group of verdict clips."""

NO_KIND = "-"
"""The kind shown for a clip whose manifest gave none."""


def first_per_kind(
    utterances: Iterable[NaturalUtterance], limit: int | None
) -> list[NaturalUtterance]:
    """The first ``limit`` utterances of each kind, in corpus order (all when None): a quick
    run that still holds every kind."""
    return evaluation.first_per(utterances, lambda u: u.kind, limit)


def synthesize_natural(
    split: str,
    out_dir: str | os.PathLike,
    voices: Sequence[str] | None = None,
    snrs_db: Sequence[float | None] = DEFAULT_SNRS_DB,
    limit: int | None = None,
    seed: int = 0,
) -> list[Clip]:
    """Speak a split of the natural corpus (``limit``: the first N utterances per kind) with
    its voices (default :data:`~voicereward.corpora.NATURAL_VOICES`) and return the clips,
    each with its kind and word count; ``manifest.csv`` in ``out_dir`` lists them (with the
    ``kind`` and ``words`` columns, so ``eval --manifest`` reads it back the same).

    :raises UserError: for an unknown split; :class:`~voicereward.speech.tts.TTSError` for
        a voice that cannot speak, before anything is written.
    """
    from voicereward.speech import tts

    utterances = first_per_kind(load_natural(split), limit)
    phrases = [tts.SpokenPhrase(u.text, u.sign) for u in utterances]
    manifest = tts.write_synthesized_set(
        phrases, out_dir, voices=voices or NATURAL_VOICES[split], snrs_db=snrs_db, seed=seed
    )
    by_text = {u.text: u for u in utterances}
    evaluation.add_manifest_columns(
        manifest,
        ("kind", "words"),
        lambda text: {"kind": by_text[text].kind, "words": by_text[text].words},
    )
    return evaluation.read_manifest(manifest)


def has_kinds(clips: Sequence[Clip]) -> bool:
    """Whether the clips carry a kind or a word count (a manifest with those columns)."""
    return any(c.kind is not None or c.words is not None for c in clips)


# --- the breakdown -------------------------------------------------------------------------


def _verdict_figures(pairs: Sequence[tuple[Clip, Any]]) -> dict[str, Any]:
    rates = evaluation.harm_rates([f for _, f in pairs], [c.label for c, _ in pairs])
    return {"n": len(pairs), **{key: rates[key] for key in FIGURES[1:]}}


def _no_verdict_figures(pairs: Sequence[tuple[Clip, Any]]) -> dict[str, Any]:
    n = len(pairs)
    answered = sum(f.reward is not None for _, f in pairs)
    strong = sum(f.reward is not None and abs(f.reward) >= NO_VERDICT_LIMIT for _, f in pairs)
    return {
        "n": n,
        "feedback_rate": strong / n if n else None,  # the wrong outcome: a verdict was heard
        "any_reward_rate": answered / n if n else None,  # a reward at all, weak ones too
    }


def _bucket(clip: Clip) -> str:
    return length_bucket(clip.words) if clip.words else NO_KIND


def _one_breakdown(pairs: Sequence[tuple[Clip, Any]]) -> dict[str, Any]:
    verdict = [(c, f) for c, f in pairs if c.label != 0]
    silent = [(c, f) for c, f in pairs if c.label == 0]
    kind = lambda clip: clip.kind or NO_KIND  # noqa: E731
    return {
        "verdict": _verdict_figures(verdict),
        "by_kind": {k: _verdict_figures(g) for k, g in grouped(verdict, kind).items()},
        "by_length": {
            b: _verdict_figures(g) for b, g in grouped(verdict, _bucket, LENGTH_BUCKETS).items()
        },
        "no_verdict": {
            **_no_verdict_figures(silent),
            "by_kind": {k: _no_verdict_figures(g) for k, g in grouped(silent, kind).items()},
        },
    }


def breakdown(clips: Sequence[Clip], feedbacks: Sequence[Any]) -> dict[str, Any]:
    """Per-kind and per-length figures of ``feedbacks`` (anything with a ``reward``), for
    all clips together (``"all"``) and for each condition.

    Verdict clips (label +/-1) get :data:`FIGURES` per kind and per length bucket; the
    no-verdict clips (label 0), kept apart, their ``feedback_rate`` (``|reward| >=``
    :data:`NO_VERDICT_LIMIT`) and ``any_reward_rate``, overall and per kind.
    """
    pairs = list(zip(clips, feedbacks, strict=True))
    result = {"all": _one_breakdown(pairs)}
    for condition, group in grouped(pairs, lambda clip: clip.condition, ("clean",)).items():
        result[condition] = _one_breakdown(group)
    return result


# --- the measurement -----------------------------------------------------------------------


class _Recording:
    """The pipeline under test, keeping each clip's :class:`Feedback` as
    :func:`evaluation.evaluate` asks for it (everything else is the pipeline's own)."""

    def __init__(self, feedback: Any) -> None:
        self._feedback = feedback
        self.heard: dict[str, Any] = {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self._feedback, name)

    def batch(self, paths: Sequence[str], *args: Any, **kwargs: Any) -> list[Any]:
        results = self._feedback.batch(paths, *args, **kwargs)
        self.heard.update(zip(paths, results, strict=True))
        return results


def evaluate_natural(
    feedback: Any,
    clips: Sequence[Clip],
    *,
    runs: int = 1,
    batch_size: int = 8,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """:func:`evaluation.evaluate` on the verdict clips, and :func:`breakdown` of every clip.

    The no-verdict clips (label 0) are heard once, apart, so no figure of the verdict clips
    counts them; with ``runs > 1`` the breakdown is of the last run. The no-verdict clips
    that got feedback join ``mistakes``.

    :raises UserError: no clip gives a verdict (there is no harm to measure).
    """
    verdict = [c for c in clips if c.label != 0]
    silent = [c for c in clips if c.label == 0]
    if not verdict:
        raise UserError(
            f"none of the {len(clips)} clips gives a verdict (label 1 or -1): there is no "
            "wrong sign to measure"
        )
    recording = _Recording(feedback)
    result = evaluation.evaluate(
        recording, verdict, runs=runs, batch_size=batch_size, progress=progress
    )
    heard = [recording.heard[str(c.path)] for c in verdict]
    for start in range(0, len(silent), batch_size):
        chunk = silent[start : start + batch_size]
        heard.extend(feedback.batch([str(c.path) for c in chunk]))
        if progress is not None:
            progress(len(chunk))
    result["breakdown"] = breakdown([*verdict, *silent], heard)
    result["mistakes"] = result.get("mistakes", []) + [
        {
            "path": str(clip.path),
            "text": clip.text,
            "transcript": f.transcript,
            "reward": f.reward,
            "reason": "feedback for an utterance with no verdict",
            "voice": clip.voice,
            "condition": clip.condition,
        }
        for clip, f in zip(silent, heard[len(verdict) :], strict=True)
        if f.reward is not None and abs(f.reward) >= NO_VERDICT_LIMIT
    ]
    return result


# --- the report ----------------------------------------------------------------------------


GROUP_WIDTH = 23


def _cells(fig: dict[str, Any] | None) -> str:
    if not fig or not fig["n"]:
        return " " * GROUP_WIDTH
    return (
        f"{fig['n']:>5}{pct(fig['coverage']):>6}{pct(fig['wrong_sign_rate']):>6}"
        f"{pct(fig['abstain_rate']):>6}"
    )


def format_breakdown(result: dict[str, Any]) -> str:
    """The breakdown of an :func:`evaluate_natural` result as text tables: per kind and per
    length, n / coverage / wrong sign / abstained (% of the group's verdict clips) for all
    conditions and for each; then the no-verdict clips' share that got feedback."""
    table = result["breakdown"]
    groups = list(table)  # "all", then each condition; "all" alone says it for one condition
    groups = groups[1:] if len(groups) == 2 else groups
    head = "".join(f"{g[: GROUP_WIDTH - 2]:>{GROUP_WIDTH}}" for g in groups)
    sub = f"{'n':>5}{'cover':>6}{'wrong':>6}{'abst':>6}" * len(groups)
    lines = []
    for title, section in (("kind", "by_kind"), ("length (words)", "by_length")):
        lines += ["", f"{'verdict clips, ' + title:<24}{head}", f"{'%':<24}{sub}"]
        for name in table["all"][section]:
            cells = "".join(_cells(table[g][section].get(name)) for g in groups)
            lines.append(f"{name:<24}{cells}")
        total = "".join(_cells(table[g]["verdict"]) for g in groups)
        lines.append(f"{'all verdict clips':<24}{total}")
    silent = table["all"]["no_verdict"]
    if silent["n"]:
        shares = ", ".join(
            f"{g} {pct(table[g]['no_verdict']['feedback_rate'])}% of {table[g]['no_verdict']['n']}"
            for g in groups
        )
        lines += [
            "",
            f"no-verdict clips given feedback (|reward| >= {NO_VERDICT_LIMIT}): {shares}",
        ]
        for kind, fig in silent["by_kind"].items():
            lines.append(
                f"  {kind:<22}{fig['n']:>5}  {pct(fig['feedback_rate'])}% given feedback, "
                f"{pct(fig['any_reward_rate'])}% any reward"
            )
    return "\n".join(lines)


def format_report(result: dict[str, Any]) -> str:
    """:func:`evaluation.format_report` (the verdict clips), then :func:`format_breakdown`."""
    return evaluation.format_report(result) + "\n" + format_breakdown(result)
