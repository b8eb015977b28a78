"""The difficulty sweep: how often the baseline DQN converges as the images get harder.

The paper's images came from one robot camera looking at one table; ours are rendered with a
``nuisance`` level (:mod:`voicereward.rl.images`) that scales every source of variation. Its
baseline rates (SGD 80%, Adam 73%, Adagrad 43%, Adadelta 63%) therefore say how hard its task
was. The sweep trains the baseline (no feedback) with each optimizer at several nuisance
levels, judges every trained network on both :data:`~voicereward.experiments.grid.EVAL_SPLITS`
(held-out images and the images it trained on), and picks the **paper-matched condition**:
the (nuisance, split) whose four baseline rates are closest to the paper's, by the least sum
of squared differences (:func:`paper_distance`; ties go to the held-out split, then to the
higher nuisance, i.e. to the harder, more conservative task). The criterion was fixed before
any sweep result was seen.

All levels train in one pool: runs of one optimizer share an ensemble across levels, each
drawing from its own level's images (:func:`voicereward.rl.ensemble.train_ensemble`), and every
run is stored under its key (nuisance and split included), so an interrupted sweep resumes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from voicereward.errors import UserError
from voicereward.experiments.grid import EVAL_SPLITS, RunSpec, grid_keys, plan_grid
from voicereward.experiments.report import (
    PAPER_OPTIMIZERS,
    PAPER_PERCENT,
    runs_line,
    wilson_interval,
    write_json,
    write_markdown,
    write_run_files,
)
from voicereward.experiments.run import run_experiment
from voicereward.experiments.sources import build_feedback_source
from voicereward.experiments.store import ResultStore, RunRecord
from voicereward.rl.dqn import DQNConfig

SWEEP_NUISANCE = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0)
"""Nuisance levels of the sweep (0: one clean view per state; 0.5: our default; 1: heavy)."""

SWEEP_RUNS = 10
"""Runs per (nuisance, optimizer) cell."""

PAPER_BASELINE = {name: PAPER_PERCENT[(name, "none")] / 100 for name in PAPER_OPTIMIZERS}
"""The paper's baseline convergence rates (Tables 4 and 5)."""


def plan_sweep(
    levels: Sequence[float] = SWEEP_NUISANCE,
    runs: int = SWEEP_RUNS,
    episodes: int = 20_000,
    optimizers: Sequence[str] | None = None,
    base: DQNConfig | None = None,
    learning_rates: Mapping[str, float] | None = None,
) -> list[RunSpec]:
    """The sweep's baseline runs: every optimizer at every nuisance level, seeds ``0..runs-1``.

    :param base: the rest of the configuration (default: Table 3, rendered images)
    :param learning_rates: per-optimizer rates, as :func:`~.grid.plan_grid` takes them
    """
    base = base or DQNConfig()
    if base.task.images.folder is not None:
        raise UserError("the difficulty sweep varies rendered images; it cannot use --images")
    if not levels:
        raise UserError("the sweep needs at least one nuisance level")
    bad = [level for level in levels if not 0.0 <= level <= 1.0]
    if bad:
        raise UserError(f"nuisance levels lie in [0, 1], got {bad}")
    optimizers = optimizers or PAPER_OPTIMIZERS
    grid = plan_grid(runs, episodes, optimizers, ["none"], "oracle", learning_rates)
    return [
        dataclasses.replace(spec, images=dataclasses.replace(base.task.images, nuisance=level))
        for level in sorted(set(levels))
        for spec in grid
    ]


def sweep_records(
    specs: Sequence[RunSpec], store: ResultStore, base: DQNConfig
) -> dict[str, list[RunRecord]]:
    """The stored runs of a sweep, per eval split (runs not stored yet are left out)."""
    fingerprint = build_feedback_source("oracle").fingerprint  # baselines: not in their keys
    return {split: store.get(grid_keys(specs, base, fingerprint, split)) for split in EVAL_SPLITS}


def run_sweep(
    specs: Sequence[RunSpec],
    store: ResultStore,
    base: DQNConfig | None = None,
    workers: int | None = None,
    batch_size: int | None = None,
    on_progress: Callable[[int, int, int], None] | None = None,
) -> tuple[dict[str, list[RunRecord]], int]:
    """Train the sweep's missing runs (local process pool); its records per split, and how
    many runs were trained now."""
    base = base or DQNConfig()
    source = build_feedback_source("oracle")
    result = run_experiment(
        specs, store, base, "local", workers, batch_size, source=source, on_progress=on_progress
    )
    return sweep_records(specs, store, base), result.computed


# --- the table ---------------------------------------------------------------------------------


@dataclass
class SweepCell:
    """Baseline convergence of one optimizer at one (nuisance, eval split) condition."""

    nuisance: float
    eval_split: str
    optimizer: str
    runs: int
    converged: int
    rate: float
    ci95: tuple[float, float]
    paper_rate: float | None

    def to_json(self) -> dict[str, Any]:
        """JSON-ready (``ci95`` as a list)."""
        return asdict(self) | {"ci95": list(self.ci95)}


def nuisance_of(record: RunRecord) -> float:
    """The nuisance level a stored run's images were rendered at."""
    return float(record.summary["config"]["task"]["images"]["nuisance"])


def sweep_table(records_by_split: dict[str, Sequence[RunRecord]]) -> list[SweepCell]:
    """Counts, rates and Wilson intervals per (nuisance, split, optimizer), sorted so."""
    groups: dict[tuple[float, str, str], list[bool]] = {}
    for split, records in records_by_split.items():
        for record in records:
            groups.setdefault((nuisance_of(record), split, record.optimizer), []).append(
                record.converged
            )
    order = {name: i for i, name in enumerate(PAPER_OPTIMIZERS)}

    def sort_key(cell: tuple[float, str, str]) -> tuple:
        level, split, optimizer = cell
        return level, EVAL_SPLITS.index(split), order.get(optimizer, len(order)), optimizer

    cells = []
    for level, split, optimizer in sorted(groups, key=sort_key):
        verdicts = groups[(level, split, optimizer)]
        converged = sum(verdicts)
        cells.append(
            SweepCell(
                nuisance=level,
                eval_split=split,
                optimizer=optimizer,
                runs=len(verdicts),
                converged=converged,
                rate=converged / len(verdicts),
                ci95=wilson_interval(converged, len(verdicts)),
                paper_rate=PAPER_BASELINE.get(optimizer),
            )
        )
    return cells


def paper_distance(rates: dict[str, float]) -> float | None:
    """Sum over the paper's four optimizers of (our baseline rate - the paper's)^2; None
    unless all four were run."""
    if any(name not in rates for name in PAPER_BASELINE):
        return None
    return sum((rates[name] - paper) ** 2 for name, paper in PAPER_BASELINE.items())


def conditions(cells: Sequence[SweepCell]) -> list[dict[str, Any]]:
    """Each (nuisance, split) with its rates and distance to the paper, best match first
    (the criterion of :func:`paper_distance`; ties: held-out split, then higher nuisance)."""
    by_condition: dict[tuple[float, str], dict[str, SweepCell]] = {}
    for cell in cells:
        by_condition.setdefault((cell.nuisance, cell.eval_split), {})[cell.optimizer] = cell
    rows = []
    for (level, split), row in by_condition.items():
        distance = paper_distance({name: cell.rate for name, cell in row.items()})
        rows.append(
            {
                "nuisance": level,
                "eval_split": split,
                "distance": distance,
                "runs": min(cell.runs for cell in row.values()),
            }
        )
    return sorted(
        rows,
        key=lambda r: (
            r["distance"] is None,
            r["distance"] or 0.0,
            EVAL_SPLITS.index(r["eval_split"]),
            -r["nuisance"],
        ),
    )


def paper_matched(cells: Sequence[SweepCell]) -> dict[str, Any] | None:
    """The paper-matched condition (see :func:`conditions`), or None if no condition has all
    four optimizers."""
    ranked = [row for row in conditions(cells) if row["distance"] is not None]
    return ranked[0] if ranked else None


# --- the figure and the report -----------------------------------------------------------------

_COLOURS = {"sgd": "tab:blue", "adam": "tab:orange", "adagrad": "tab:green", "adadelta": "tab:red"}


def plot_sweep(cells: Sequence[SweepCell], path: Path) -> Path:
    """Convergence rate vs nuisance with Wilson intervals, one line per optimizer, one panel
    per eval split; the paper's baseline rates as dashed lines."""
    from voicereward import plots

    splits = [s for s in EVAL_SPLITS if any(c.eval_split == s for c in cells)]
    figure, axes = plots.subplots(1, max(1, len(splits)), figsize=(11, 4), sharey=True)
    axes = [axes] if len(splits) <= 1 else list(axes)
    titles = {"test": "judged on held-out images", "train": "judged on the training images"}
    for ax, split in zip(axes, splits, strict=False):
        for index, optimizer in enumerate(dict.fromkeys(c.optimizer for c in cells)):
            line = [c for c in cells if c.eval_split == split and c.optimizer == optimizer]
            x = [c.nuisance + 0.006 * (index - 1.5) for c in line]  # dodged: lines may coincide
            y = [c.rate for c in line]
            errors = [[c.rate - c.ci95[0] for c in line], [c.ci95[1] - c.rate for c in line]]
            colour = _COLOURS.get(optimizer, "tab:gray")
            ax.errorbar(x, y, yerr=errors, marker="o", capsize=3, color=colour, label=optimizer)
            if optimizer in PAPER_BASELINE:
                ax.axhline(PAPER_BASELINE[optimizer], color=colour, linestyle="--", alpha=0.5)
        ax.set_title(f"baseline DQN, {titles.get(split, split)}")
        ax.set_xlabel("image nuisance (points dodged sideways per optimizer)")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("optimal-policy convergence rate (95% Wilson)")
    axes[0].legend(title="optimizer (dashed: paper)", loc="lower left")
    return plots.save(figure, path)


def _cell_text(cell: SweepCell | None) -> str:
    if cell is None:
        return "-"
    low, high = cell.ci95
    interval = f"{100 * low:.0f}-{100 * high:.0f}%"
    return f"**{100 * cell.rate:.0f}%** {cell.converged}/{cell.runs} ({interval})"


def write_sweep_report(
    records_by_split: dict[str, Sequence[RunRecord]],
    out_dir: str | Path,
    context: dict[str, Any],
    missing: int = 0,
) -> Path:
    """Write ``report.md``, ``sweep.png``, ``sweep.json`` and one JSON per trained run.

    :param records_by_split: the sweep's stored runs per eval split (:func:`sweep_records`)
    :param context: what the report states about how it was made
    :param missing: runs of the sweep not in the store yet (a partial report says so)
    """
    out_dir = Path(out_dir)
    trained = records_by_split.get("test", [])  # one file per training: both splits in it
    write_run_files(
        out_dir,
        (
            (f"nuisance{nuisance_of(r):g}-{r.optimizer}-seed{r.seed}.json", r.to_json())
            for r in trained
        ),
    )
    cells = sweep_table(records_by_split)
    ranked = conditions(cells)
    best = paper_matched(cells)
    figure = plot_sweep(cells, out_dir / "sweep.png") if cells else None
    write_json(
        out_dir / "sweep.json",
        {"cells": [c.to_json() for c in cells], "conditions": ranked, "paper_matched": best},
    )
    optimizers = list(dict.fromkeys(c.optimizer for c in cells))
    lookup = {(c.nuisance, c.eval_split, c.optimizer): c for c in cells}
    distance = {(r["nuisance"], r["eval_split"]): r["distance"] for r in ranked}
    header = ["nuisance", "judged on", *optimizers, "distance to the paper"]
    table = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for level, split in dict.fromkeys((c.nuisance, c.eval_split) for c in cells):
        d = distance.get((level, split))
        row = [
            f"{level:g}",
            "held-out" if split == "test" else "training images",
            *[_cell_text(lookup.get((level, split, o))) for o in optimizers],
            "-" if d is None else f"{d:.3f}",
        ]
        if best and (level, split) == (best["nuisance"], best["eval_split"]):
            row = [f"**{row[0]}**", f"**{row[1]}**", *row[2:-1], f"**{row[-1]}** (best)"]
        table.append("| " + " | ".join(row) + " |")
    paper = ", ".join(f"{name} {100 * rate:.0f}%" for name, rate in PAPER_BASELINE.items())
    if best is None:
        verdict = "no condition has all four optimizers yet"
    else:
        split_name = "held-out" if best["eval_split"] == "test" else "training"
        verdict = (
            f"nuisance **{best['nuisance']:g}**, judged on the **{split_name}** images "
            f"(sum of squared differences {best['distance']:.3f}, {best['runs']} runs per "
            "optimizer)"
        )
    lines = [
        "# Difficulty sweep: baseline convergence vs image nuisance",
        "",
        "Baseline DQN (no feedback), Table 3 hyperparameters. A run has converged when the "
        f"greedy policy takes the optimal action on at least {context.get('threshold', 0.95):.0%}"
        " of the images of every state, judged on the held-out images and, from the same "
        "trained network, on the images it trained on.",
        "",
        *[f"- {k}: {v}" for k, v in context.items() if k != "threshold"],
        runs_line(len(trained), missing, "trained runs"),
        "",
        "## Convergence rate per optimizer",
        "",
        *table,
        "",
        f"Cells: rate, converged/runs, 95% Wilson interval. The paper's baseline: {paper}. "
        "Distance: sum over the four optimizers of (our rate - the paper's)^2.",
        "",
        "## The paper-matched condition",
        "",
        "Criterion (fixed before the results): the least sum of squared differences between "
        "our four baseline rates and the paper's; ties to the held-out split, then to the "
        f"higher nuisance. Chosen: {verdict}.",
        "",
        *([f"![sweep]({figure.name})", ""] if figure else []),
        "Per-run summaries (both splits' per-state accuracy in `accuracy_by_split`): `runs/`. "
        "All cells and the ranking: `sweep.json`.",
        "",
    ]
    return write_markdown(out_dir, lines)
