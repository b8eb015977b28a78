"""Many DQN runs in one process: the seeds of a setting trained in lockstep, batched.

:func:`voicereward.rl.dqn.train` makes one gradient step per transition on a batch of one: at
that size torch spends its time dispatching tiny operations, not computing. This module runs
``K`` independent runs at once, so each tensor operation does ``K`` runs' work:

- **Stacked weights** (:class:`StackedQNetworks`): the ``K`` Q-networks' parameters live in one
  tensor per layer. Each layer runs as one batched matrix product (``torch.baddbmm``):
  convolutions over unfolded patches (im2col), linear layers with weights stored
  ``(K, in, out)`` so their gradients come out contiguous. Measured here on 2 cores: the
  stacked linear layout ~1.6x faster than ``torch.func.vmap`` over ``functional_call``, and
  im2col ~2x faster than one grouped convolution (``groups=K``) for these small layers.
- **One optimizer over the stacks**: SGD, Adam, Adagrad and Adadelta are elementwise, so
  :func:`voicereward.rl.dqn.make_optimizer` applied to stacked tensors performs exactly each
  run's own update. The loss is the *sum* of the runs' squared TD errors (target and error
  from :mod:`voicereward.rl.td`, as in ``dqn.train``): run ``k``'s slice of the gradient is
  run ``k``'s gradient alone.
- **Lockstep in transitions**: at tick ``i`` every unfinished run makes its ``i``-th
  transition. So all runs share the step counter that drives the target-network sync (every
  5 steps) and the optimizers' step counts, as they would one by one. A run that has finished
  its episodes is frozen (its weights copied out) and its slice is left idle; once half the
  slices are idle, the stacks and the optimizer state are compacted to the unfinished runs
  (:func:`compact`).

What stays **per run**, exactly as in :func:`voicereward.rl.dqn.train`: the network's initial
weights (``torch.manual_seed(seed)`` then :class:`~voicereward.rl.dqn.QNetwork`), the
environment's random stream (gymnasium's ``np_random(seed)``, drawing the start state and
each image as :class:`~voicereward.rl.env.TableBalancingEnv` does), the exploration generator
(``default_rng([seed, 1])``), the feedback schedule and trainer, and the optimizer state
(its slice of the stacks). The environment is stepped with the environment module's own
vectorised :func:`~voicereward.rl.env.transition`. The result therefore equals running the
seeds one by one up to floating-point noise (batched products sum in another order than
single convolutions); ``tests/test_ensemble.py`` checks this against
:func:`voicereward.rl.dqn.train`.

Limits: every run of an ensemble shares the optimizer, learning rate, gamma, target sync,
network shape and task model (they may differ in seed, feedback schedule, episodes and
images: runs of different image sets draw from their own part of one concatenated bank, so
e.g. every nuisance level of a difficulty sweep trains in one ensemble); no replay buffer and
no periodic evaluation (``replay_size=0``, ``eval_every=0``, the paper's setting).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium.utils import seeding
from torch import nn

from voicereward.errors import UserError
from voicereward.rl.dqn import DQNConfig, QNetwork, TrainResult, make_optimizer
from voicereward.rl.env import ImageConfig, TableTaskConfig, load_images, transition
from voicereward.rl.evaluation import is_converged, state_accuracy
from voicereward.rl.feedback import FeedbackTrainer
from voicereward.rl.images import STATES, TableImages
from voicereward.rl.td import td_loss, td_target

# Parameter-free layers that act per element or per channel, so they apply unchanged to the
# members' outputs laid side by side (channel groups, or rows of a batched product).
_CHANNELWISE = (
    nn.ReLU,
    nn.LeakyReLU,
    nn.ELU,
    nn.GELU,
    nn.SiLU,
    nn.Tanh,
    nn.Sigmoid,
    nn.MaxPool2d,
    nn.AvgPool2d,
)

# Fields that may differ between the runs of one ensemble; all others must be equal.
PER_RUN_FIELDS = ("seed", "feedback", "episodes")
# ... and the task's images (``task.images``), each run drawing from its own image set.


class StackedQNetworks:
    """``K`` Q-networks of one shape, weights stacked per layer, evaluated in one pass.

    Supports the layer types :class:`~voicereward.rl.dqn.QNetwork` is built from (``Conv2d``,
    ``Linear``, ``Flatten``, elementwise activations, pooling), taken in registration order,
    which is the order ``QNetwork.q_values`` applies them.

    :param networks: the ``K`` networks to stack (copied; they are not modified)
    """

    def __init__(self, networks: Sequence[QNetwork]) -> None:
        self.size = len(networks)
        self.template = networks[0]
        per_network = [_leaf_layers(net) for net in networks]
        self.layers: list[tuple[str, nn.Module, list[torch.Tensor]]] = []
        for named in zip(*per_network, strict=True):
            name, module = named[0]
            modules = [m for _, m in named]
            if isinstance(module, nn.Conv2d):
                if module.groups != 1 or module.padding_mode != "zeros":
                    raise UserError("the ensemble trainer supports plain (ungrouped) Conv2d only")
                tensors = [
                    torch.cat([m.weight.detach() for m in modules]),  # (K*out, in, kh, kw)
                    torch.cat([m.bias.detach() for m in modules]),  # (K*out,)
                ]
            elif isinstance(module, nn.Linear):
                tensors = [
                    torch.stack([m.weight.detach().T for m in modules]).contiguous(),  # (K,in,out)
                    torch.stack([m.bias.detach()[None] for m in modules]),  # (K, 1, out)
                ]
            elif isinstance(module, (nn.Flatten, *_CHANNELWISE)):
                tensors = []
            else:
                raise UserError(f"the ensemble trainer cannot stack a {type(module).__name__}")
            self.layers.append((name, module, [t.clone() for t in tensors]))

    def parameters(self) -> list[torch.Tensor]:
        """The stacked parameter tensors (give them to one optimizer)."""
        return [t for _, _, tensors in self.layers for t in tensors]

    def requires_grad_(self) -> StackedQNetworks:
        """Make the stacks trainable leaves."""
        for tensor in self.parameters():
            tensor.requires_grad_(True)
        return self

    def clone(self) -> StackedQNetworks:
        """A detached copy (e.g. the target networks)."""
        copy = object.__new__(StackedQNetworks)
        copy.size, copy.template = self.size, self.template
        copy.layers = [(n, m, [t.detach().clone() for t in ts]) for n, m, ts in self.layers]
        return copy

    def select(self, members: Sequence[int]) -> StackedQNetworks:
        """A detached copy holding only ``members`` (positions in this stack), in that order."""
        copy = object.__new__(StackedQNetworks)
        copy.size, copy.template = len(members), self.template
        copy.layers = []
        for name, module, tensors in self.layers:
            take = _member_rows(module, members)
            copy.layers.append((name, module, [take(t.detach()) for t in tensors]))
        return copy

    def parameter_takers(self, members: Sequence[int]) -> list[Callable[[Any], Any]]:
        """For each of :meth:`parameters`, a function that keeps ``members``' part of any
        tensor shaped like that parameter (e.g. an optimizer's moment estimates)."""
        return [_member_rows(m, members) for _, m, tensors in self.layers for _ in tensors]

    def copy_from(self, other: StackedQNetworks) -> None:
        """theta^- <- theta for every member at once."""
        with torch.no_grad():
            torch._foreach_copy_(self.parameters(), [t.detach() for t in other.parameters()])

    def first_layer_patches(self, inputs: torch.Tensor) -> torch.Tensor:
        """The first convolution's unfolded input patches of ``inputs`` ``(N, C, H, W)``.

        The inputs are a fixed image bank, so the trainer unfolds every image once and then
        only gathers rows: unfolding was the largest cost of a training step.
        """
        _, module, _ = self.layers[0]
        if not isinstance(module, nn.Conv2d):
            raise UserError("the first layer of the network is not a convolution")
        return _unfold(inputs, module)

    def q_values(self, inputs: torch.Tensor) -> torch.Tensor:
        """Member ``k``'s Q-values of ``inputs[k]``: preprocessed ``(K, C, H, W)`` -> ``(K, A)``."""
        return self._forward(inputs, None, tuple(inputs.shape[2:]))

    def q_values_of_patches(
        self, first_patches: torch.Tensor, image_size: tuple[int, int]
    ) -> torch.Tensor:
        """As :meth:`q_values`, from the inputs' :meth:`first_layer_patches` ``(K, ., .)``
        and the inputs' ``(H, W)``."""
        return self._forward(None, first_patches, image_size)

    def _forward(
        self,
        inputs: torch.Tensor | None,
        first_patches: torch.Tensor | None,
        image_size: tuple[int, int],
    ) -> torch.Tensor:
        k = self.size
        hidden, size = inputs, image_size
        for index, (_, module, tensors) in enumerate(self.layers):
            if isinstance(module, nn.Conv2d):
                use_given = index == 0 and first_patches is not None
                patches = first_patches if use_given else _gather_patches(hidden, module)
                hidden, size = _stacked_conv2d(patches, size, tensors[0], tensors[1], module)
            elif isinstance(module, _CHANNELWISE):
                hidden = module(hidden)
                if isinstance(module, nn.MaxPool2d | nn.AvgPool2d):
                    size = tuple(hidden.shape[2:])
            elif isinstance(module, nn.Flatten):
                hidden = hidden.reshape(k, 1, -1)  # each member's (C, H, W) in nn.Flatten order
            else:
                hidden = torch.baddbmm(tensors[1], hidden, tensors[0])
        return hidden.reshape(k, -1)

    def member(self, index: int) -> QNetwork:
        """Member ``index`` as an ordinary :class:`~voicereward.rl.dqn.QNetwork`."""
        state = {}
        for name, module, tensors in self.layers:
            if isinstance(module, nn.Conv2d):
                out = module.out_channels
                state[f"{name}.weight"] = tensors[0][index * out : (index + 1) * out]
                state[f"{name}.bias"] = tensors[1][index * out : (index + 1) * out]
            elif isinstance(module, nn.Linear):
                state[f"{name}.weight"] = tensors[0][index].T
                state[f"{name}.bias"] = tensors[1][index, 0]
        network = QNetwork(self.template.config, n_actions=self.template.head[-1].out_features)
        network.load_state_dict({k: v.detach().clone().contiguous() for k, v in state.items()})
        return network


def _member_rows(module: nn.Module, members: Sequence[int]) -> Callable[[Any], Any]:
    """A function keeping ``members``' rows of a stacked weight or bias of ``module``: a
    convolution stacks its members' output channels on dim 0, a linear layer its members."""
    index = torch.as_tensor(list(members), dtype=torch.long)
    if isinstance(module, nn.Conv2d):
        index = (index[:, None] * module.out_channels + torch.arange(module.out_channels)).ravel()

    def take(tensor: torch.Tensor) -> torch.Tensor:
        return tensor.index_select(0, index).clone()

    return take


def _unfold(inputs: torch.Tensor, like: nn.Conv2d) -> torch.Tensor:
    """im2col: ``(N, C, H, W)`` -> ``(N, C * kh * kw, H' * W')`` patches for ``like``."""
    return F.unfold(
        inputs, like.kernel_size, dilation=like.dilation, padding=like.padding, stride=like.stride
    )


def _gather_patches(inputs: torch.Tensor, like: nn.Conv2d) -> torch.Tensor:
    """The same patches as :func:`_unfold`, gathered with a fixed index.

    For the small maps between layers this is ~6x faster than ``F.unfold`` on one thread, and
    its backward (``index_add``) ~2x faster than ``F.fold`` (measured for 64 members).
    """
    pad_h, pad_w = like.padding
    if pad_h or pad_w:
        inputs = F.pad(inputs, (pad_w, pad_w, pad_h, pad_h))
    members, channels, height, width = inputs.shape
    index = _patch_index(channels, height, width, like.kernel_size, like.dilation, like.stride)
    gathered = inputs.reshape(members, -1).index_select(1, index.view(-1))
    return gathered.view(members, *index.shape)


@functools.lru_cache(maxsize=32)
def _patch_index(
    channels: int,
    height: int,
    width: int,
    kernel: tuple[int, int],
    dilation: tuple[int, int],
    stride: tuple[int, int],
) -> torch.Tensor:
    """Where each entry of ``F.unfold``'s output ``(C * kh * kw, L)`` comes from in the
    flattened ``(C, H, W)`` input: the unfold of the input's own positions."""
    positions = torch.arange(channels * height * width, dtype=torch.float64)
    patches = F.unfold(
        positions.view(1, channels, height, width), kernel, dilation=dilation, stride=stride
    )
    return patches[0].long()


def _stacked_conv2d(
    patches: torch.Tensor,
    image_size: tuple[int, int],
    weight: torch.Tensor,
    bias: torch.Tensor,
    like: nn.Conv2d,
) -> tuple[torch.Tensor, tuple[int, int]]:
    """Member ``k``'s convolution of its input, as one batched product over the input's
    unfolded ``patches`` (im2col) ``(K, C * kh * kw, H' * W')``; the input is ``image_size``
    ``(H, W)``. Returns ``(K, out, H', W')`` and ``(H', W')``."""
    k, out = patches.shape[0], like.out_channels
    outputs = torch.baddbmm(bias.view(k, out, 1), weight.view(k, out, -1), patches)
    sizes = tuple(
        (size + 2 * pad - dil * (kernel - 1) - 1) // stride + 1
        for size, pad, dil, kernel, stride in zip(
            image_size, like.padding, like.dilation, like.kernel_size, like.stride, strict=True
        )
    )
    return outputs.view(k, out, *sizes), sizes


def held_out_accuracy(
    network: QNetwork, test_inputs: torch.Tensor, labels: np.ndarray, task: TableTaskConfig
) -> dict[str, float]:
    """Per state, the share of images whose greedy action is optimal: the grading of
    :func:`voicereward.rl.evaluation.state_accuracy`, on inputs already preprocessed by
    :meth:`QNetwork.preprocess`, in one forward pass.
    """
    return state_accuracy(network, test_inputs, labels, task, chunk=None, preprocessed=True)


def _leaf_layers(network: nn.Module) -> list[tuple[str, nn.Module]]:
    return [(name, m) for name, m in network.named_modules() if not list(m.children())]


def check_compatible(configs: Sequence[DQNConfig]) -> None:
    """Raise :class:`UserError` unless these runs can share one ensemble."""
    if not configs:
        raise UserError("an ensemble needs at least one run")
    first = configs[0]
    shared = [
        dataclasses.replace(
            c,
            task=dataclasses.replace(c.task, images=first.task.images),
            **{f: getattr(first, f) for f in PER_RUN_FIELDS},
        )
        for c in configs
    ]
    if any(s != shared[0] for s in shared):
        raise UserError(
            f"runs of one ensemble may differ only in {', '.join(PER_RUN_FIELDS)} and their "
            "images; group them by optimizer and hyperparameters"
        )
    if configs[0].replay_size or configs[0].eval_every:
        raise UserError("the ensemble trainer needs replay_size=0 and eval_every=0")


class _RunStreams:
    """Run ``k``'s own random streams and bookkeeping, as :func:`dqn.train` keeps them."""

    def __init__(self, config: DQNConfig, indices_by_state: list[np.ndarray]) -> None:
        self.config = config
        self.env_rng = seeding.np_random(config.seed)[0]  # what env.reset(seed=seed) creates
        self.explore_rng = np.random.default_rng([config.seed, 1])
        self.indices_by_state = indices_by_state
        self.feedback_mask = config.schedule().mask(config.episodes)

    def show(self, state_index: int) -> int:
        """The environment's draw of an image of a state (TableBalancingEnv._show)."""
        indices = self.indices_by_state[state_index]
        return int(indices[self.env_rng.integers(len(indices))])

    def reset(self) -> tuple[int, int]:
        """The environment's reset: a uniform start state and an image of it."""
        state_index = int(self.env_rng.integers(len(STATES)))
        return state_index, self.show(state_index)

    def act(self, greedy_action: int) -> int:
        """Epsilon-greedy with the run's own generator (same draws as dqn.train)."""
        if self.explore_rng.random() < self.config.epsilon:
            return int(self.explore_rng.integers(len(STATES)))
        return greedy_action


def compact(
    online: StackedQNetworks,
    target: StackedQNetworks,
    optimizer: torch.optim.Optimizer,
    keep: Sequence[int],
    config: DQNConfig,
) -> tuple[StackedQNetworks, StackedQNetworks, torch.optim.Optimizer]:
    """The networks and optimizer of the members ``keep`` only, their state carried over.

    Finished runs would otherwise be computed (and masked out) until the last run ends.
    The optimizers here are elementwise, so each member's state (moments, step count) is its
    slice of the stacked state; scalar entries such as ``step`` are shared and copied.
    """
    new_online = online.select(keep).requires_grad_()
    new_target = target.select(keep)
    new_optimizer = make_optimizer(config.optimizer, new_online.parameters(), config.learning_rate)
    takers = online.parameter_takers(keep)
    for old, new, take in zip(online.parameters(), new_online.parameters(), takers, strict=True):
        state = optimizer.state.get(old)
        if not state:
            continue
        new_optimizer.state[new] = {
            name: (
                (take(value) if value.shape == old.shape else value.clone())
                if torch.is_tensor(value)
                else value
            )
            for name, value in state.items()
        }
    return new_online, new_target, new_optimizer


def train_ensemble(
    configs: Sequence[DQNConfig],
    trainers: Sequence[FeedbackTrainer | None] | None = None,
    images: TableImages | Mapping[ImageConfig, TableImages] | None = None,
    on_episodes: Callable[[int], None] | None = None,
    threads: int | None = None,
) -> list[TrainResult]:
    """Train several runs at once; each result equals ``dqn.train(config, trainer, images)``.

    :param configs: the runs (see :func:`check_compatible` for what they must share)
    :param trainers: one feedback trainer per run (``None`` where its schedule is ``none``)
    :param images: train/test images of every run, or of each image configuration (runs
        whose ``task.images`` is not in the mapping load theirs); by default each run's
        ``task.images``
    :param on_episodes: called with the number of episodes finished (over all runs) since the
        previous call, for a progress display
    :param threads: torch's intra-op threads for the ensemble (default: the runs'
        ``torch_threads``). Speed only: a member's arithmetic never mixes with another's, so
        the results do not depend on it (checked bit for bit in the tests). One process with
        two threads trained more runs per second on 2 cores than two one-thread processes,
        which compete for the shared cache.
    :return: one :class:`~voicereward.rl.dqn.TrainResult` per run, in order. ``seconds`` is the
        ensemble's training wall time divided by the number of runs (each run's share)
    """
    check_compatible(configs)
    trainers = list(trainers) if trainers is not None else [None] * len(configs)
    if len(trainers) != len(configs):
        raise UserError("give one trainer per run")
    first = configs[0]
    task, size = first.task, len(configs)
    # One training bank for all runs: each image set's train images, concatenated; a run
    # draws from its own set's part (the same draws as alone: only the offset differs).
    if isinstance(images, TableImages):
        given = {c.task.images: images for c in configs}
    else:
        given = dict(images or {})
    image_sets: dict[ImageConfig, TableImages] = {}
    for config in configs:
        wanted = config.task.images
        if wanted not in image_sets:
            image_sets[wanted] = given[wanted] if wanted in given else load_images(wanted)
    offsets, start = {}, 0
    for image_config, image_set in image_sets.items():
        offsets[image_config], start = start, start + len(image_set.train)
    bank_images = np.concatenate([np.asarray(s.train.images) for s in image_sets.values()])
    streams = [
        _RunStreams(
            c,
            [
                offsets[c.task.images] + image_sets[c.task.images].train.indices_of(s)
                for s in range(len(STATES))
            ],
        )
        for c in configs
    ]
    for stream, trainer in zip(streams, trainers, strict=True):
        if stream.feedback_mask.any() and trainer is None:
            raise UserError(f"the {stream.config.feedback!r} schedule needs a trainer")

    members = []
    for config in configs:
        torch.manual_seed(config.seed)  # same initial weights as dqn.train for this seed
        members.append(QNetwork(config.network))
    online = StackedQNetworks(members).requires_grad_()
    target = online.clone()
    optimizer = make_optimizer(first.optimizer, online.parameters(), first.learning_rate)
    inputs = members[0].preprocess(torch.from_numpy(bank_images))
    patches = online.first_layer_patches(inputs)  # one row per bank image
    image_size = tuple(inputs.shape[2:])
    state_levels = np.array(task.state_levels)
    action_levels = np.array(task.action_levels)
    level_to_state = {level: i for i, level in enumerate(task.state_levels)}

    # Per-position bookkeeping over the stacked members; position k trains run run_of[k]
    # (positions shrink when finished runs are compacted away).
    run_of = np.arange(size)
    state = np.zeros(size, dtype=np.int64)
    obs = np.zeros(size, dtype=np.int64)
    for k, stream in enumerate(streams):
        state[k], obs[k] = stream.reset()
    obs_patches = torch.index_select(patches, 0, torch.from_numpy(obs))
    step_in_episode = np.zeros(size, dtype=np.int64)
    episode = np.zeros(size, dtype=np.int64)
    episodes_total = np.array([c.episodes for c in configs])
    active = np.ones(size, dtype=bool)
    loss_sum = np.zeros(size)
    # Per-run results, indexed by run.
    losses = [np.full(c.episodes, np.nan) for c in configs]
    feedback_values: list[list[float]] = [[] for _ in configs]
    feedback_episodes = np.zeros(size, dtype=np.int64)
    steps = np.zeros(size, dtype=np.int64)
    finished: list[QNetwork | None] = [None] * size

    previous_threads = torch.get_num_threads()
    torch.set_num_threads(threads or first.torch_threads)
    start = time.perf_counter()
    tick = 0
    try:
        while active.any():
            # 1. every run's Q-values of its own image; epsilon-greedy with its own generator
            q_values = online.q_values_of_patches(obs_patches, image_size)
            greedy = q_values.detach().argmax(dim=1).numpy()
            actions = greedy.copy()
            for k in np.flatnonzero(active):
                actions[k] = streams[run_of[k]].act(int(greedy[k]))

            # 2. the environment model, all runs at once; then each run's image draw
            next_level, rewards, terminated = transition(
                state_levels[state], action_levels[actions], task
            )
            next_state = np.array([level_to_state[int(v)] for v in next_level])
            next_obs = obs.copy()
            for k in np.flatnonzero(active):
                next_obs[k] = streams[run_of[k]].show(int(next_state[k]))
            rewards = rewards.astype(np.float64)

            # 3. feedback in the scheduled episodes, after their first action
            for k in np.flatnonzero(active & (step_in_episode == 0)):
                run = run_of[k]
                if streams[run].feedback_mask[episode[k]]:
                    feedback_episodes[run] += 1
                    value = trainers[run](bool(terminated[k]))
                    if value is not None:
                        feedback_values[run].append(value)
                        rewards[k] += value

            # 4-5. TD targets and one gradient step for every run (finished runs masked out)
            reward_tensor = torch.from_numpy(rewards).float()
            with torch.no_grad():
                next_patches = torch.index_select(patches, 0, torch.from_numpy(next_obs))
                next_q = target.q_values_of_patches(next_patches, image_size).max(dim=1).values
            targets = td_target(reward_tensor, torch.from_numpy(terminated), next_q, first.gamma)
            squared_errors = td_loss(q_values, torch.from_numpy(actions), targets, "none")
            optimizer.zero_grad(set_to_none=True)
            (squared_errors * torch.from_numpy(active)).sum().backward()
            optimizer.step()
            loss_sum += np.where(active, squared_errors.detach().numpy(), 0.0)

            # 6. target sync on the shared step counter
            tick += 1
            steps[run_of] += active
            step_in_episode += active
            if tick % first.target_sync_steps == 0:
                target.copy_from(online)

            # episode ends: record the loss, reset, or freeze a run that is done
            truncated = ~terminated & (step_in_episode >= task.max_steps)
            ended = active & (terminated | truncated)
            state, obs, obs_patches = next_state, next_obs, next_patches
            for k in np.flatnonzero(ended):
                run = run_of[k]
                losses[run][episode[k]] = loss_sum[k] / step_in_episode[k]
                loss_sum[k], step_in_episode[k] = 0.0, 0
                episode[k] += 1
                if episode[k] == episodes_total[k]:
                    active[k] = False
                    finished[run] = online.member(int(k))
                else:
                    state[k], obs[k] = streams[run].reset()
            restarted = np.flatnonzero(ended & active)
            if restarted.size:  # their new first images
                new_first = patches.index_select(0, torch.from_numpy(obs[restarted]))
                obs_patches.index_copy_(0, torch.from_numpy(restarted), new_first)
            if on_episodes is not None and ended.any():
                on_episodes(int(ended.sum()))
            if active.any() and active.sum() <= len(active) // 2:
                # Most members are done: drop them from the stacks rather than compute them.
                keep = np.flatnonzero(active)
                online, target, optimizer = compact(online, target, optimizer, keep, first)
                obs_patches = obs_patches[torch.from_numpy(keep)]
                run_of, state, obs, step_in_episode, episode, episodes_total, loss_sum = (
                    array[keep]
                    for array in (
                        run_of,
                        state,
                        obs,
                        step_in_episode,
                        episode,
                        episodes_total,
                        loss_sum,
                    )
                )
                active = active[keep]
        seconds = (time.perf_counter() - start) / size
        # Held-out evaluation on the preprocessed test bank: the same grading as dqn.train's,
        # without converting the images again for every run.
        test_inputs = {
            image_config: members[0].preprocess(torch.from_numpy(np.array(s.test.images)))
            for image_config, s in image_sets.items()
        }
        results = []
        for k, config in enumerate(configs):
            test = image_sets[config.task.images].test
            accuracy = held_out_accuracy(
                finished[k], test_inputs[config.task.images], test.labels, task
            )
            results.append(
                TrainResult(
                    config=config,
                    q_network=finished[k],
                    per_state_accuracy=accuracy,
                    converged=is_converged(accuracy, config.convergence_threshold),
                    steps=int(steps[k]),
                    seconds=seconds,
                    feedback_episodes=int(feedback_episodes[k]),
                    feedback_given=len(feedback_values[k]),
                    feedback_values=feedback_values[k],
                    episode_losses=losses[k],
                    trainer_label=(
                        getattr(trainers[k], "label", None)
                        if streams[k].feedback_mask.any()
                        else None
                    ),
                )
            )
    finally:
        torch.set_num_threads(previous_threads)
    return results
