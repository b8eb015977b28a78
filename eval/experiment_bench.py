"""Benchmark: runs per minute, one seed at a time (dqn.train) vs batched (train_ensemble).

Both train the same kind of run (Table 3 defaults, Adam, baseline schedule, the default
rendered images) for ``--episodes`` episodes, in this one process:

1. sequential: ``--sequential-runs`` runs of :func:`voicereward.rl.dqn.train`, one after another,
   on one torch thread;
2. batched: ``--batch`` runs at once with :func:`voicereward.rl.ensemble.train_ensemble`, on
   ``--threads`` torch threads (``voicereward experiment`` uses all cores in one process on
   2 cores: ``--threads 2`` measures that; its wall-clock projection is the one to read).

It reports runs per minute and transitions (steps) per second of each, by wall clock and by
the CPU time the process got (the fairer figure while other processes compete for the cores),
the speed-ups, and the projected time of the full grid (300 runs x 20,000 episodes): at the
measured wall rate in one process, and on two free cores (two processes at the CPU-time
rate). Projections use the measured steps per episode, which overstates later episodes once
the policy balances the table in one step; slow learners (Adadelta at lr 0.001) take more.
It prints the load average before, between and after.

Run: ``python eval/experiment_bench.py [--episodes 1000] [--batch 64] [--threads 1] [--out F]``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

from voicereward.files import write_json
from voicereward.rl.dqn import DQNConfig, train
from voicereward.rl.ensemble import train_ensemble
from voicereward.rl.env import load_images

GRID_RUNS = 300
GRID_EPISODES = 20_000


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages."""
    return [round(x, 2) for x in os.getloadavg()]


def bench_sequential(runs: int, episodes: int, images) -> dict:
    """``runs`` runs of dqn.train, one after the other."""
    steps, wall, cpu = 0, time.perf_counter(), time.process_time()
    for seed in range(runs):
        steps += train(DQNConfig(episodes=episodes, seed=seed), images=images).steps
    return _rates(runs, episodes, steps, time.perf_counter() - wall, time.process_time() - cpu)


def bench_batched(runs: int, episodes: int, images, threads: int = 1) -> dict:
    """``runs`` runs at once in one ensemble, on ``threads`` torch threads."""
    configs = [DQNConfig(episodes=episodes, seed=seed) for seed in range(runs)]
    wall, cpu = time.perf_counter(), time.process_time()
    steps = sum(r.steps for r in train_ensemble(configs, images=images, threads=threads))
    return _rates(runs, episodes, steps, time.perf_counter() - wall, time.process_time() - cpu)


def _rates(runs: int, episodes: int, steps: int, seconds: float, cpu_seconds: float) -> dict:
    """Wall-clock rates, and CPU-time rates (what the process got: fairer while other
    processes compete for the cores). Projections assume the measured steps per episode."""
    grid_steps = GRID_RUNS * GRID_EPISODES * steps / (runs * episodes)
    return {
        "runs": runs,
        "episodes": episodes,
        "seconds": round(seconds, 1),
        "cpu_seconds": round(cpu_seconds, 1),
        "runs_per_minute": round(60 * runs / seconds, 2),
        "runs_per_cpu_minute": round(60 * runs / cpu_seconds, 2),
        "steps": steps,
        "steps_per_second": round(steps / seconds, 1),
        "steps_per_cpu_second": round(steps / cpu_seconds, 1),
        "steps_per_episode": round(steps / (runs * episodes), 3),
        "projected_full_grid_minutes_at_this_wall_rate": round(grid_steps * seconds / steps / 60),
        "projected_full_grid_minutes_on_two_free_cores": round(
            grid_steps * cpu_seconds / steps / 60 / 2
        ),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=1000, help="episodes per run")
    parser.add_argument("--sequential-runs", type=int, default=2, help="runs of dqn.train")
    parser.add_argument("--batch", type=int, default=64, help="runs in the batched ensemble")
    parser.add_argument(
        "--threads", type=int, default=1, help="torch threads of the batched ensemble"
    )
    parser.add_argument("--out", default=None, help="also write the JSON report here")
    args = parser.parse_args()

    images = load_images(DQNConfig().task.images)
    report = {"cpu_count": os.cpu_count(), "load_average_before": load_average()}
    report["sequential"] = bench_sequential(args.sequential_runs, args.episodes, images)
    report["load_average_between"] = load_average()
    report["batched"] = bench_batched(args.batch, args.episodes, images, args.threads)
    report["batched"]["threads"] = args.threads
    report["load_average_after"] = load_average()
    for rate in ("runs_per_minute", "runs_per_cpu_minute"):
        report[f"speedup_{rate}"] = round(report["batched"][rate] / report["sequential"][rate], 2)
    print(json.dumps(report, indent=2))
    if args.out:
        write_json(args.out, report)


if __name__ == "__main__":
    main()
