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
The advice study's cells (a person who gives corrections) are tested against the same learner
with evaluative feedback alone: the ratio of the medians of feedbacks to convergence and a
one-sided Mann-Whitney U test that advice needs fewer (a run that never converged ranked
last, tied with the others that never did); the sanity cell (corrections pointing away from
the right action) one-sided the other way, that it needs more.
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
    credit = {"right": 0.0, "wrong": 0.0, "none": 0.0}
    for r in records:
        for k, v in (r.summary.get("advice_credit") or {}).items():
            credit[k] += v
    total_credit = sum(credit.values())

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
        "correction_share": cell.correction_share,
        "advice_adversarial": cell.advice_adversarial,
        "advice": cell.advice_label(),
        "advice_credit_share": {k: v / total_credit for k, v in credit.items()}
        if total_credit
        else None,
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


def rank_test(
    treated: Sequence[float | None], baseline: Sequence[float | None], alternative: str = "less"
) -> float:
    """One-sided Mann-Whitney U p-value that ``treated`` needs fewer steps (``"less"``; or
    more: ``"greater"``); None, never converged, ranks last."""
    from scipy.stats import mannwhitneyu

    big = 1e12
    a = [big if v is None else v for v in treated]
    b = [big if v is None else v for v in baseline]
    if not a or not b:
        return float("nan")
    return float(mannwhitneyu(a, b, alternative=alternative).pvalue)


ADVICE_TARGET_RATIO = 0.5
ADVICE_TARGET_P = 0.01
"""Issue 30's target: with advice, the median feedbacks to convergence <= half of evaluative
feedback alone's, one-sided Mann-Whitney p < 0.01 (``eval/results/teach-advice/README.md``)."""


def _advice_test(row: dict[str, Any], base: dict[str, Any]) -> dict[str, Any]:
    """A cell with corrections against the same learner with evaluative feedback alone."""
    median, baseline = row["feedbacks_to_convergence"][1], base["feedbacks_to_convergence"][1]
    ratio = None if median is None or baseline is None else median / baseline
    test: dict[str, Any] = {"cell": row["cell"], "against": base["cell"]}
    test["median_feedbacks_ratio"] = ratio
    if row["advice_adversarial"]:
        test["mann_whitney_p_more_feedbacks"] = rank_test(
            row["feedbacks_raw"], base["feedbacks_raw"], "greater"
        )
        test["fisher_p_fewer_reached"] = fisher_more_reached(base, row)
        return test
    p = rank_test(row["feedbacks_raw"], base["feedbacks_raw"])
    test["mann_whitney_p_fewer_feedbacks"] = p
    test["fisher_p_reached"] = fisher_more_reached(row, base)
    test["target_met"] = ratio is not None and ratio <= ADVICE_TARGET_RATIO and p < ADVICE_TARGET_P
    return test


def fisher_more_reached(a: dict[str, Any], b: dict[str, Any], key: str = "reached") -> float:
    """One-sided Fisher's exact p-value that summary row ``a`` has more runs with ``key``
    (converged within the budget) than row ``b``."""
    from scipy.stats import fisher_exact

    table = [[a[key], a["runs"] - a[key]], [b[key], b["runs"] - b[key]]]
    return float(fisher_exact(table, alternative="greater").pvalue)


def compare(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The study's tests (see the module's docstring)."""
    tests = []

    def key(r: dict[str, Any], share: float | None = None, adversarial: bool | None = None):
        return (
            r["learner"],
            r["mode"],
            r["trainer"],
            r["optimizer"],
            r["nuisance"],
            r.get("correction_share", 0.0) if share is None else share,
            r.get("advice_adversarial", False) if adversarial is None else adversarial,
        )

    by_cell = {key(r): r for r in rows}
    for row in rows:
        if row["runs"] == 0:
            continue
        if row.get("correction_share") or row.get("advice_adversarial"):
            base = by_cell.get(key(row, 0.0, False))
            if base and base["runs"]:
                tests.append(_advice_test(row, base))
            continue
        if row["mode"] == "none" and row["learner"] != "dqn":
            paper = by_cell.get(
                ("dqn", "none", row["trainer"], "adam", row["nuisance"], 0.0, False)
            )
            if paper and paper["runs"]:
                tests.append(
                    {
                        "cell": row["cell"],
                        "against": paper["cell"],
                        "fisher_p_reached": fisher_more_reached(row, paper),
                    }
                )
        if row["mode"] != "none" and row["trainer"] != NONE_TRAINER:
            base = by_cell.get(
                ("dqn", row["mode"], NONE_TRAINER, row["optimizer"], row["nuisance"], 0.0, False)
            )
            if base and base["runs"]:
                median, baseline = row["steps_to_convergence"][1], base["steps_to_convergence"][1]
                ratio = None if median is None or baseline is None else median / baseline
                tests.append(
                    {
                        "cell": row["cell"],
                        "against": base["cell"],
                        "median_steps_ratio": ratio,
                        "mann_whitney_p_fewer_steps": rank_test(
                            row["steps_raw"], base["steps_raw"]
                        ),
                        "fisher_p_reached": fisher_more_reached(row, base),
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
        label = f"{row['learner']}, {_who(row)}, nuisance {row['nuisance']:g}"
        axes.step(x, share, where="post", label=label)
    axes.set_xlabel("feedbacks spoken")
    axes.set_ylabel("share of runs converged (every state >= 95%)")
    axes.set_ylim(0, 1.02)
    axes.set_title("reward='none': the person is the only teacher")
    axes.legend(fontsize=7, loc="lower right")
    return plots.save(figure, path, dpi=120)


def _who(row: dict[str, Any]) -> str:
    """The trainer, with the advice they give (if any)."""
    advice = row.get("advice")
    return f"{row['trainer']}, {advice}" if advice else row["trainer"]


def write_teach_report(
    records: dict[TeachCell, list[RunRecord]],
    out_dir: Path,
    context: dict[str, str],
    runs: int,
    title: str = "Teaching study: what the trainer's feedback buys",
) -> Path:
    """Write ``report.md``, ``summary.json`` and ``reached.png`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = [summarise_cell(cell, recs) for cell, recs in records.items()]
    tests = compare(rows)
    write_json(out_dir / "summary.json", {"context": context, "cells": rows, "tests": tests})
    plot_reached(rows, out_dir / "reached.png")
    missing = runs * len(rows) - sum(r["runs"] for r in rows)
    lines = [f"# {title}", ""]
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
            f"| {r['learner']} | {r['mode']} | {_who(r)} | {r['optimizer']} | "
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
            lines.append(f"- {r['learner']}, {_who(r)}, nuisance {r['nuisance']:g}: {shares}")
    credited = [r for r in rows if r.get("advice_credit_share")]
    if credited:
        lines += ["", "## Where the advice's credit went (harm apart from misses)", ""]
        lines += [
            "Credit of the corrections, summed over the cell's runs: to steps whose right "
            "action the advice named (right), excluded (wrong: harm, e.g. advice read "
            "relative to the step before the one meant) or said nothing about (none: a miss).",
            "",
        ]
        for r in credited:
            share = r["advice_credit_share"]
            lines.append(
                f"- {r['learner']}, {_who(r)}: right {100 * share['right']:.1f}%, wrong "
                f"{100 * share['wrong']:.1f}%, none {100 * share['none']:.1f}%"
            )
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
