"""How long a run with the person as the only teacher trains (issue 29's <= 30 s target).

A ``reward="none"`` run of 150 exact feedbacks on clean images, per learner, three seeds, on
2 torch threads (the machine's 2 cores) and on 1; prints the training seconds (the loop's
own clock: image rendering and imports left out) and the load average, since figures taken
on a busy machine overstate the time.

    python eval/teach_bench.py
"""

from __future__ import annotations

import json
import os
import time

from voicereward.rl.env import ImageConfig, TableTaskConfig, load_images
from voicereward.rl.human import HumanModel, SimulatedHuman
from voicereward.rl.teaching import TeachConfig, teach


def main() -> None:
    images_config = ImageConfig(nuisance=0.0)
    images = load_images(images_config)
    task = TableTaskConfig(images=images_config, reward_mode="none")
    figures = {"load_average_before": os.getloadavg()[0]}
    for threads in (2, 1):
        for learner in ("shaping", "tamer"):
            seconds = []
            for seed in (100, 101, 102):
                config = TeachConfig(
                    learner=learner,
                    feedback_budget=150,
                    seed=seed,
                    task=task,
                    torch_threads=threads,
                )
                started = time.perf_counter()
                result = teach(config, SimulatedHuman(HumanModel(), seed=seed), images)
                wall = time.perf_counter() - started
                seconds.append(
                    {
                        "train_s": round(result.seconds, 2),
                        "wall_s": round(wall, 2),
                        "steps": result.steps,
                    }
                )
            figures[f"{learner}, {threads} threads"] = seconds
            print(learner, threads, "threads:", seconds, flush=True)
    figures["load_average_after"] = os.getloadavg()[0]
    print(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
