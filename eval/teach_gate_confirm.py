"""Confirmation of the feedback learners' gate (``eval/results/teach-gate/README.md``): the
issue-29 study's voice cells with the library's gate and with
``voicereward.rl.teaching.LEARNER_MIN_CONFIDENCE``, seeds 0-29, and the tests between them.

    python eval/teach_gate_confirm.py [--workers 2] [--out eval/results/teach-gate]

Resumable (``OUT/runs.sqlite``, not committed); writes ``report.md``, ``summary.json``,
``reached.png`` and ``tests.json`` in ``OUT``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from voicereward.experiments import teach
from voicereward.experiments.store import ResultStore
from voicereward.experiments.teach_report import (
    fisher_more_reached,
    rank_test,
    summarise_cell,
    write_teach_report,
)

PAIRS = (("voice", "voice-learner", 150), ("voice-10db", "voice-learner-10db", 250))
"""(the library's gate, the learners' gate, feedback budget): the issue-29 budgets."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("eval/results/teach-gate"))
    args = parser.parse_args()
    cells = [
        teach.TeachCell(learner, "none", trainer, budget=budget)
        for learner in ("shaping", "tamer")
        for pair in PAIRS
        for trainer, budget in ((pair[0], pair[2]), (pair[1], pair[2]))
    ]
    plan = teach.TeachPlan(tuple(cells), 30)
    with ResultStore(args.out / "runs.sqlite") as store:
        result = teach.run_teach(
            plan,
            store,
            workers=args.workers,
            on_progress=lambda done, total: print(f"{done}/{total} runs", flush=True),
            on_trainer=lambda name: print(f"trainer {name}", flush=True),
        )
    rows = {cell: summarise_cell(cell, result.records[cell]) for cell in cells}
    tests = []
    for learner in ("shaping", "tamer"):
        for library, learners, budget in PAIRS:
            base = rows[teach.TeachCell(learner, "none", library, budget=budget)]
            row = rows[teach.TeachCell(learner, "none", learners, budget=budget)]
            tests.append(
                {
                    "cell": row["cell"],
                    "against": base["cell"],
                    "reached": [row["reached"], base["reached"], row["runs"]],
                    "fisher_p_more_reached": fisher_more_reached(row, base),
                    "median_feedbacks": [
                        row["feedbacks_to_convergence"][1],
                        base["feedbacks_to_convergence"][1],
                    ],
                    "mann_whitney_p_fewer_feedbacks": rank_test(
                        row["feedbacks_raw"], base["feedbacks_raw"]
                    ),
                }
            )
    (args.out / "tests.json").write_text(json.dumps(tests, indent=1) + "\n")
    context = {
        "design": "30 runs (seeds 0-29) per cell; see README.md beside this report",
        "runs trained by this command": str(result.computed),
    }
    title = "Teaching study: the voice cells with the library's gate and the learners' gate"
    print(write_teach_report(result.records, args.out, context, 30, title))
    for test in tests:
        print(json.dumps(test))


if __name__ == "__main__":
    main()
