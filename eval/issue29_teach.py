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
from voicereward.experiments.teach import default_plan, run_teach


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "eval/results/teach")
    workers = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    started = time.perf_counter()

    def progress(done: int, total: int) -> None:
        print(f"{done}/{total} runs ({time.perf_counter() - started:.0f} s)", flush=True)

    with ResultStore(out / "runs.sqlite") as store:
        run_teach(default_plan(), store, workers=workers, on_progress=progress, on_trainer=print)


if __name__ == "__main__":
    main()
