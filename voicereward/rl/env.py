"""The table-balancing task as a gymnasium environment (registered as :data:`ENV_ID`).

A robot and a human carry a table. Each episode starts from a random *human action state*:
the human has lifted or lowered their end, and the robot sees the table in an image from its
lower camera (:mod:`voicereward.rl.images`). The robot answers with one of five knee actions
and is rewarded by Table 1 of the paper (or not at all: see *Reward modes* below).

**Interpretation of the paper** (it leaves the dynamics implicit; every piece below is a
field of :class:`TableTaskConfig`):

- *State*: the height difference ``d`` in levels, far (human) end minus near (robot) end,
  ``d in {-2, ..., 2}``: state names :data:`STATES` = downdown, down, keep, up, upup, index
  ``d + 2``. The observation is a 128 x 170 x 3 uint8 image (HWC) of a random image of ``d``
  from the image bank; the agent never sees ``d`` itself.
- *Actions*: :data:`ACTIONS` = downdown, down, keep, up, upup (index 0..4), moving the robot's
  end by ``a`` = -2, -1, 0, +1, +2 levels (``action_levels``).
- *Dynamics*: ``d' = clip(d - a, -2, 2)``: raising the robot's end by ``a`` levels cancels
  ``a`` levels of the human's lift. The optimal policy mirrors the human, ``a = d``, reaching
  balance in one step.
- *Rewards* (Table 1, :class:`RewardTable`): ``-0.5`` for an *undefined* action, one that
  moves the table against the human's action (``a`` of the opposite sign to ``d``, e.g.
  ``down`` in state ``upup``); else ``+0.5`` on reaching the target (balanced, ``d' = 0``) and
  ``-0.3`` on reaching any other state.
- *Episode end*: terminated on balance; truncated after ``max_steps`` steps (default 4).

**Reward modes** (:data:`REWARD_MODES`, ``TableTaskConfig.reward_mode``, or
``gymnasium.make(ENV_ID, reward=...)``): how much the environment itself tells the learner.
The dynamics, termination and truncation are the same in every mode; only the reward differs.

- ``"table1"`` (the default): Table 1 above, the paper's task. Its reward already says at every
  step what a trainer would say, so feedback adds little information here;
- ``"none"``: reward 0.0 on every step. The trainer is the only teacher, as on a real robot,
  where nobody has written a reward function and only the person knows what "balanced" means;
- ``"sparse"``: ``rewards.target`` (+0.5) on reaching balance and 0.0 otherwise: the
  environment says when the task is done, never what went wrong.

The pure functions :func:`transition` and :func:`optimal_action` hold the whole model and
work elementwise on numpy arrays too, so a batched trainer can step many worlds at once
without this class.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np

from voicereward.errors import UserError
from voicereward.rl.images import (
    IMAGE_SHAPE,
    STATES,
    TableImages,
    load_image_folder,
    render_split,
    split_bank,
)

ENV_ID = "voicereward/TableBalancing-v0"
"""The id under which importing this module registers :class:`TableBalancingEnv`."""

ACTIONS = ("downdown", "down", "keep", "up", "upup")
"""Robot knee actions, index ``i`` moves the robot's end by ``i - 2`` levels."""

REWARD_MODES = ("table1", "none", "sparse")
"""What the environment rewards (module docstring): Table 1, nothing, or only balance."""


@dataclass(frozen=True)
class RewardTable:
    """Table 1 of the paper: the environment's reward for one step.

    :param target: reaching the target (balanced) state
    :param non_target: reaching any other state
    :param undefined: an action that moves the table against the human's action
    """

    target: float = 0.5
    non_target: float = -0.3
    undefined: float = -0.5


@dataclass(frozen=True)
class ImageConfig:
    """Where the observation images come from.

    :param folder: a folder of real images with one sub-folder per state; ``None`` renders
    :param train_per_class: rendered training images per state
    :param test_per_class: rendered held-out images per state
    :param nuisance: rendered nuisance variation, 0 (clean, easy) to 1 (heavy). At the
        default 0.5 the default CNN, trained as a plain classifier one image per step, reached
        96-100% per state on held-out images in 16,000 steps; at 1.0 it stayed at 80-90% on
        some states, too hard for a 20,000-episode run
    :param seed: fixes the rendered images, or the split of a folder
    :param test_fraction: held-out share of a folder's images
    """

    folder: str | None = None
    train_per_class: int = 200
    test_per_class: int = 100
    nuisance: float = 0.5
    seed: int = 0
    test_fraction: float = 0.3


@dataclass(frozen=True)
class TableTaskConfig:
    """The whole task model: levels, dynamics bounds, rewards, step limit, images.

    :param state_levels: ``d`` shown by each state of :data:`STATES`
    :param action_levels: levels each action of :data:`ACTIONS` raises the robot's end
    :param target_level: the balanced state's ``d``
    :param rewards: Table 1
    :param max_steps: steps before an unbalanced episode is truncated
    :param images: observation images
    :param reward_mode: one of :data:`REWARD_MODES`: ``"table1"`` (``rewards`` on every
        step), ``"none"`` (0.0 on every step) or ``"sparse"`` (``rewards.target`` on reaching
        balance, else 0.0)
    """

    state_levels: tuple[int, ...] = (-2, -1, 0, 1, 2)
    action_levels: tuple[int, ...] = (-2, -1, 0, 1, 2)
    target_level: int = 0
    rewards: RewardTable = field(default_factory=RewardTable)
    max_steps: int = 4
    images: ImageConfig = field(default_factory=ImageConfig)
    reward_mode: str = "table1"

    def __post_init__(self) -> None:
        if self.reward_mode not in REWARD_MODES:
            raise UserError(
                f"unknown reward mode {self.reward_mode!r}; use one of {', '.join(REWARD_MODES)}"
            )


def is_undefined(level: np.ndarray | int, action_level: np.ndarray | int) -> np.ndarray:
    """Whether an action moves the table against the human's action (opposite signs)."""
    return np.asarray(level) * np.asarray(action_level) < 0


def transition(
    level: np.ndarray | int, action_level: np.ndarray | int, task: TableTaskConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of the task model, elementwise, rewarded as ``task.reward_mode`` says.

    :return: next level ``d'``, reward (float64), and whether the episode terminates (balance)
    """
    level, action_level = np.asarray(level), np.asarray(action_level)
    lowest, highest = min(task.state_levels), max(task.state_levels)
    next_level = np.clip(level - action_level, lowest, highest)
    undefined = is_undefined(level, action_level)
    balanced = next_level == task.target_level
    rewards = task.rewards
    if task.reward_mode == "none":
        reward = np.zeros(np.shape(balanced))
    elif task.reward_mode == "sparse":
        reward = np.where(balanced, float(rewards.target), 0.0)
    else:
        reward = np.where(
            undefined, rewards.undefined, np.where(balanced, rewards.target, rewards.non_target)
        )
    return next_level, reward, balanced


def outcome_table(task: TableTaskConfig) -> list[list[tuple[int, float, bool, bool]]]:
    """:func:`transition` tabulated: ``table[state][action]`` = (next state index, reward,
    balanced, undefined). Looking a step up is much cheaper than computing it with numpy."""
    levels = np.array(task.state_levels)[:, None]
    action_levels = np.array(task.action_levels)[None, :]
    next_level, reward, balanced = transition(levels, action_levels, task)
    undefined = is_undefined(levels, action_levels)
    return [
        [
            (
                task.state_levels.index(int(next_level[s, a])),
                float(reward[s, a]),
                bool(balanced[s, a]),
                bool(undefined[s, a]),
            )
            for a in range(len(task.action_levels))
        ]
        for s in range(len(task.state_levels))
    ]


def optimal_action(state_index: int, task: TableTaskConfig) -> int:
    """The action index that balances a state in one step (the mirror of the human)."""
    needed = task.state_levels[state_index] - task.target_level
    if needed not in task.action_levels:
        raise UserError(f"no action balances state {STATES[state_index]!r} in one step")
    return task.action_levels.index(needed)


def _balancing_action(state_index: int, task: TableTaskConfig) -> int | None:
    """:func:`optimal_action`, or ``None`` where no action balances the state in one step."""
    try:
        return optimal_action(state_index, task)
    except UserError:
        return None


def load_images(config: ImageConfig) -> TableImages:
    """The train/test images an :class:`ImageConfig` describes (rendered ones are cached)."""
    if config.folder is not None:
        return split_bank(load_image_folder(config.folder), config.test_fraction, config.seed)
    return render_split(config.train_per_class, config.test_per_class, config.seed, config.nuisance)


class TableBalancingEnv(gym.Env):
    """Balance a table carried with a human, seeing it through the robot's camera.

    :param task: the task model; defaults to the paper's interpretation above
    :param split: ``"train"`` or ``"test"``: which images observations come from
    :param images: images to use instead of loading ``task.images`` (lets many environments
        share one bank)
    :param render_mode: ``"rgb_array"`` to return the current image from :meth:`render`
    :param reward: a reward mode of :data:`REWARD_MODES` that replaces ``task.reward_mode``
        (so ``gymnasium.make(ENV_ID, reward="none")`` needs no task); ``None`` keeps it
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self,
        task: TableTaskConfig | None = None,
        split: str = "train",
        images: TableImages | None = None,
        render_mode: str | None = None,
        reward: str | None = None,
    ) -> None:
        self.task = task or TableTaskConfig()
        if reward is not None:
            self.task = replace(self.task, reward_mode=reward)  # validated by the config
        if len(self.task.state_levels) != len(STATES) or len(self.task.action_levels) != len(
            ACTIONS
        ):
            raise UserError(f"the task needs {len(STATES)} state and {len(ACTIONS)} action levels")
        if split not in ("train", "test"):
            raise UserError(f"unknown split {split!r}; use 'train' or 'test'")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise UserError(f"unknown render_mode {render_mode!r}; use 'rgb_array' or none")
        self.images = images or load_images(self.task.images)
        self.bank = self.images.train if split == "train" else self.images.test
        self._indices_by_state = [self.bank.indices_of(s) for s in range(len(STATES))]
        self._outcomes = outcome_table(self.task)
        self._optimal = [_balancing_action(s, self.task) for s in range(len(STATES))]
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(0, 255, IMAGE_SHAPE, np.uint8)
        self.action_space = gym.spaces.Discrete(len(ACTIONS))
        self._state_index = 0
        self._image_index = 0
        self._steps = 0

    def _show(self, state_index: int) -> np.ndarray:
        """Pick a random image of a state; return a copy, since callers may keep or edit it."""
        self._state_index = state_index
        indices = self._indices_by_state[state_index]
        self._image_index = int(indices[self.np_random.integers(len(indices))])
        return self.bank.images[self._image_index].copy()

    def _info(self) -> dict[str, Any]:
        return {
            "state": STATES[self._state_index],
            "state_index": self._state_index,
            "image_index": self._image_index,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode in a uniformly random human state (or ``options["state"]``)."""
        super().reset(seed=seed)
        self._steps = 0
        state_index = (options or {}).get("state")
        if state_index is None:
            state_index = int(self.np_random.integers(len(STATES)))
        return self._show(int(state_index)), self._info()

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move the robot's end; observe the table, the reward mode's reward (Table 1's by
        default), and whether it is over.

        ``info`` adds ``undefined`` (the action went against the human), ``target_reached``
        (the table is balanced now), which a simulated human trainer uses to choose its
        feedback, and ``optimal_action``: the action index that would have balanced the state
        this step started from (:func:`optimal_action`; ``None`` for a custom task where no
        action balances it in one step), which a simulated trainer of actions compares with
        the one taken.
        """
        if not self.action_space.contains(action):
            raise UserError(f"action must be an integer in 0..{len(ACTIONS) - 1}, got {action!r}")
        start = self._state_index
        next_state, reward, balanced, undefined = self._outcomes[start][int(action)]
        self._steps += 1
        observation = self._show(next_state)
        info = self._info() | {
            "undefined": undefined,
            "target_reached": balanced,
            "optimal_action": self._optimal[start],
        }
        truncated = not balanced and self._steps >= self.task.max_steps
        return observation, reward, balanced, truncated, info

    def render(self) -> np.ndarray | None:
        """The current camera image when ``render_mode="rgb_array"``."""
        if self.render_mode == "rgb_array":
            return self.bank.images[self._image_index].copy()
        return None


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="voicereward.rl.env:TableBalancingEnv")
