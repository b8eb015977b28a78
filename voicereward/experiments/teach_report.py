"""The teaching study's report: what feedback buys, cell by cell, with intervals and tests.

For every cell (:class:`~voicereward.experiments.teach.TeachCell`): the share of runs that
reached the paper's criterion (every state >= 95% optimal on the graded images) within the
cell's budget (its first converged evaluation) and the share still converged at the end, both
with 95% Wilson intervals; the spoken feedbacks and environment steps to convergence (median
and quartiles over *all* runs, a run that never converged counting as more than any that did,
so that a median is only a number when at least half the runs converged); what the pipeline
dropped; the person's consistency as policy shaping estimated it; the training time per run.

Tests: with the person as the only teacher, each learner against the paper's DQN (``r + f``)
with the same trainer and budget (Fisher's exact test on the converged shares); with Table 1's
reward, each feedback learner against the baseline of its optimizer (one-sided Mann-Whitney U
on the steps to convergence, a run that never converged ranked last; and Fisher's test).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from voicereward.experiments.report import wilson_interval, write_json, write_markdown
from voicereward.experiments.store import RunRecord
from voicereward.experiments.teach import NONE_TRAINER, TeachCell


def _quartiles(values: Sequence[float]) -> tuple[float, float, float]:
    """Median and quartiles; ``inf`` stands for a run that never converged."""
    if not values:
        return (float("nan"),) * 3
    array = np.sort(np.asarray(values, dtype=float))
    return tuple(float(np.quantile(array, q, method="inverted_cdf")) for q in (0.25, 0.5, 0.75))


def summarise_cell(cell: TeachCell, records: Sequence[RunRecord]) -> dict[str, Any]:
    """One cell's figures (JSON-ready; ``inf`` written as None)."""
    n = len(records)
    reached = [r for r in records if r.summary["first_converged_feedbacks"] is not None]
    final = sum(r.converged for r in records)
    feedbacks = [
        r.summary["first_converged_feedbacks"] if r in reached else float("inf") for r in records
    ]
    steps = [r.summary["first_converged_steps"] if r in reached else float("inf") for r in records]
    consistency = [
        r.summary["consistency_estimate"]
        for r in records
        if r.summary.get("consistency_estimate") is not None
    ]
    spoken = sum(r.summary["spoken"] for r in records)
    dropped = sum(r.summary["not_understood"] for r in records)

    def finite(values: tuple[float, ...]) -> list[float | None]:
        return [v if np.isfinite(v) else None for v in values]

    return {
        "cell": cell.name,
        "learner": cell.learner,
        "mode": cell.mode,
        "trainer": cell.trainer,
        "optimizer": cell.optimizer,
        "budget": cell.budget,
        "nuisance": cell.nuisance,
        "runs": n,
        "reached": len(reached),
        "reached_interval": wilson_interval(len(reached), n) if n else None,
        "converged_at_end": final,
        "final_interval": wilson_interval(final, n) if n else None,
        "feedbacks_to_convergence": finite(_quartiles(feedbacks)),
        "steps_to_convergence": finite(_quartiles(steps)),
        "steps_raw": [None if not np.isfinite(s) else s for s in steps],
        "feedbacks_raw": [None if not np.isfinite(f) else f for f in feedbacks],
        "reached_within": {
            str(b): sum(f <= b for f in feedbacks) for b in (50, 100, 150, 250) if b <= cell.budget
        },
        "not_understood_share": dropped / spoken if spoken else None,
        "consistency_estimate": float(np.mean(consistency)) if consistency else None,
        "median_seconds": float(np.median([r.summary["seconds"] for r in records]))
        if records
        else None,
    }


def _rank_test(treated: Sequence[float | None], baseline: Sequence[float | None]) -> float:
    """One-sided Mann-Whitney U p-value that ``treated`` needs fewer steps (None: never)."""
    from scipy.stats import mannwhitneyu

    big = 1e12
    a = [big if v is None else v for v in treated]
    b = [big if v is None else v for v in baseline]
    if not a or not b:
        return float("nan")
    return float(mannwhitneyu(a, b, alternative="less").pvalue)


def _fisher(a: dict[str, Any], b: dict[str, Any], key: str = "reached") -> float:
    from scipy.stats import fisher_exact

    table = [[a[key], a["runs"] - a[key]], [b[key], b["runs"] - b[key]]]
    return float(fisher_exact(table, alternative="greater").pvalue)


def compare(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The study's tests (see the module's docstring)."""
    tests = []
    by_cell = {
        (r["learner"], r["mode"], r["trainer"], r["optimizer"], r["nuisance"]): r for r in rows
    }
    for row in rows:
        if row["runs"] == 0:
            continue
        if row["mode"] == "none" and row["learner"] != "dqn":
            paper = by_cell.get(("dqn", "none", row["trainer"], "adam", row["nuisance"]))
            if paper and paper["runs"]:
                tests.append(
                    {
                        "cell": row["cell"],
                        "against": paper["cell"],
                        "fisher_p_reached": _fisher(row, paper),
                    }
                )
        if row["mode"] != "none" and row["trainer"] != NONE_TRAINER:
            base = by_cell.get(
                ("dqn", row["mode"], NONE_TRAINER, row["optimizer"], row["nuisance"])
            )
            if base and base["runs"]:
                median, baseline = row["steps_to_convergence"][1], base["steps_to_convergence"][1]
                ratio = None if median is None or baseline is None else median / baseline
                tests.append(
                    {
                        "cell": row["cell"],
                        "against": base["cell"],
                        "median_steps_ratio": ratio,
                        "mann_whitney_p_fewer_steps": _rank_test(
                            row["steps_raw"], base["steps_raw"]
                        ),
                        "fisher_p_reached": _fisher(row, base),
                    }
                )
    return tests


def _share(k: int, n: int, interval: Any) -> str:
    if not n:
        return "-"
    low, high = interval
    return f"{k}/{n} = {100 * k / n:.0f}% ({100 * low:.0f}-{100 * high:.0f}%)"


def _median(values: list[float | None], budget: int | None = None) -> str:
    q1, median, q3 = values
    if median is None:
        return "not reached by half" if budget is None else f"> {budget} (not reached by half)"

    def f(v: float | None) -> str:
        return "never" if v is None else f"{v:.0f}"

    return f"{f(median)} [{f(q1)}, {f(q3)}]"


def plot_reached(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """The share of runs converged against the feedbacks spoken, one line per cell (the
    person as the only teacher)."""
    from voicereward import plots

    figure, axes = plots.subplots(figsize=(8, 4.5))
    for row in rows:
        if row["mode"] != "none" or not row["runs"]:
            continue
        x = np.arange(0, row["budget"] + 1)
        reached = np.array([f for f in row["feedbacks_raw"] if f is not None])
        share = [(reached <= v).sum() / row["runs"] for v in x]
        label = f"{row['learner']}, {row['trainer']}, nuisance {row['nuisance']:g}"
        axes.step(x, share, where="post", label=label)
    axes.set_xlabel("feedbacks spoken")
    axes.set_ylabel("share of runs converged (every state >= 95%)")
    axes.set_ylim(0, 1.02)
    axes.set_title("reward='none': the person is the only teacher")
    axes.legend(fontsize=7, loc="lower right")
    return plots.save(figure, path, dpi=120)


def write_teach_report(
    records: dict[TeachCell, list[RunRecord]], out_dir: Path, context: dict[str, str], runs: int
) -> Path:
    """Write ``report.md``, ``summary.json`` and ``reached.png`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = [summarise_cell(cell, recs) for cell, recs in records.items()]
    tests = compare(rows)
    write_json(out_dir / "summary.json", {"context": context, "cells": rows, "tests": tests})
    plot_reached(rows, out_dir / "reached.png")
    missing = runs * len(rows) - sum(r["runs"] for r in rows)
    lines = ["# Teaching study: what the trainer's feedback buys", ""]
    lines += [f"- {k}: {v}" for k, v in context.items()]
    lines += [
        f"- runs in this report: {sum(r['runs'] for r in rows)}"
        + (f" (**{missing} missing**)" if missing else ""),
        "",
    ]
    lines += [
        "| learner | reward | trainer | opt. | budget | nuisance | reached within budget "
        "(95% CI) | converged at end | feedbacks to conv. median [Q1, Q3] | env. steps to "
        "conv. | dropped | C est. | s/run |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        consistency = (
            "-" if r["consistency_estimate"] is None else f"{r['consistency_estimate']:.2f}"
        )
        dropped = (
            "-" if r["not_understood_share"] is None else f"{100 * r['not_understood_share']:.0f}%"
        )
        seconds = "-" if r["median_seconds"] is None else f"{r['median_seconds']:.1f}"
        lines.append(
            f"| {r['learner']} | {r['mode']} | {r['trainer']} | {r['optimizer']} | "
            f"{r['budget']} | {r['nuisance']:g} | "
            f"{_share(r['reached'], r['runs'], r['reached_interval'])} | "
            f"{_share(r['converged_at_end'], r['runs'], r['final_interval'])} | "
            f"{_median(r['feedbacks_to_convergence'], r['budget'])} | "
            f"{_median(r['steps_to_convergence'])} | {dropped} | {consistency} | {seconds} |"
        )
    lines += ["", "## Reached within a budget (the person as the only teacher)", ""]
    for r in rows:
        if r["mode"] == "none" and r["runs"]:
            shares = ", ".join(
                f"{k} feedbacks: {v}/{r['runs']} = {100 * v / r['runs']:.0f}% "
                f"({100 * wilson_interval(v, r['runs'])[0]:.0f}-"
                f"{100 * wilson_interval(v, r['runs'])[1]:.0f}%)"
                for k, v in r["reached_within"].items()
            )
            lines.append(f"- {r['learner']}, {r['trainer']}, nuisance {r['nuisance']:g}: {shares}")
    lines += ["", "## Tests", ""]
    for t in tests:
        parts = [
            f"{k} {v:.2g}" if isinstance(v, float) else f"{k} {v}"
            for k, v in t.items()
            if k not in ("cell", "against")
        ]
        lines.append(f"- {t['cell']} vs {t['against']}: " + ", ".join(parts))
    lines += ["", "![share converged against feedbacks](reached.png)", ""]
    return write_markdown(out_dir, lines)
