"""The table task's reward modes: Table 1 unchanged, no reward at all, reward only on balance;
the same dynamics in every mode, through gymnasium too, and the step's optimal action."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from voicereward.errors import UserError
from voicereward.experiments.grid import run_key
from voicereward.rl.dqn import DQNConfig
from voicereward.rl.env import (
    ENV_ID,
    REWARD_MODES,
    ImageConfig,
    TableBalancingEnv,
    TableTaskConfig,
    optimal_action,
    outcome_table,
    transition,
)

SMALL = TableTaskConfig(images=ImageConfig(train_per_class=3, test_per_class=2))

# Table 1 on every (state, action) pair, as tests/test_env.py writes it out by hand.
TABLE1 = [
    [+0.5, -0.3, -0.3, -0.5, -0.5],
    [-0.3, +0.5, -0.3, -0.5, -0.5],
    [-0.3, -0.3, +0.5, -0.3, -0.3],
    [-0.5, -0.5, -0.3, +0.5, -0.3],
    [-0.5, -0.5, -0.3, -0.3, +0.5],
]
BALANCES = [[s - 2 == a - 2 for a in range(5)] for s in range(5)]  # only a = d balances
EXPECTED = {
    "table1": TABLE1,
    "none": [[0.0] * 5 for _ in range(5)],
    "sparse": [[0.5 if BALANCES[s][a] else 0.0 for a in range(5)] for s in range(5)],
}


def test_the_default_mode_is_table1_and_unknown_modes_are_refused():
    assert REWARD_MODES == ("table1", "none", "sparse")
    assert TableTaskConfig().reward_mode == "table1"
    assert dataclasses.fields(TableTaskConfig)[-1].name == "reward_mode"
    with pytest.raises(UserError, match="table1, none, sparse"):
        TableTaskConfig(reward_mode="dense")
    with pytest.raises(UserError, match="unknown reward mode"):
        TableBalancingEnv(SMALL, reward="dense")


@pytest.mark.parametrize("mode", REWARD_MODES)
def test_each_mode_rewards_every_pair_as_documented(mode):
    task = dataclasses.replace(SMALL, reward_mode=mode)
    table = outcome_table(task)
    paper = outcome_table(SMALL)
    for s in range(5):
        for a in range(5):
            next_state, reward, balanced, undefined = table[s][a]
            assert reward == pytest.approx(EXPECTED[mode][s][a]), (mode, s, a)
            assert (next_state, balanced, undefined) == paper[s][a][0:1] + paper[s][a][2:]
            assert balanced == BALANCES[s][a]
    levels = np.arange(-2, 3)[:, None]
    next_level, reward, balanced = transition(levels, levels.T, task)
    assert reward.dtype == np.float64 and reward.shape == (5, 5)
    np.testing.assert_allclose(reward, EXPECTED[mode])
    np.testing.assert_array_equal(balanced, BALANCES)


@pytest.mark.parametrize("mode", REWARD_MODES)
def test_the_environment_steps_each_mode_with_the_same_dynamics(mode):
    env = gym.make(ENV_ID, task=SMALL, reward=mode)
    assert env.unwrapped.task.reward_mode == mode
    assert env.unwrapped.task.images == SMALL.images
    for s in range(5):
        for a in range(5):
            env.reset(seed=s, options={"state": s})
            _, reward, terminated, truncated, info = env.step(a)
            assert reward == pytest.approx(EXPECTED[mode][s][a])
            assert terminated == BALANCES[s][a] == info["target_reached"]
            assert not truncated
    # truncation after max_steps in every mode: keep an unbalanced table unbalanced
    env.reset(seed=0, options={"state": 4})
    outcomes = [env.step(2)[2:4] for _ in range(SMALL.max_steps)]
    assert outcomes == [(False, False)] * (SMALL.max_steps - 1) + [(False, True)]


@pytest.mark.parametrize("mode", REWARD_MODES)
def test_passes_gymnasium_env_checker_in_each_mode(mode):
    check_env(gym.make(ENV_ID, task=SMALL, reward=mode, render_mode="rgb_array").unwrapped)


def test_the_reward_argument_overrides_the_task_and_none_keeps_it():
    sparse = dataclasses.replace(SMALL, reward_mode="sparse")
    assert TableBalancingEnv(sparse).task.reward_mode == "sparse"
    assert TableBalancingEnv(sparse, reward=None).task.reward_mode == "sparse"
    assert TableBalancingEnv(sparse, reward="table1").task.reward_mode == "table1"
    assert gym.make(ENV_ID, reward="none", task=SMALL).unwrapped.task.reward_mode == "none"


def test_info_holds_the_action_that_balances_the_state_the_step_started_from():
    env = TableBalancingEnv(SMALL)
    for s in range(5):
        for a in range(5):
            env.reset(seed=0, options={"state": s})
            info = env.step(a)[4]
            assert info["optimal_action"] == optimal_action(s, SMALL) == s
    # a longer episode: each step's optimal action is that of the state before it
    env.reset(seed=0, options={"state": 0})
    seen = []
    for a in (1, 3, 2):  # d = -2 -> -1 -> -2 (clipped) -> -2: states 0, 1, 0, 0
        seen.append(env.step(a)[4]["optimal_action"])
    assert seen == [0, 1, 0]


def test_a_task_with_an_unbalanceable_state_gives_no_optimal_action():
    narrow = dataclasses.replace(SMALL, action_levels=(-1, -1, 0, 1, 1))
    env = TableBalancingEnv(narrow)
    env.reset(seed=0, options={"state": 0})
    assert env.step(2)[4]["optimal_action"] is None


def test_run_keys_of_the_paper_task_ignore_the_mode_and_the_other_modes_change_them():
    source = {"trainer": "oracle"}
    paper = DQNConfig()
    keys = {
        mode: run_key(
            dataclasses.replace(paper, task=dataclasses.replace(paper.task, reward_mode=mode)),
            source,
        )
        for mode in REWARD_MODES
    }
    assert keys["table1"] == run_key(paper, source)
    assert len(set(keys.values())) == 3
