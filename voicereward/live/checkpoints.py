"""The training state of a live session on disk, and saving it on a full disk: the
checkpoint holds everything :class:`voicereward.live.session.LiveSession` needs to go on
exactly where it stopped (networks, optimizer, :class:`Counters`, the RNG and environment
states; a feedback learner's network, optimizer and feedback replay), and a save that fails
stalls the training instead of killing it
(:meth:`Checkpoints._durably`): training never runs ahead of what is saved.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from voicereward.errors import UserError
from voicereward.files import write_atomic
from voicereward.live.record import SessionRecord
from voicereward.live.teacher import LiveTeacher
from voicereward.live.waiting import StepWait
from voicereward.rl.dqn import QNetwork
from voicereward.rl.env import TableBalancingEnv

log = logging.getLogger(__name__)

CONFIG_VERSION = 1
"""The version of what a session folder stores (``session.json`` and the checkpoint)."""

SAVE_RETRY_SECONDS = 2.0
"""How often a stalled training thread tries again to save its state (a full disk)."""


@dataclass
class Counters:
    """The training progress that a checkpoint stores besides the tensors.

    ``steps`` counts transitions learnt from (= gradient updates); ``episode`` is the index
    of the current (or next) episode; ``pending`` is the transition waiting for feedback.
    """

    episode: int = 0
    t: int = 0
    steps: int = 0
    in_episode: bool = False
    obs: int = 0
    feedback_applied: int = 0
    feedback_sum: float = 0.0
    total_reward: float = 0.0
    episode_loss_sum: float = 0.0
    episode_loss_count: int = 0
    episode_losses: list[float] = field(default_factory=list)
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    pending: dict[str, Any] | None = None
    last: dict[str, Any] | None = None


class Checkpoints:
    """Saving and restoring the training state, for an owner with the attributes below (a
    :class:`voicereward.live.session.LiveSession`); the stall reports through the owner's
    status and error, under its lock (the wait's)."""

    record: SessionRecord
    q_network: QNetwork
    target_network: QNetwork
    optimizer: torch.optim.Optimizer
    counters: Counters
    explore_rng: np.random.Generator
    env: TableBalancingEnv
    learner: str
    teacher: LiveTeacher | None
    _wait: StepWait
    _lock: threading.Condition
    _status: str
    _error: str | None
    _stalled_from: str | None

    def _save_checkpoint(self) -> None:
        """Save the training state, stalling while that fails (see :meth:`_durably`)."""
        self._durably(self._write_checkpoint)

    def _durably(self, write: Callable[[], None]) -> None:
        """Run ``write``; while it fails with an ``OSError`` (a full disk), stall: report it
        (status ``stalled``, the reason in ``error``) and try again every
        :data:`SAVE_RETRY_SECONDS`, so that training goes on within that long of space
        returning, from where it was. Returns without writing only when stopping."""
        while True:
            try:
                write()
            except OSError as exc:
                if not self._stall(exc):
                    return
                continue
            with self._lock:
                if self._stalled_from is not None:
                    log.warning("the training state is saved again: training goes on")
                    self._status, self._stalled_from = self._stalled_from, None
                    self._error = None
            return

    def _stall(self, exc: OSError) -> bool:
        """Report a failed save and wait before the next try; False when stopping."""
        reason = exc.strerror or str(exc)
        with self._lock:
            if self._stalled_from is None:
                log.warning("cannot save the training state (%s): retrying", reason)
                self._stalled_from = self._status
            self._status = "stalled"
            self._error = (
                f"cannot save the training state ({reason}): training waits, and tries "
                f"again every {SAVE_RETRY_SECONDS:g} s (free some disk space)"
            )
            if self._wait.stopping:
                return False
            deadline = time.monotonic() + SAVE_RETRY_SECONDS
            while not self._wait.stopping and (left := deadline - time.monotonic()) > 0:
                self._lock.wait(left)
            return not self._wait.stopping

    def _save_weights(self) -> None:
        """The trained Q-network as ``q_network.safetensors`` (the format of
        :func:`voicereward.rl.dqn.save_checkpoint`), written atomically; a feedback
        learner's network beside it (:meth:`LiveTeacher.save_weights`)."""
        from safetensors.torch import save

        if self.teacher is not None:
            self.teacher.save_weights(self.record.folder)
        network = self.q_network
        tensors = {k: v.detach().contiguous() for k, v in network.state_dict().items()}
        data = save(tensors, metadata={"network": json.dumps(asdict(network.config))})
        write_atomic(self.record.folder / "q_network.safetensors", data)

    def _write_checkpoint(self) -> None:
        env = self.env
        with self._lock:
            counters = dataclasses.replace(
                self.counters,
                episode_losses=list(self.counters.episode_losses),
                evaluations=list(self.counters.evaluations),
            )
        self.record.save_checkpoint(
            {
                "version": CONFIG_VERSION,
                "learner": self.learner,
                **({"teacher": self.teacher.state_dict()} if self.teacher is not None else {}),
                "q_network": self.q_network.state_dict(),
                "target_network": self.target_network.state_dict(),
                "optimizer": self.optimizer.state_dict(),
                "counters": asdict(counters),
                "explore_rng": self.explore_rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(),
                # the environment has no public state setter; these are its whole state
                "env": {
                    "rng": env.np_random.bit_generator.state,
                    "state_index": env._state_index,
                    "image_index": env._image_index,
                    "steps": env._steps,
                },
            }
        )

    def _load_checkpoint(self) -> bool:
        """Restore the saved training state, if there is one; True when it was restored."""
        state = self.record.load_checkpoint()
        if state is None:
            return False
        trained = state.get("learner", "dqn")
        if trained != self.learner:
            raise UserError(
                f"the training state in {self.record.folder} is of learner {trained}, not "
                f"{self.learner}: resume it with --learner {trained}, or give a new --session"
            )
        if self.teacher is not None:
            self.teacher.load_state_dict(state["teacher"])
        self.q_network.load_state_dict(state["q_network"])
        self.target_network.load_state_dict(state["target_network"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.counters = Counters(**state["counters"])
        self.explore_rng.bit_generator.state = state["explore_rng"]
        torch.set_rng_state(state["torch_rng"])
        env_state = state["env"]
        self.env.reset()  # creates the environment's generator, then overwrite its state
        self.env.np_random.bit_generator.state = env_state["rng"]
        self.env._state_index = env_state["state_index"]
        self.env._image_index = env_state["image_index"]
        self.env._steps = env_state["steps"]
        return True
