"""The paper's interactive DQN (Algorithm 1), readable top to bottom like CleanRL's dqn.py.

Each training step:

1. the Q-network scores the current table image; epsilon-greedy picks the action;
2. the environment moves the table and returns Table 1's reward ``r_t`` and the next image;
3. in an episode the feedback schedule selects, the trainer's feedback ``f_t`` (after the
   first action, having seen the next state) is added: ``r_t <- r_t + f_t``; ``None`` (not
   understood) adds nothing;
4. target ``y_t = r_t`` if the episode terminated, else ``r_t + gamma * max_a' Q_target(s', a')``
   (a truncated episode still bootstraps: its last state is not terminal);
5. one gradient step on ``(y_t - Q(s_t, a_t))^2`` (MSE), per transition, as in Algorithm 1
   (steps 4-5 are :mod:`voicereward.rl.td`'s, which every trainer shares);
6. every ``target_sync_steps`` steps the target network copies the Q-network.

With ``replay_size > 0`` (off by default, not in the paper) step 5 instead trains on a
minibatch drawn from a replay buffer of recent transitions.

After training the greedy policy is evaluated on the *held-out* images: the run has
**converged to the optimal policy** when, for every one of the 5 states, at least
``convergence_threshold`` (95%) of its held-out images get the optimal action (``a = d``).
The grading is :mod:`voicereward.rl.evaluation`'s (its functions are importable from here too).

The Q-network (ours; the paper does not describe its CNN): the image is average-pooled 4x
(to 32 x 42), then two strided convolutions (8 and 16 channels), a 64-unit hidden layer and
5 outputs, with leaky ReLUs and Glorot-uniform initialisation.

Speed: the training images are preprocessed once into a tensor bank, and each observation is
looked up by the image index the environment reports; one forward pass serves both the
action choice and the gradient step; the target network is only evaluated when the episode
goes on; fused optimizer kernels are used where torch has them; torch runs on
``torch_threads`` threads (1 is fastest for batch-1 steps).

Random streams, one set per run, so runs can also be replayed side by side: network
initialisation from ``torch.manual_seed(seed)``; the environment from ``reset(seed=seed)``;
exploration from ``numpy.random.default_rng([seed, 1])``; the trainer from its own seed.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from voicereward.errors import UserError
from voicereward.rl.env import TableBalancingEnv, TableTaskConfig, load_images
from voicereward.rl.evaluation import (
    accuracy_of_actions,
    greedy_actions,
    is_converged,
    per_state_accuracy,
    state_accuracy,
)
from voicereward.rl.feedback import FeedbackSchedule, FeedbackTrainer
from voicereward.rl.fused_adadelta import FusedAdadelta
from voicereward.rl.images import IMAGE_SHAPE, STATES, TableImages
from voicereward.rl.td import td_loss, td_target, transition_loss

# Grading lives in voicereward.rl.evaluation; these names are also imported from here.
__all__ = [
    "OPTIMIZERS",
    "DQNConfig",
    "NetworkConfig",
    "QNetwork",
    "ReplayBuffer",
    "TrainResult",
    "accuracy_of_actions",
    "greedy_actions",
    "is_converged",
    "load_checkpoint",
    "make_optimizer",
    "per_state_accuracy",
    "plot_loss_curve",
    "save_checkpoint",
    "save_run",
    "sync_target",
    "train",
]

OPTIMIZERS = ("sgd", "adam", "adagrad", "adadelta")


@dataclass(frozen=True)
class NetworkConfig:
    """The CNN Q-network's shape.

    :param downsample: average-pooling factor applied to the 128 x 170 image first
    :param channels: output channels of the two convolutions (5x5 stride 2, 3x3 stride 2)
    :param hidden: width of the fully connected hidden layer
    """

    downsample: int = 4
    channels: tuple[int, int] = (8, 16)
    hidden: int = 64


@dataclass(frozen=True)
class DQNConfig:
    """Everything one training run depends on. Table 3's values are the defaults.

    :param learning_rate: Table 3, alpha = 0.001 (for every optimizer)
    :param gamma: Table 3, discount factor 0.9
    :param epsilon: Table 3's "20": the exploration probability, 20% (constant)
    :param episodes: Table 3, 20,000 training episodes
    :param voice_feedbacks: Table 3, 100 feedbacks per run (when a schedule gives any)
    :param target_sync_steps: Algorithm 1, target network reset every 5 steps
    :param optimizer: ``"sgd"``, ``"adam"``, ``"adagrad"`` or ``"adadelta"`` (section 4.2)
    :param feedback: schedule ``"none"`` (baseline), ``"consec"`` or ``"prdc"`` (section 4.2)
    :param feedback_period: Prdc-VF: episodes from one burst of feedback to the next (2,000)
    :param feedback_per_period: Prdc-VF: feedbacks per burst (10)
    :param convergence_threshold: share of each state's held-out images that must get the
        optimal greedy action for the run to count as converged
    :param replay_size: replay buffer capacity; 0 (default, as in the paper) trains on each
        transition once, as it happens
    :param batch_size: minibatch size when the replay buffer is on
    :param eval_every: also evaluate the greedy policy every this many episodes (0: only at
        the end); the first convergence's episode and time are recorded
    :param seed: seeds the network, the environment, exploration and the trainer
    :param torch_threads: torch's intra-op threads during training
    :param task: the environment's task model and images
    :param network: the Q-network's shape
    """

    learning_rate: float = 0.001
    gamma: float = 0.9
    epsilon: float = 0.2
    episodes: int = 20_000
    voice_feedbacks: int = 100
    target_sync_steps: int = 5
    optimizer: str = "adam"
    feedback: str = "none"
    feedback_period: int = 2000
    feedback_per_period: int = 10
    convergence_threshold: float = 0.95
    replay_size: int = 0
    batch_size: int = 32
    eval_every: int = 0
    seed: int = 0
    torch_threads: int = 1
    task: TableTaskConfig = field(default_factory=TableTaskConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)

    def __post_init__(self) -> None:
        if self.optimizer not in OPTIMIZERS:
            raise UserError(f"unknown optimizer {self.optimizer!r}; use one of {OPTIMIZERS}")
        if self.episodes < 1:
            raise UserError(f"episodes must be at least 1, got {self.episodes}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise UserError(f"epsilon is a probability in [0, 1], got {self.epsilon}")

    def schedule(self) -> FeedbackSchedule:
        """The feedback schedule this configuration describes."""
        return FeedbackSchedule(
            self.feedback, self.voice_feedbacks, self.feedback_period, self.feedback_per_period
        )


# --- the Q-network ---------------------------------------------------------------------------


class QNetwork(nn.Module):
    """CNN Q-network: uint8 HWC images ``(B, 128, 170, 3)`` -> Q-values ``(B, 5)``."""

    def __init__(self, config: NetworkConfig | None = None, n_actions: int = 5) -> None:
        super().__init__()
        self.config = config or NetworkConfig()
        first, second = self.config.channels
        # Leaky ReLUs: with one-sample updates plain ReLUs can all die, leaving a network
        # that outputs the same action for every image (seen here on the easy images).
        self.features = nn.Sequential(
            nn.Conv2d(3, first, kernel_size=5, stride=2),
            nn.LeakyReLU(0.01),
            nn.Conv2d(first, second, kernel_size=3, stride=2),
            nn.LeakyReLU(0.01),
            nn.Flatten(),
        )
        with torch.no_grad():
            n_features = self.features(self.preprocess(torch.zeros(1, *IMAGE_SHAPE))).shape[1]
        self.head = nn.Sequential(
            nn.Linear(n_features, self.config.hidden),
            nn.LeakyReLU(0.01),
            nn.Linear(self.config.hidden, n_actions),
        )
        # Glorot-uniform weights, zero biases: with torch's smaller default initialisation
        # and inputs in [0, 1], SGD at lr 0.001 barely moved within 20,000 episodes here.
        for layer in self.modules():
            if isinstance(layer, nn.Conv2d | nn.Linear):
                nn.init.xavier_uniform_(layer.weight)
                nn.init.zeros_(layer.bias)

    def preprocess(self, images: torch.Tensor) -> torch.Tensor:
        """uint8 HWC -> float CHW in [-1, 1], average-pooled by ``downsample``."""
        scaled = images.permute(0, 3, 1, 2).float().div_(127.5).sub_(1.0)
        return F.avg_pool2d(scaled, self.config.downsample)

    def q_values(self, inputs: torch.Tensor) -> torch.Tensor:
        """Q-values of already preprocessed inputs (see :meth:`preprocess`)."""
        return self.head(self.features(inputs))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.q_values(self.preprocess(images))


def make_optimizer(name: str, parameters, learning_rate: float) -> torch.optim.Optimizer:
    """One of :data:`OPTIMIZERS`, with torch's fused kernel where it has one (much faster for
    the many tiny steps here; same arithmetic), and Adadelta's update compiled for the large
    stacked tensors of a batched ensemble (:mod:`voicereward.rl.fused_adadelta`)."""
    if name == "sgd":
        return torch.optim.SGD(parameters, lr=learning_rate, fused=True)
    if name == "adam":
        return torch.optim.Adam(parameters, lr=learning_rate, fused=True)
    if name == "adagrad":
        return torch.optim.Adagrad(parameters, lr=learning_rate, fused=True)
    if name == "adadelta":
        return FusedAdadelta(parameters, lr=learning_rate)
    raise UserError(f"unknown optimizer {name!r}; use one of {OPTIMIZERS}")


def sync_target(target: nn.Module, online: nn.Module) -> None:
    """theta^- <- theta (cheaper than ``load_state_dict`` for a step this frequent)."""
    with torch.no_grad():
        for target_param, param in zip(target.parameters(), online.parameters(), strict=True):
            target_param.copy_(param)


# --- optional replay buffer ------------------------------------------------------------------


class ReplayBuffer:
    """A ring buffer of transitions (only used when ``replay_size > 0``).

    Observations are stored as indices into the training image bank, not as images.
    """

    def __init__(self, capacity: int, seed: int) -> None:
        self.observations = torch.zeros(capacity, dtype=torch.int64)
        self.next_observations = torch.zeros(capacity, dtype=torch.int64)
        self.actions = torch.zeros(capacity, dtype=torch.int64)
        self.rewards = torch.zeros(capacity)
        self.terminated = torch.zeros(capacity, dtype=torch.bool)
        self.capacity, self.size, self.position = capacity, 0, 0
        self.rng = np.random.default_rng(seed)

    def add(self, obs: int, next_obs: int, action: int, reward: float, terminated: bool) -> None:
        i = self.position
        self.observations[i], self.next_observations[i] = obs, next_obs
        self.actions[i], self.rewards[i], self.terminated[i] = action, reward, terminated
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int) -> tuple[torch.Tensor, ...]:
        """Bank indices of observations, actions, rewards, next observations, terminations."""
        idx = torch.from_numpy(self.rng.integers(self.size, size=batch_size))
        return (
            self.observations[idx],
            self.actions[idx],
            self.rewards[idx],
            self.next_observations[idx],
            self.terminated[idx],
        )


# --- training --------------------------------------------------------------------------------


@dataclass
class TrainResult:
    """What a run produced: the network, the held-out evaluation, and the training record.

    ``feedback_episodes`` counts the episodes where the trainer spoke; ``feedback_given``
    those where it was understood (a value, not None) and so changed the reward.
    ``episode_losses`` is the mean training loss of each episode (NaN before the replay
    buffer fills). ``seconds`` is the training wall time, periodic evaluations left out;
    each evaluation's ``seconds`` is measured the same way.
    """

    config: DQNConfig
    q_network: QNetwork
    per_state_accuracy: dict[str, float]
    converged: bool
    steps: int
    seconds: float
    feedback_episodes: int
    feedback_given: int
    feedback_values: list[float]
    episode_losses: np.ndarray
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    trainer_label: str | None = None

    def first_convergence(self) -> dict[str, Any] | None:
        """The first periodic evaluation that found the policy converged, if any."""
        return next((e for e in self.evaluations if e["converged"]), None)

    def summary(self) -> dict[str, Any]:
        """A JSON-ready summary of the run."""
        first = self.first_convergence()
        return {
            "converged": self.converged,
            "per_state_accuracy": self.per_state_accuracy,
            "convergence_threshold": self.config.convergence_threshold,
            "episodes": self.config.episodes,
            "steps": self.steps,
            "seconds": round(self.seconds, 3),
            "steps_per_second": round(self.steps / self.seconds, 1) if self.seconds else None,
            "feedback": self.config.feedback,
            "trainer": self.trainer_label,
            "feedback_episodes": self.feedback_episodes,
            "feedback_given": self.feedback_given,
            "optimizer": self.config.optimizer,
            "seed": self.config.seed,
            "first_converged_episode": first["episode"] if first else None,
            "first_converged_seconds": first["seconds"] if first else None,
            "config": asdict(self.config),
        }


def train(
    config: DQNConfig,
    trainer: FeedbackTrainer | None = None,
    images: TableImages | None = None,
    on_episode: Callable[[int], None] | None = None,
) -> TrainResult:
    """Train the interactive DQN of Algorithm 1 and evaluate it on held-out images.

    :param config: hyperparameters, task and schedule
    :param trainer: who gives feedback in the scheduled episodes (needed unless the schedule
        is ``"none"``)
    :param images: train/test images; by default ``config.task.images`` (rendered or a folder)
    :param on_episode: called with the number of finished episodes after each one (progress)
    """
    schedule = config.schedule()
    feedback_mask = schedule.mask(config.episodes)
    if feedback_mask.any() and trainer is None:
        raise UserError(f"the {config.feedback!r} schedule needs a trainer (oracle, text, voice)")
    images = images or load_images(config.task.images)
    env = TableBalancingEnv(config.task, split="train", images=images)

    torch.manual_seed(config.seed)
    explore_rng = np.random.default_rng([config.seed, 1])
    q_network = QNetwork(config.network)
    target_network = QNetwork(config.network)
    sync_target(target_network, q_network)
    optimizer = make_optimizer(config.optimizer, q_network.parameters(), config.learning_rate)
    replay = ReplayBuffer(config.replay_size, config.seed) if config.replay_size else None

    # The environment shows the train images; preprocess them once and look each observation
    # up by the image index the environment reports, instead of converting and pooling a
    # 128 x 170 image at every step.
    inputs = q_network.preprocess(torch.from_numpy(np.array(images.train.images)))
    test, gamma = images.test, config.gamma

    episode_losses = np.full(config.episodes, np.nan)
    feedback_values: list[float] = []
    evaluations: list[dict[str, Any]] = []
    feedback_episodes = steps = 0
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    start = time.perf_counter()
    evaluation_seconds = 0.0  # periodic evaluations are left out of the training time
    try:
        for episode in range(config.episodes):
            _, info = env.reset(seed=config.seed if episode == 0 else None)
            obs = info["image_index"]
            loss_sum, loss_count, t = 0.0, 0, 0
            while True:
                # 1. epsilon-greedy; without replay these Q-values are also the prediction
                # that the gradient step trains, so they keep their graph.
                with torch.set_grad_enabled(replay is None):
                    q_values = q_network.q_values(inputs[obs : obs + 1])
                if explore_rng.random() < config.epsilon:
                    action = int(explore_rng.integers(len(STATES)))
                else:
                    action = int(q_values.argmax())

                # 2. act
                _, reward, terminated, truncated, info = env.step(action)
                next_obs = info["image_index"]

                # 3. the human's feedback, once per scheduled episode, after its first action
                if feedback_mask[episode] and t == 0:
                    feedback_episodes += 1
                    value = trainer(info["target_reached"])
                    if value is not None:
                        feedback_values.append(value)
                        reward += value

                # 4-5. TD target and one gradient step
                if replay is None:
                    next_input = inputs[next_obs : next_obs + 1]
                    loss = transition_loss(
                        q_values, action, reward, terminated, next_input, target_network, gamma
                    )
                else:
                    replay.add(obs, next_obs, action, reward, terminated)
                    loss = _replay_loss(replay, inputs, q_network, target_network, config)
                if loss is not None:
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    optimizer.step()
                    loss_sum += loss.item()
                    loss_count += 1

                # 6. target network sync
                steps += 1
                t += 1
                if steps % config.target_sync_steps == 0:
                    sync_target(target_network, q_network)
                if terminated or truncated:
                    break
                obs = next_obs

            if loss_count:
                episode_losses[episode] = loss_sum / loss_count
            if config.eval_every and (episode + 1) % config.eval_every == 0:
                began = time.perf_counter()
                accuracy = state_accuracy(q_network, test.images, test.labels, config.task)
                evaluations.append(
                    {
                        "episode": episode + 1,
                        "seconds": began - start - evaluation_seconds,
                        "converged": is_converged(accuracy, config.convergence_threshold),
                        "per_state_accuracy": accuracy,
                    }
                )
                evaluation_seconds += time.perf_counter() - began
            if on_episode is not None:
                on_episode(episode + 1)
        seconds = time.perf_counter() - start - evaluation_seconds
        accuracy = state_accuracy(q_network, test.images, test.labels, config.task)
    finally:
        torch.set_num_threads(previous_threads)

    return TrainResult(
        config=config,
        q_network=q_network,
        per_state_accuracy=accuracy,
        converged=is_converged(accuracy, config.convergence_threshold),
        steps=steps,
        seconds=seconds,
        feedback_episodes=feedback_episodes,
        feedback_given=len(feedback_values),
        feedback_values=feedback_values,
        episode_losses=episode_losses,
        evaluations=evaluations,
        trainer_label=getattr(trainer, "label", None) if feedback_mask.any() else None,
    )


def _replay_loss(
    replay: ReplayBuffer,
    inputs: torch.Tensor,
    q_network: QNetwork,
    target_network: QNetwork,
    config: DQNConfig,
) -> torch.Tensor | None:
    """MSE on a replayed minibatch, or None until the buffer holds one."""
    if replay.size < config.batch_size:
        return None
    obs, actions, rewards, next_obs, terminated = replay.sample(config.batch_size)
    with torch.no_grad():
        next_value = target_network.q_values(inputs[next_obs]).max(dim=1).values
        targets = td_target(rewards, terminated, next_value, config.gamma)
    return td_loss(q_network.q_values(inputs[obs]), actions, targets)


# --- checkpoints -----------------------------------------------------------------------------


def save_checkpoint(q_network: QNetwork, path: str | Path) -> Path:
    """Save the Q-network's weights as safetensors, with its shape in the file's metadata,
    atomically (:func:`voicereward.files.write_atomic`): a full disk leaves the old file or
    none, and raises :class:`voicereward.files.StorageError`."""
    from safetensors import SafetensorError
    from safetensors.torch import save

    from voicereward.files import StorageError, write_atomic

    path = Path(path)
    tensors = {k: v.detach().contiguous() for k, v in q_network.state_dict().items()}
    try:
        data = save(tensors, metadata={"network": json.dumps(asdict(q_network.config))})
        return write_atomic(path, data)
    except SafetensorError as exc:
        raise StorageError(f"cannot write the checkpoint {path}: {exc}") from exc


def load_checkpoint(path: str | Path) -> QNetwork:
    """Rebuild a Q-network saved by :func:`save_checkpoint`."""
    from safetensors import safe_open
    from safetensors.torch import load_file

    path = Path(path)
    if not path.is_file():
        raise UserError(f"checkpoint {path} does not exist")
    with safe_open(str(path), framework="pt") as handle:
        shape = json.loads(handle.metadata()["network"])
    q_network = QNetwork(NetworkConfig(**shape | {"channels": tuple(shape["channels"])}))
    q_network.load_state_dict(load_file(str(path)))
    return q_network


# --- run outputs -----------------------------------------------------------------------------


def plot_loss_curve(result: TrainResult, path: str | Path, window: int = 200) -> Path:
    """Training loss per episode (faint) and its moving average, feedback episodes shaded."""
    from voicereward import plots

    losses = result.episode_losses
    window = max(1, min(window, len(losses)))
    episodes = np.arange(1, len(losses) + 1)
    finite = np.where(np.isfinite(losses), losses, 0.0)
    counts = np.convolve(np.isfinite(losses), np.ones(window), mode="valid")
    average = np.convolve(finite, np.ones(window), mode="valid") / np.maximum(counts, 1)

    figure, axes = plots.subplots(figsize=(8, 3.5))
    axes.plot(episodes, losses, color="tab:blue", alpha=0.25, linewidth=0.5, label="episode")
    axes.plot(episodes[window - 1 :], average, color="tab:blue", label=f"mean of {window}")
    for episode in result.config.schedule().episodes(len(losses)):
        axes.axvspan(episode + 0.5, episode + 1.5, color="tab:orange", alpha=0.3, linewidth=0)
    axes.set_yscale("log")
    axes.set_xlabel("episode")
    axes.set_ylabel("training loss (MSE)")
    axes.set_title(
        f"{result.config.optimizer}, feedback {result.config.feedback} (shaded), "
        f"seed {result.config.seed}: {'converged' if result.converged else 'not converged'}"
    )
    axes.legend(loc="upper right")
    return plots.save(figure, path, dpi=120)


def save_run(result: TrainResult, out_dir: str | Path) -> dict[str, Path]:
    """Write ``q_network.safetensors``, ``loss_curve.png`` and ``summary.json`` to a folder."""
    from voicereward.files import write_json

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {
        "checkpoint": save_checkpoint(result.q_network, out_dir / "q_network.safetensors"),
        "loss_curve": plot_loss_curve(result, out_dir / "loss_curve.png"),
        "summary": out_dir / "summary.json",
    }
    summary = result.summary() | {"files": {k: p.name for k, p in paths.items()}}
    write_json(paths["summary"], summary)  # atomic: a full disk leaves no half summary
    return paths
