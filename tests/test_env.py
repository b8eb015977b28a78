"""The table-balancing environment: gymnasium's checker, Table 1 on every pair, episodes."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from voicereward.errors import UserError
from voicereward.rl.env import (
    ACTIONS,
    ENV_ID,
    ImageConfig,
    TableBalancingEnv,
    TableTaskConfig,
    optimal_action,
    transition,
)
from voicereward.rl.images import STATES

SMALL = TableTaskConfig(images=ImageConfig(train_per_class=3, test_per_class=2))

# Table 1 on every (human state, robot action) pair, written out by hand from the rules:
# -0.5 when the robot moves against the human (opposite signs), else +0.5 if balanced after
# d - a (clipped to -2..2), else -0.3. Rows: states downdown..upup; columns: actions
# downdown..upup.
EXPECTED_REWARDS = [
    [+0.5, -0.3, -0.3, -0.5, -0.5],  # downdown d=-2
    [-0.3, +0.5, -0.3, -0.5, -0.5],  # down     d=-1
    [-0.3, -0.3, +0.5, -0.3, -0.3],  # keep     d=0
    [-0.5, -0.5, -0.3, +0.5, -0.3],  # up       d=+1
    [-0.5, -0.5, -0.3, -0.3, +0.5],  # upup     d=+2
]
EXPECTED_NEXT_STATE = [
    ["keep", "down", "downdown", "downdown", "downdown"],
    ["up", "keep", "down", "downdown", "downdown"],
    ["upup", "up", "keep", "down", "downdown"],
    ["upup", "upup", "up", "keep", "down"],
    ["upup", "upup", "upup", "up", "keep"],
]


def test_passes_gymnasium_env_checker():
    check_env(gym.make(ENV_ID, task=SMALL, render_mode="rgb_array").unwrapped)


def test_registered_id_makes_the_environment():
    env = gym.make(ENV_ID, task=SMALL)
    obs, info = env.reset(seed=0)
    assert obs.shape == (128, 170, 3) and obs.dtype == np.uint8
    assert info["state"] in STATES
    assert env.action_space.n == len(ACTIONS) == 5


@pytest.mark.parametrize("state_index", range(5))
@pytest.mark.parametrize("action", range(5))
def test_reward_and_next_state_of_every_pair(state_index, action):
    env = TableBalancingEnv(SMALL)
    env.reset(seed=0, options={"state": state_index})
    _, reward, terminated, truncated, info = env.step(action)
    assert reward == pytest.approx(EXPECTED_REWARDS[state_index][action])
    assert info["state"] == EXPECTED_NEXT_STATE[state_index][action]
    assert terminated == (info["state"] == "keep") == info["target_reached"]
    assert info["undefined"] == (EXPECTED_REWARDS[state_index][action] == -0.5)
    assert not truncated


def test_the_optimal_action_mirrors_the_human_and_is_the_only_one_rewarded():
    task = TableTaskConfig()
    for state_index in range(5):
        best = optimal_action(state_index, task)
        assert ACTIONS[best] == STATES[state_index]
        assert np.argmax(EXPECTED_REWARDS[state_index]) == best


def test_transition_is_elementwise_on_arrays():
    levels = np.array([-2, -1, 0, 1, 2])
    next_level, reward, balanced = transition(levels, levels, TableTaskConfig())
    np.testing.assert_array_equal(next_level, 0)
    np.testing.assert_allclose(reward, 0.5)
    assert balanced.all()


def test_truncates_after_max_steps_without_balance():
    task = TableTaskConfig(max_steps=3, images=SMALL.images)
    env = TableBalancingEnv(task)
    env.reset(seed=0, options={"state": 4})
    keep = ACTIONS.index("keep")
    flags = [env.step(keep)[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]


def test_rewards_are_configurable():
    task = TableTaskConfig(images=SMALL.images)
    custom = TableTaskConfig(
        rewards=type(task.rewards)(target=1.0, non_target=-0.1, undefined=-2.0),
        images=SMALL.images,
    )
    env = TableBalancingEnv(custom)
    env.reset(seed=0, options={"state": STATES.index("upup")})
    assert env.step(ACTIONS.index("down"))[1] == -2.0


def test_observation_comes_from_the_requested_split():
    env = TableBalancingEnv(SMALL, split="test")
    obs, info = env.reset(seed=1)
    np.testing.assert_array_equal(obs, env.images.test.images[info["image_index"]])
    with pytest.raises(UserError):
        TableBalancingEnv(SMALL, split="validation")


def test_importing_voicereward_does_not_import_torch_or_gymnasium():
    import subprocess
    import sys

    code = "import sys, voicereward; print('torch' in sys.modules, 'gymnasium' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
