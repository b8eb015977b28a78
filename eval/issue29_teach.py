"""Run (or resume) the committed teaching study into eval/results/teach/ (issue 29).

The same as ``voicereward experiment teach --out eval/results/teach``; kept as a script so a
long study can run from a separate checkout (``PYTHONPATH`` pointing at it) while the working
tree is edited.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from voicereward.experiments.store import ResultStore
from voicereward.experiments.teach import TeachPlan, default_plan, run_teach


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "eval/results/teach")
    workers = int(sys.argv[2]) if len(sys.argv) > 2 and sys.argv[2].isdigit() else 2
    started = time.perf_counter()

    def progress(done: int, total: int) -> None:
        print(f"{done}/{total} runs ({time.perf_counter() - started:.0f} s)", flush=True)

    plan = default_plan()
    if "--skip-hard-images" in sys.argv:
        # the person as the only teacher on the paper-matched images: 15 runs of policy
        # shaping were enough to show it fails there (0 of 15); the time goes to the rest
        cells = tuple(c for c in plan.cells if not (c.mode == "none" and c.nuisance > 0))
        plan = TeachPlan(cells, plan.runs)
    if "--adagrad-reward" in sys.argv:
        cells = tuple(c for c in plan.cells if c.mode != "none" and c.optimizer == "adagrad")
        plan = TeachPlan(cells, plan.runs)
    if "--clean-reward" in sys.argv:
        cells = tuple(c for c in plan.cells if c.mode != "none" and c.nuisance == 0)
        plan = TeachPlan(cells, plan.runs)
    if "--adam-first" in sys.argv:
        # policy shaping's cells (the person only), then Adam's with a reward, then the rest
        def rank(cell):
            if cell.mode == "none":
                return 0 if cell.learner != "tamer" else 2
            return 1 if cell.optimizer == "adam" else 3

        plan = TeachPlan(tuple(sorted(plan.cells, key=rank)), plan.runs)
        for rank_value in range(4):
            part = TeachPlan(tuple(c for c in plan.cells if rank(c) == rank_value), plan.runs)
            with ResultStore(out / "runs.sqlite") as store:
                run_teach(part, store, workers=workers, on_progress=progress, on_trainer=print)
        return
    with ResultStore(out / "runs.sqlite") as store:
        run_teach(plan, store, workers=workers, on_progress=progress, on_trainer=print)


if __name__ == "__main__":
    main()
