"""Benchmark: our DQN vs Stable-Baselines3's DQN (CnnPolicy) on the same table environment.

Measures, in one process and one after the other (so both see about the same machine load):

1. ours: steps per second and the wall time of one full run (Table 3 defaults: 20,000
   episodes, no feedback), evaluating the greedy policy on the held-out images every
   ``--eval-every`` episodes to find the wall time at which it first converged (every state
   >= 95% optimal);
2. SB3 DQN with ``CnnPolicy`` on ``gymnasium.make("voicereward/TableBalancing-v0")`` with the
   same hyperparameters where they map (lr 0.001, gamma 0.9, constant epsilon 0.2, target
   update every 5 steps, one gradient step per environment step) plus what SB3's DQN needs
   (replay buffer, minibatch 32), evaluated the same way every ``--sb3-eval-steps`` steps,
   for at most ``--sb3-seconds`` of wall time.

Evaluation time is excluded from both wall times. The machine is shared, so the report also
gives process CPU seconds (ours trains on one thread, so its CPU seconds are what an unloaded
core would take) and the load average before and after. SB3 is a dev dependency only
(``pip install -e '.[dev]'``). Run: ``python eval/train_bench.py [--out results.json]``;
it prints a JSON report and the load average before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from voicereward.files import write_json
from voicereward.rl.dqn import DQNConfig, is_converged, train
from voicereward.rl.env import ENV_ID, TableTaskConfig, load_images, optimal_action
from voicereward.rl.images import STATES, ImageBank


def held_out_accuracy(actions: np.ndarray, bank: ImageBank) -> dict[str, float]:
    """Per-state share of held-out images whose chosen action is optimal."""
    task = TableTaskConfig()
    return {
        name: float(np.mean(actions[bank.labels == i] == optimal_action(i, task)))
        for i, name in enumerate(STATES)
    }


def bench_ours(episodes: int, eval_every: int, seed: int) -> dict:
    config = DQNConfig(episodes=episodes, eval_every=eval_every, seed=seed)
    images = load_images(config.task.images)
    cpu_started = time.process_time()
    result = train(config, images=images)
    cpu_seconds = time.process_time() - cpu_started
    first = result.first_convergence()
    return {
        "episodes": episodes,
        "steps": result.steps,
        "training_seconds": round(result.seconds, 2),
        "process_cpu_seconds_with_evaluations": round(cpu_seconds, 2),
        "steps_per_cpu_second": round(result.steps / cpu_seconds, 1),
        "steps_per_second": round(result.steps / result.seconds, 1),
        "converged_at_end": result.converged,
        "per_state_accuracy": result.per_state_accuracy,
        "first_converged_episode": first["episode"] if first else None,
        "first_converged_seconds": round(first["seconds"], 2) if first else None,
        "evaluations": len(result.evaluations),
    }


@dataclass
class _Sb3Progress:
    """Stopwatch that leaves evaluation time out of the training wall time."""

    started: float = field(default_factory=time.perf_counter)
    evaluating: float = 0.0
    first_converged: dict | None = None
    history: list = field(default_factory=list)

    def training_seconds(self) -> float:
        return time.perf_counter() - self.started - self.evaluating


def bench_sb3(max_seconds: float, eval_every_steps: int, seed: int) -> dict:
    import gymnasium as gym
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    import voicereward.rl.env  # noqa: F401  (registers the environment id)

    test_bank = load_images(TableTaskConfig().images).test
    progress = _Sb3Progress()

    class EvaluateAndCap(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % eval_every_steps == 0:
                began = time.perf_counter()
                actions, _ = self.model.predict(np.array(test_bank.images), deterministic=True)
                accuracy = held_out_accuracy(actions, test_bank)
                progress.evaluating += time.perf_counter() - began
                seconds = progress.training_seconds()
                converged = is_converged(accuracy, 0.95)
                progress.history.append((self.num_timesteps, round(seconds, 1), accuracy))
                if converged and progress.first_converged is None:
                    progress.first_converged = {"steps": self.num_timesteps, "seconds": seconds}
                    return False
            return progress.training_seconds() < max_seconds

    env = gym.make(ENV_ID)
    model = DQN(
        "CnnPolicy",
        env,
        learning_rate=1e-3,
        gamma=0.9,
        exploration_initial_eps=0.2,
        exploration_final_eps=0.2,
        target_update_interval=5,
        train_freq=1,
        gradient_steps=1,
        batch_size=32,
        buffer_size=10_000,
        learning_starts=100,
        seed=seed,
        device="cpu",
    )
    progress.started = time.perf_counter()
    cpu_started = time.process_time()
    model.learn(total_timesteps=10**9, callback=EvaluateAndCap())
    cpu_seconds = time.process_time() - cpu_started
    steps = model.num_timesteps
    seconds = progress.training_seconds()
    first = progress.first_converged
    return {
        "steps": steps,
        "training_seconds": round(seconds, 2),
        "process_cpu_seconds_with_evaluations": round(cpu_seconds, 2),
        "steps_per_second": round(steps / seconds, 1),
        "time_cap_seconds": max_seconds,
        "first_converged_steps": first["steps"] if first else None,
        "first_converged_seconds": round(first["seconds"], 2) if first else None,
        "last_evaluation": progress.history[-1] if progress.history else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20_000, help="our run's episodes")
    parser.add_argument("--eval-every", type=int, default=500, help="our evaluation period")
    parser.add_argument("--sb3-seconds", type=float, default=600.0, help="SB3 wall-time cap")
    parser.add_argument("--sb3-eval-steps", type=int, default=500, help="SB3 eval period")
    parser.add_argument("--sb3-threads", type=int, default=1, help="torch threads for SB3")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-sb3", action="store_true", help="only benchmark ours")
    parser.add_argument("--out", help="also write the JSON report to this file")
    args = parser.parse_args()

    torch.set_num_threads(1)
    report = {"load_average_before": os.getloadavg(), "cpus": os.cpu_count()}
    report["ours"] = bench_ours(args.episodes, args.eval_every, args.seed)
    report["load_average_after_ours"] = os.getloadavg()
    if not args.skip_sb3:
        # One torch thread for SB3 too: on this shared 2-core machine two threads made its
        # steps about 3x slower (0.46 vs 1.39 s per step measured at load average 9).
        torch.set_num_threads(args.sb3_threads)
        report["sb3_threads"] = args.sb3_threads
        report["sb3"] = bench_sb3(args.sb3_seconds, args.sb3_eval_steps, args.seed)
        report["load_average_after_sb3"] = os.getloadavg()
        ours_time = report["ours"]["first_converged_seconds"]
        sb3_time = report["sb3"]["first_converged_seconds"]
        if ours_time is not None:
            # Without an SB3 convergence, the cap is a lower bound on its time.
            bound = sb3_time if sb3_time is not None else report["sb3"]["training_seconds"]
            report["speedup_to_optimal"] = {
                "value": round(bound / ours_time, 1),
                "is_lower_bound": sb3_time is None,
            }
    print(json.dumps(report, indent=2))
    if args.out:
        write_json(args.out, report)


if __name__ == "__main__":
    main()
