"""The experiment's report: our Tables 4 and 5 beside the paper's, the test, Figure 3.

From the stored runs of a grid it writes, into one folder:

- ``report.md``: per setting (optimizer x feedback) the runs that converged to the optimal
  policy, the rate with its 95% Wilson interval, and the paper's rate; per optimizer a
  one-sided Fisher exact test of "Consec-VF converges more often than the baseline" (the
  same test applied to the paper's own counts, for scale); and a plain verdict on the paper's
  claim "Consec-VF beats the baseline for every optimizer";
- ``loss_<optimizer>_<feedback>.png`` (one per setting: mean training loss over runs with the
  interquartile band, smoothed over episodes) and ``loss_<optimizer>.png`` (the settings of
  an optimizer overlaid, like the paper's Figure 3);
- ``runs/<optimizer>-<feedback>-seed<N>.json``: every run's summary;
- ``settings.json``: the headline numbers, as ``voicereward experiment --json`` prints them.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from voicereward.experiments.store import RunRecord

PAPER_PERCENT: dict[tuple[str, str], int] = {
    ("sgd", "none"): 80,
    ("sgd", "consec"): 86,
    ("sgd", "prdc"): 80,
    ("adam", "none"): 73,
    ("adam", "consec"): 96,
    ("adam", "prdc"): 60,
    ("adagrad", "none"): 43,
    ("adagrad", "consec"): 56,
    ("adadelta", "none"): 63,
    ("adadelta", "consec"): 76,
}
"""Optimal-policy convergence rates printed in Tables 4 and 5 (30 runs each)."""

PAPER_OPTIMIZERS = ("sgd", "adam", "adagrad", "adadelta")
PAPER_RUNS = 30
FEEDBACK_NAMES = {"none": "Baseline", "consec": "Consec-VF", "prdc": "Prdc-VF"}
SIGNIFICANCE = 0.05


def paper_converged(percent: int, runs: int = PAPER_RUNS) -> int:
    """The run count behind a printed rate: the paper truncates (29/30 = 96.7% -> "96%")."""
    return next(k for k in range(runs + 1) if int(100 * k / runs) == percent)


def wilson_interval(converged: int, runs: int) -> tuple[float, float]:
    """95% Wilson score interval of a convergence rate (scipy's binomtest)."""
    from scipy.stats import binomtest

    interval = binomtest(converged, runs).proportion_ci(0.95, method="wilson")
    return float(interval.low), float(interval.high)


def consec_vs_baseline(consec: tuple[int, int], baseline: tuple[int, int]) -> dict[str, float]:
    """Fisher's exact test on (converged, runs) of Consec-VF and of the baseline.

    :return: ``p_greater`` (one-sided: Consec-VF converges more often, the paper's claim),
        ``p_less`` (one-sided, the opposite) and ``p_two_sided``
    """
    from scipy.stats import fisher_exact

    table = [[consec[0], consec[1] - consec[0]], [baseline[0], baseline[1] - baseline[0]]]
    return {
        "p_greater": float(fisher_exact(table, alternative="greater").pvalue),
        "p_less": float(fisher_exact(table, alternative="less").pvalue),
        "p_two_sided": float(fisher_exact(table).pvalue),
    }


@dataclass
class SettingSummary:
    """One cell of Tables 4 and 5, ours beside the paper's."""

    optimizer: str
    feedback: str
    runs: int
    converged: int
    rate: float
    ci95: tuple[float, float]
    paper_rate: float | None
    mean_state_accuracy: dict[str, float]
    mean_feedback_given: float
    mean_steps: float

    def to_json(self) -> dict[str, Any]:
        """JSON-ready (``ci95`` as a list)."""
        return asdict(self) | {"ci95": list(self.ci95)}


def summarise(records: Sequence[RunRecord]) -> list[SettingSummary]:
    """Per-setting counts, rates and intervals, in the paper's table order."""
    by_setting: dict[tuple[str, str], list[RunRecord]] = {}
    for record in records:
        by_setting.setdefault((record.optimizer, record.feedback), []).append(record)
    order = list(PAPER_PERCENT)
    summaries = []
    for setting in sorted(by_setting, key=lambda s: order.index(s) if s in order else len(order)):
        runs = by_setting[setting]
        converged = sum(r.converged for r in runs)
        states = runs[0].summary["per_state_accuracy"]
        percent = PAPER_PERCENT.get(setting)
        summaries.append(
            SettingSummary(
                optimizer=setting[0],
                feedback=setting[1],
                runs=len(runs),
                converged=converged,
                rate=converged / len(runs),
                ci95=wilson_interval(converged, len(runs)),
                paper_rate=None if percent is None else percent / 100,
                mean_state_accuracy={
                    s: float(np.mean([r.summary["per_state_accuracy"][s] for r in runs]))
                    for s in states
                },
                mean_feedback_given=float(np.mean([r.summary["feedback_given"] for r in runs])),
                mean_steps=float(np.mean([r.summary["steps"] for r in runs])),
            )
        )
    return summaries


SENSITIVITY_THRESHOLDS = (0.80, 0.85, 0.90, 0.95, 0.99)
"""Convergence thresholds of the report's sensitivity table (the definition's 95% among them)."""


def converged_at_thresholds(
    records: Sequence[RunRecord], thresholds: Sequence[float] = SENSITIVITY_THRESHOLDS
) -> dict[tuple[str, str], list[int]]:
    """Per setting, how many runs would count as converged at each threshold: the worst
    state's accuracy (on the split the records were judged on) compared with the threshold,
    nothing retrained."""
    counts: dict[tuple[str, str], list[int]] = {}
    for record in records:
        worst = min(record.summary["per_state_accuracy"].values())
        row = counts.setdefault((record.optimizer, record.feedback), [0] * len(thresholds))
        for index, threshold in enumerate(thresholds):
            row[index] += worst >= threshold
    return counts


def compare_consec(summaries: Sequence[SettingSummary]) -> list[dict[str, Any]]:
    """Per optimizer with both settings: Consec-VF vs baseline, ours and the paper's."""
    cells = {(s.optimizer, s.feedback): s for s in summaries}
    rows = []
    for (optimizer, feedback), consec in cells.items():
        baseline = cells.get((optimizer, "none"))
        if feedback != "consec" or baseline is None:
            continue
        ours = consec_vs_baseline(
            (consec.converged, consec.runs), (baseline.converged, baseline.runs)
        )
        paper = consec_vs_baseline(
            (paper_converged(PAPER_PERCENT[(optimizer, "consec")]), PAPER_RUNS),
            (paper_converged(PAPER_PERCENT[(optimizer, "none")]), PAPER_RUNS),
        )
        rows.append(
            {
                "optimizer": optimizer,
                "consec": consec.rate,
                "baseline": baseline.rate,
                "difference": consec.rate - baseline.rate,
                "p_greater": ours["p_greater"],
                "p_less": ours["p_less"],
                "p_two_sided": ours["p_two_sided"],
                "paper_p_greater": paper["p_greater"],
                "verdict": _verdict(consec.rate - baseline.rate, ours),
            }
        )
    return rows


def _verdict(difference: float, p_values: dict[str, float]) -> str:
    if difference > 0:
        significant = p_values["p_greater"] < SIGNIFICANCE
        return "Consec-VF better (significant)" if significant else "Consec-VF higher, n.s."
    if difference < 0 and p_values["p_less"] < SIGNIFICANCE:
        return "Consec-VF worse (significant)"
    return "Consec-VF lower, n.s." if difference < 0 else "no difference"


def claim_verdict(comparisons: Sequence[dict[str, Any]]) -> str:
    """Our answer to "Consec-VF beats the baseline for every optimizer".

    *Confirmed* only if Consec-VF converges significantly more often (one-sided Fisher
    p < 0.05) with every optimizer tested; *refuted* if it converges significantly less often
    with some optimizer; otherwise *not confirmed*, saying where the evidence falls short.
    """
    if not comparisons:
        return "not tested: the grid has no optimizer with both Consec-VF and the baseline"
    tested = ", ".join(c["optimizer"] for c in comparisons)
    worse = [c["optimizer"] for c in comparisons if c["verdict"].endswith("worse (significant)")]
    better = [c["optimizer"] for c in comparisons if c["verdict"].endswith("better (significant)")]
    if worse:
        return (
            f"**refuted**: Consec-VF converged significantly less often than the baseline with "
            f"{', '.join(worse)} (optimizers tested: {tested})"
        )
    if len(better) == len(comparisons):
        untested = [o for o in PAPER_OPTIMIZERS if o not in {c["optimizer"] for c in comparisons}]
        if untested:
            return (
                f"**confirmed for {tested} only**: Consec-VF converged significantly more often "
                f"than the baseline there; {', '.join(untested)} not run, so the claim for "
                "every optimizer stays untested"
            )
        return (
            f"**confirmed**: Consec-VF converged significantly more often than the baseline "
            f"with every optimizer ({tested})"
        )
    short = [
        f"{c['optimizer']} ({c['verdict']})" for c in comparisons if c["optimizer"] not in better
    ]
    return (
        f"**not confirmed**: Consec-VF was not significantly better (one-sided Fisher "
        f"p >= {SIGNIFICANCE}) with {', '.join(short)} (optimizers tested: {tested})"
    )


# --- figures ---------------------------------------------------------------------------------


def smoothed(losses: np.ndarray, window: int) -> np.ndarray:
    """Moving average over episodes, ignoring NaN episodes; same length as the curve."""
    finite = np.isfinite(losses)
    kernel = np.ones(window)
    sums = np.convolve(np.where(finite, losses, 0.0), kernel, mode="full")[: len(losses)]
    counts = np.convolve(finite, kernel, mode="full")[: len(losses)]
    return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def _setting_curves(records: Sequence[RunRecord], window: int) -> np.ndarray:
    length = min(len(r.episode_losses) for r in records)
    return np.stack([smoothed(r.episode_losses[:length].astype(float), window) for r in records])


def plot_losses(records: Sequence[RunRecord], out_dir: Path) -> list[Path]:
    """One loss figure per setting and one per optimizer (settings overlaid)."""
    from voicereward import plots

    by_setting: dict[tuple[str, str], list[RunRecord]] = {}
    for record in records:
        by_setting.setdefault((record.optimizer, record.feedback), []).append(record)
    colours = {"none": "tab:blue", "consec": "tab:green", "prdc": "tab:red"}
    paths, overlays = [], {}
    for (optimizer, feedback), runs in by_setting.items():
        window = max(1, len(runs[0].episode_losses) // 200)
        curves = _setting_curves(runs, window)
        episodes = np.arange(1, curves.shape[1] + 1)
        with warnings.catch_warnings():  # episodes without any loss (none trained) stay NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(curves, axis=0)
            low, high = np.nanpercentile(curves, [25, 75], axis=0)
        converged = sum(r.converged for r in runs)
        label = f"{FEEDBACK_NAMES.get(feedback, feedback)} ({converged}/{len(runs)} converged)"
        overlays.setdefault(optimizer, []).append((feedback, episodes, mean, low, high, label))
        figure, axes = plots.subplots(figsize=(8, 3.5))
        _draw(axes, episodes, mean, low, high, colours.get(feedback, "tab:gray"), label)
        axes.set_title(
            f"{optimizer}, {FEEDBACK_NAMES.get(feedback, feedback)}: training loss over "
            f"{len(runs)} runs (mean, interquartile band; {window}-episode average)"
        )
        paths.append(plots.save(figure, out_dir / f"loss_{optimizer}_{feedback}.png"))
    for optimizer, lines in overlays.items():
        figure, axes = plots.subplots(figsize=(8, 3.5))
        for feedback, episodes, mean, low, high, label in lines:
            _draw(axes, episodes, mean, low, high, colours.get(feedback, "tab:gray"), label)
        axes.set_title(f"{optimizer}: training loss by feedback model (cf. the paper's Figure 3)")
        paths.append(plots.save(figure, out_dir / f"loss_{optimizer}.png"))
    return paths


def _draw(axes, episodes, mean, low, high, colour, label) -> None:
    axes.fill_between(episodes, low, high, color=colour, alpha=0.2, linewidth=0)
    axes.plot(episodes, mean, color=colour, linewidth=1.2, label=label)
    axes.set_yscale("log")
    axes.set_xlabel("episode")
    axes.set_ylabel("training loss (MSE)")
    axes.legend(loc="upper right")


# --- the report ------------------------------------------------------------------------------


# What every report folder holds (this report's, the sweep's, the feedback-error study's):
# one JSON per run under runs/, JSON tables, and report.md with a count of its runs.


def write_json(path: Path, payload: Any) -> None:
    """``payload`` as indented JSON with a final newline (a file of a report folder)."""
    path.write_text(json.dumps(payload, indent=1) + "\n")


def write_run_files(out_dir: Path, runs: Iterable[tuple[str, dict[str, Any]]]) -> None:
    """One JSON file per run in ``out_dir/runs/`` (created with ``out_dir`` if missing).

    :param runs: (file name, the run's JSON) pairs
    """
    folder = out_dir / "runs"
    folder.mkdir(parents=True, exist_ok=True)
    for name, payload in runs:
        write_json(folder / name, payload)


def runs_line(runs: int, missing: int, what: str = "runs") -> str:
    """A report header's line with the runs it holds, and how many are missing (partial)."""
    return f"- {what} in this report: {runs}" + (f" (**{missing} missing**)" if missing else "")


def write_markdown(out_dir: Path, lines: Sequence[str]) -> Path:
    """Write ``out_dir/report.md`` from its lines; return its path."""
    path = out_dir / "report.md"
    path.write_text("\n".join(lines))
    return path


def _percent(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.0f}%"


def _p(value: float) -> str:
    return f"{value:.3f}" if value >= 0.001 else f"{value:.1e}"


def _table(
    summaries: Sequence[SettingSummary], optimizers: Sequence[str], feedbacks: Sequence[str]
) -> list[str]:
    """A markdown table: one row per optimizer (settings not run say so)."""
    cells = {(s.optimizer, s.feedback): s for s in summaries}
    header = ["Optimizer"]
    for feedback in feedbacks:
        header += [f"{FEEDBACK_NAMES[feedback]}: ours (95% CI)", "paper"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for optimizer in optimizers:
        row = [optimizer]
        for feedback in feedbacks:
            cell = cells.get((optimizer, feedback))
            if cell is None:
                paper = PAPER_PERCENT.get((optimizer, feedback))
                row += ["not run", "-" if paper is None else f"{paper}%"]
                continue
            low, high = cell.ci95
            row += [
                f"**{_percent(cell.rate)}** {cell.converged}/{cell.runs} "
                f"({100 * low:.0f}-{100 * high:.0f}%)",
                _percent(cell.paper_rate),
            ]
        lines.append("| " + " | ".join(row) + " |")
    return lines


def write_report(
    records: Sequence[RunRecord],
    out_dir: str | Path,
    context: dict[str, Any],
    missing: int = 0,
) -> Path:
    """Write ``report.md``, the figures, per-run JSON and ``settings.json``; return the report.

    :param records: the grid's stored runs
    :param out_dir: the report folder
    :param context: what the report states about how it was made (episodes, trainer, ...)
    :param missing: runs of the grid not in the store (a partial report says so)
    """
    out_dir = Path(out_dir)
    write_run_files(
        out_dir,
        ((f"{r.optimizer}-{r.feedback}-seed{r.seed}.json", r.to_json()) for r in records),
    )
    summaries = summarise(records)
    comparisons = compare_consec(summaries)
    sensitivity = converged_at_thresholds(records)
    write_json(out_dir / "settings.json", settings_json(summaries))
    figures = plot_losses(records, out_dir) if records else []
    code = sorted({r.code_fingerprint[:12] for r in records})

    lines = [
        "# Reproduction of the paper's section 4.2 (Tables 4 and 5, Figure 3)",
        "",
        "Optimal-policy convergence: after training, the greedy policy takes the optimal "
        f"action on at least {context.get('threshold', 0.95):.0%} of the "
        + ("training" if context.get("eval_split") == "train" else "held-out")
        + " images of every one of the 5 states.",
        "",
        *[f"- {k}: {v}" for k, v in context.items() if k not in ("threshold", "eval_split")],
        runs_line(len(records), missing),
        f"- training code fingerprint(s): {', '.join(code) or '-'}",
        "",
        "## Table 4: baseline, Consec-VF and Prdc-VF (SGD, Adam)",
        "",
        *_table(summaries, ("sgd", "adam"), FEEDBACK_NAMES),
        "",
        "## Table 5: baseline and Consec-VF, four optimizers",
        "",
        *_table(summaries, PAPER_OPTIMIZERS, ("none", "consec")),
        "",
        "Cells: our rate, converged/runs, 95% Wilson interval | the paper's printed rate.",
        "",
        "## Consec-VF vs baseline: Fisher's exact test per optimizer",
        "",
        "| Optimizer | Consec-VF | Baseline | difference | p (one-sided, Consec-VF > "
        "baseline) | p (two-sided) | paper's own counts: p (one-sided) | ours |",
        "|---|---|---|---|---|---|---|---|",
        *[
            f"| {c['optimizer']} | {_percent(c['consec'])} | {_percent(c['baseline'])} | "
            f"{100 * c['difference']:+.0f} pts | {_p(c['p_greater'])} | {_p(c['p_two_sided'])} "
            f"| {_p(c['paper_p_greater'])} | {c['verdict']} |"
            for c in comparisons
        ],
        "",
        "The paper's counts are those behind its printed rates (e.g. 96% = 29/30; it "
        "truncates), 30 runs each.",
        "",
        "## The paper's claim",
        "",
        f'"Consec-VF beats the baseline for every optimizer": {claim_verdict(comparisons)}.',
        "",
        "## Sensitivity to the convergence threshold",
        "",
        "Runs that would count as converged if the threshold (share of each state's images "
        "with the optimal action, on the split above) were another value; same trained "
        "networks.",
        "",
        "| Setting | runs | " + " | ".join(f"{t:.0%}" for t in SENSITIVITY_THRESHOLDS) + " |",
        "|---|---|" + "---|" * len(SENSITIVITY_THRESHOLDS),
        *[
            f"| {s.optimizer} {FEEDBACK_NAMES.get(s.feedback, s.feedback)} | {s.runs} | "
            + " | ".join(str(n) for n in sensitivity[(s.optimizer, s.feedback)])
            + " |"
            for s in summaries
        ],
        "",
        "## Per-state accuracy (mean over runs, on the split above) and feedback",
        "",
        "| Setting | "
        + " | ".join(summaries[0].mean_state_accuracy if summaries else [])
        + " | feedback understood per run | steps per run |",
        "|---|" + "---|" * (len(summaries[0].mean_state_accuracy) + 2 if summaries else 2),
        *[
            f"| {s.optimizer} {FEEDBACK_NAMES.get(s.feedback, s.feedback)} | "
            + " | ".join(f"{100 * v:.0f}%" for v in s.mean_state_accuracy.values())
            + f" | {s.mean_feedback_given:.1f} | {s.mean_steps:.0f} |"
            for s in summaries
        ],
        "",
        "## Training loss (cf. Figure 3)",
        "",
        *[f"![{p.stem}]({p.name})" for p in figures if p.stem.count("_") == 1],
        "",
        "Per setting: "
        + ", ".join(f"[{p.stem}]({p.name})" for p in figures if p.stem.count("_") == 2)
        + ".",
        "",
        "Per-run summaries: `runs/`. Headline numbers: `settings.json`.",
        "",
    ]
    return write_markdown(out_dir, lines)


def settings_json(summaries: Sequence[SettingSummary]) -> dict[str, Any]:
    """The ``--json`` output: ``{"settings": [{optimizer, feedback, runs, converged, rate,
    ci95}, ...]}`` (plus the paper's rate)."""
    return {
        "settings": [
            {
                "optimizer": s.optimizer,
                "feedback": s.feedback,
                "runs": s.runs,
                "converged": s.converged,
                "rate": s.rate,
                "ci95": list(s.ci95),
                "paper_rate": s.paper_rate,
            }
            for s in summaries
        ]
    }
