"""The learning-rate sensitivity table (issue 32): each optimizer's baseline at the
paper-matched condition (nuisance 0.2, judged on the training images), at 0.1x, 1x and 10x
Table 3's 0.001, and Adadelta also at 1.0 (Zeiler's formulation, no rate).

It reads the committed run summaries only (nothing is trained here):

- 1x: ``eval/results/paper-matched/runs`` (the paper-matched grid's baseline runs);
- 0.1x and 10x: ``eval/results/lr-sensitivity/lr0.0001/runs`` and ``.../lr0.01/runs``
  (``eval/issue32_chain.sh``);
- Adadelta at 1.0: ``eval/results/paper-matched-adadelta-lr1/runs``.

Each cell uses the seeds every rate of its optimizer has (the sensitivity grids have seeds
0-9), so the rates are compared on the same seeds; the 30-run figures of the paper-matched
grids are in their own reports. Every run's stored configuration is checked to hold the rate
and the condition its folder claims. Fisher's exact test compares each rate with Table 3's.

    python eval/lr_sensitivity.py [--results eval/results] [--out eval/results/lr-sensitivity]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from voicereward.experiments.report import consec_vs_baseline, wilson_interval
from voicereward.files import write_atomic, write_json

OPTIMIZERS = ("sgd", "adam", "adagrad", "adadelta")
TABLE3 = 0.001
FOLDERS = {  # rate -> folder of run summaries; the rate applies to the optimizers listed
    0.0001: ("lr-sensitivity/lr0.0001/runs", OPTIMIZERS),
    0.001: ("paper-matched/runs", OPTIMIZERS),
    0.01: ("lr-sensitivity/lr0.01/runs", OPTIMIZERS),
    1.0: ("paper-matched-adadelta-lr1/runs", ("adadelta",)),
}
NUISANCE = 0.2


def baseline_runs(folder: Path, optimizer: str, rate: float) -> dict[int, bool]:
    """``{seed: converged}`` of the baseline runs of ``optimizer`` in ``folder``."""
    runs = {}
    for path in sorted(folder.glob(f"{optimizer}-none-seed*.json")):
        record = json.loads(path.read_text())
        config = record["summary"]["config"]
        if config["learning_rate"] != rate or config["task"]["images"]["nuisance"] != NUISANCE:
            raise SystemExit(f"{path}: not a run at lr {rate:g}, nuisance {NUISANCE:g}")
        runs[record["seed"]] = bool(record["converged"])
    return runs


def table(results: Path) -> list[dict]:
    rows = []
    for optimizer in OPTIMIZERS:
        by_rate = {
            rate: baseline_runs(results / folder, optimizer, rate)
            for rate, (folder, optimizers) in FOLDERS.items()
            if optimizer in optimizers and (results / folder).is_dir()
        }
        by_rate = {rate: runs for rate, runs in by_rate.items() if runs}
        if not by_rate:
            continue
        seeds = sorted(set.intersection(*(set(runs) for runs in by_rate.values())))
        reference = None
        if TABLE3 in by_rate:
            reference = (sum(by_rate[TABLE3][s] for s in seeds), len(seeds))
        for rate, runs in by_rate.items():
            converged = sum(runs[s] for s in seeds)
            test = None
            if reference is not None and rate != TABLE3 and seeds:
                test = consec_vs_baseline((converged, len(seeds)), reference)["p_two_sided"]
            rows.append(
                {
                    "optimizer": optimizer,
                    "learning_rate": rate,
                    "times_table3": rate / TABLE3,
                    "runs": len(seeds),
                    "seeds": f"{seeds[0]}-{seeds[-1]}" if seeds else "-",
                    "converged": converged,
                    "rate": converged / len(seeds) if seeds else None,
                    "ci95": wilson_interval(converged, len(seeds)) if seeds else None,
                    "p_vs_table3": test,
                }
            )
    return rows


def markdown(rows: list[dict]) -> str:
    lines = [
        "| optimizer | learning rate | x Table 3 | runs (seeds) | converged | rate (95% Wilson) "
        "| Fisher p vs 0.001 (two-sided) |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        low, high = row["ci95"]
        p = "-" if row["p_vs_table3"] is None else f"{row['p_vs_table3']:.3g}"
        lines.append(
            f"| {row['optimizer']} | {row['learning_rate']:g} | {row['times_table3']:g} | "
            f"{row['runs']} ({row['seeds']}) | {row['converged']} | {row['rate']:.0%} "
            f"({low:.0%}-{high:.0%}) | {p} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", default="eval/results", help="the results folder")
    parser.add_argument("--out", default="eval/results/lr-sensitivity", help="output folder")
    args = parser.parse_args()
    rows = table(Path(args.results))
    text = markdown(rows)
    print(text, end="")
    write_atomic(Path(args.out) / "table.md", text)
    write_json(Path(args.out) / "table.json", rows)


if __name__ == "__main__":
    main()
