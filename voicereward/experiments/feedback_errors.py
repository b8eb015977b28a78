"""What feedback errors cost the learner: Consec-VF under trainers that err in known ways.

Each :class:`TrainerCondition` is one trainer: the oracle (exact +/-1), the voice pipeline on
clean speech, at 10 dB SNR, at 10 dB behind the confidence gate (``min_confidence``: it
abstains instead of answering when the recogniser is unsure), and adversarial oracles whose
sign is flipped on 10% and 30% of the feedbacks. Each runs Consec-VF with the chosen
optimizers; the baseline (no feedback) is the reference. Every run counts the feedbacks it
was actually given by sign (``feedback_signs``: right, wrong, zero, none), so the report
shows the errors each trainer made beside what they cost: whether abstaining beats
answering wrongly.

The runs go to one store under their keys (speech conditions and flips included), so the
clean-voice and baseline runs of a paper-matched grid in the same store are reused.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from voicereward.experiments.clips import ClipsNotCached
from voicereward.experiments.grid import grid_keys, plan_grid
from voicereward.experiments.report import (
    consec_vs_baseline,
    runs_line,
    wilson_interval,
    write_json,
    write_markdown,
    write_run_files,
)
from voicereward.experiments.run import run_experiment
from voicereward.experiments.sources import FeedbackSource, build_feedback_source
from voicereward.experiments.store import ResultStore, RunRecord
from voicereward.rl.dqn import DQNConfig

GATE = "calibrated"
"""The confidence gate of the gated condition: the library's default, the calibrated
probability that the sign is right (``voicereward/data/calibrator.json``) against its committed
threshold. Fitted on synthesized clips by ``voicereward calibrate``, not on these runs."""


@dataclass(frozen=True)
class TrainerCondition:
    """One trainer of the comparison.

    :param name: how the report names it
    :param kind: ``oracle``, ``text`` or ``voice``
    :param snr_db: voice: white noise at this SNR (``None``: clean)
    :param min_confidence: voice: the confidence gate (a number, ``"calibrated"``, or
        ``None``: none)
    :param flip_fraction: share of feedbacks with a flipped sign
    """

    name: str
    kind: str
    snr_db: float | None = None
    min_confidence: float | str | None = None
    flip_fraction: float = 0.0

    def source(
        self, compute: bool = True, on_clip: Callable[[int, int], None] | None = None
    ) -> FeedbackSource:
        """This trainer's feedback source (voice clips computed once and cached)."""
        return build_feedback_source(
            self.kind,
            on_clip=on_clip,
            compute=compute,
            snr_db=self.snr_db,
            min_confidence=self.min_confidence,
            flip_fraction=self.flip_fraction,
        )


TRAINER_CONDITIONS = (
    TrainerCondition("oracle (exact +/-1)", "oracle"),
    TrainerCondition("voice, clean", "voice"),
    TrainerCondition("voice, 10 dB SNR", "voice", snr_db=10.0),
    TrainerCondition(
        "voice, 10 dB SNR, calibrated gate", "voice", snr_db=10.0, min_confidence=GATE
    ),
    TrainerCondition("oracle, 10% of signs flipped", "oracle", flip_fraction=0.1),
    TrainerCondition("oracle, 30% of signs flipped", "oracle", flip_fraction=0.3),
)
"""The comparison's trainers (issue 13, item 4)."""

BASELINE = "no feedback (baseline)"


def run_feedback_errors(
    store: ResultStore,
    base: DQNConfig,
    conditions: Sequence[TrainerCondition] = TRAINER_CONDITIONS,
    runs: int = 30,
    episodes: int = 20_000,
    optimizers: Sequence[str] = ("adam", "sgd"),
    eval_split: str = "test",
    workers: int | None = None,
    batch_size: int | None = None,
    compute: bool = True,
    on_condition: Callable[[str], None] | None = None,
    on_progress: Callable[[int, int, int], None] | None = None,
) -> tuple[dict[str, list[RunRecord]], int]:
    """Train (or, with ``compute=False``, only read) the baseline and each trainer's
    Consec-VF runs; return each condition's stored records and how many runs were trained.
    Reading only, a voice trainer whose clips were never computed has no stored runs (an
    empty list), so a partly run comparison still gives a report.

    :param on_condition: called with a condition's name before it runs (progress)
    """
    records: dict[str, list[RunRecord]] = {}
    trained = 0
    baseline = plan_grid(runs, episodes, optimizers, ["none"], "oracle")
    plans = [(BASELINE, baseline, None)] + [
        (c.name, plan_grid(runs, episodes, optimizers, ["consec"], c.kind), c) for c in conditions
    ]
    for name, specs, condition in plans:
        if on_condition is not None:
            on_condition(name)
        try:
            source = (
                build_feedback_source("oracle") if condition is None else condition.source(compute)
            )
        except ClipsNotCached:
            records[name] = []  # its runs are keyed by clip values never computed
            continue
        if compute:
            result = run_experiment(
                specs,
                store,
                base,
                "local",
                workers,
                batch_size,
                source=source,
                on_progress=on_progress,
                eval_split=eval_split,
            )
            records[name], trained = result.records, trained + result.computed
        else:
            records[name] = store.get(grid_keys(specs, base, source.fingerprint, eval_split))
    return records, trained


def summarise_conditions(records: dict[str, list[RunRecord]]) -> list[dict[str, Any]]:
    """Per condition and optimizer: convergence (rate, Wilson interval), Fisher's test against
    the baseline, and the feedbacks given by sign (mean per run and in all)."""
    baseline = {}
    for record in records.get(BASELINE, []):
        baseline.setdefault(record.optimizer, []).append(record.converged)
    rows = []
    for name, runs in records.items():
        by_optimizer: dict[str, list[RunRecord]] = {}
        for record in runs:
            by_optimizer.setdefault(record.optimizer, []).append(record)
        for optimizer, group in by_optimizer.items():
            converged = sum(r.converged for r in group)
            signs = {"right_sign": 0, "wrong_sign": 0, "zero": 0, "none": 0}
            for record in group:
                for sign, count in record.summary.get("feedback_signs", {}).items():
                    signs[sign] += count
            row = {
                "condition": name,
                "optimizer": optimizer,
                "runs": len(group),
                "converged": converged,
                "rate": converged / len(group),
                "ci95": list(wilson_interval(converged, len(group))),
                "feedback_signs": signs,
                "wrong_sign_per_run": signs["wrong_sign"] / len(group),
                "none_per_run": signs["none"] / len(group),
                "given_per_run": float(np.mean([r.summary["feedback_given"] for r in group])),
            }
            reference = baseline.get(optimizer)
            if name != BASELINE and reference:
                row["vs_baseline"] = consec_vs_baseline(
                    (converged, len(group)), (sum(reference), len(reference))
                )
            rows.append(row)
    return rows


def plot_conditions(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Convergence rate (95% Wilson) against the wrong-sign feedbacks per run, one panel per
    optimizer, one labelled point per trainer; the baseline's rate as a band."""
    from voicereward import plots

    optimizers = list(dict.fromkeys(row["optimizer"] for row in rows))
    figure, axes = plots.subplots(1, max(1, len(optimizers)), figsize=(11, 4.5), sharey=True)
    axes = [axes] if len(optimizers) <= 1 else list(axes)
    # no rows (a report of an empty store): one empty panel, not a crash
    for ax, optimizer in zip(axes[: len(optimizers)], optimizers, strict=True):
        group = [row for row in rows if row["optimizer"] == optimizer and row["runs"]]
        for index, row in enumerate(group):
            low, high = row["ci95"]
            if row["condition"] == BASELINE:
                ax.axhspan(low, high, color="tab:gray", alpha=0.15, label="baseline, 95% CI")
                ax.axhline(row["rate"], color="tab:gray", linestyle="--")
                continue
            gated = row["none_per_run"] > 0
            ax.errorbar(
                row["wrong_sign_per_run"],
                row["rate"],
                yerr=[[row["rate"] - low], [high - row["rate"]]],
                marker="s" if gated else "o",
                capsize=3,
                color="tab:green" if gated else "tab:blue",
            )
            ax.annotate(  # labels alternate above and below: neighbouring points overlap
                row["condition"],
                (row["wrong_sign_per_run"], row["rate"]),
                fontsize=7,
                xytext=(4, 5 if index % 2 else -11),
                textcoords="offset points",
            )
        ax.set_title(f"Consec-VF, {optimizer}")
        ax.set_xlabel("wrong-sign feedbacks per run (of 100 feedback episodes)")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("convergence rate (95% Wilson)")
    if optimizers:
        axes[0].legend(loc="lower left", fontsize=8)
    return plots.save(figure, path)


def write_feedback_errors_report(
    records: dict[str, list[RunRecord]],
    out_dir: str | Path,
    context: dict[str, Any],
    missing: int = 0,
) -> Path:
    """Write ``report.md``, ``conditions.json``, ``conditions.png`` (:func:`plot_conditions`)
    and one JSON per run; return the report."""
    out_dir = Path(out_dir)
    write_run_files(
        out_dir,
        (
            (
                f"{index}-{r.optimizer}-{r.feedback}-seed{r.seed}.json",
                r.to_json() | {"condition": name},
            )
            for index, (name, runs) in enumerate(records.items())
            for r in runs
        ),
    )
    rows = summarise_conditions(records)
    write_json(out_dir / "conditions.json", rows)
    plot_conditions(rows, out_dir / "conditions.png")
    table = [
        "| Trainer | optimizer | converged (95% CI) | p vs baseline (one-sided, higher) | "
        "p (one-sided, lower) | feedbacks given per run | wrong sign per run | no feedback "
        "(abstained) per run | wrong-sign feedbacks in all |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        low, high = row["ci95"]
        test = row.get("vs_baseline")
        table.append(
            f"| {row['condition']} | {row['optimizer']} | **{100 * row['rate']:.0f}%** "
            f"{row['converged']}/{row['runs']} ({100 * low:.0f}-{100 * high:.0f}%) | "
            + (f"{test['p_greater']:.3f} | {test['p_less']:.3f}" if test else "- | -")
            + f" | {row['given_per_run']:.1f} | {row['wrong_sign_per_run']:.1f} | "
            f"{row['none_per_run']:.1f} | {row['feedback_signs']['wrong_sign']} |"
        )
    lines = [
        "# What feedback errors cost the learner",
        "",
        "Consec-VF (100 feedbacks in the first 100 episodes) with trainers that err in known "
        "ways, beside the baseline without feedback. A feedback has the wrong sign when it is "
        "negative although the table was balanced, or positive although it was not; 'no "
        "feedback' is a feedback episode where the trainer gave nothing (not understood, or "
        "gated).",
        "",
        *[f"- {k}: {v}" for k, v in context.items()],
        runs_line(sum(len(r) for r in records.values()), missing),
        *(
            [f"- **not run yet**: {', '.join(name for name, r in records.items() if not r)}"]
            if any(not r for r in records.values())
            else []
        ),
        "",
        *table,
        "",
        "p: Fisher's exact test of the trainer's Consec-VF runs against the baseline runs of "
        "the same optimizer (one-sided each way). Per-run summaries: `runs/` (the condition "
        "in `condition`, the counts in `summary.feedback_signs`); all rows: `conditions.json`; "
        "figure (convergence against wrong-sign feedbacks per run): `conditions.png`.",
        "",
    ]
    return write_markdown(out_dir, lines)
