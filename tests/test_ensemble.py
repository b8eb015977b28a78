"""The batched multi-seed trainer: equal to running the seeds one by one with dqn.train."""

import dataclasses
from collections import namedtuple

import numpy as np
import pytest
import torch
from rl_helpers import rendered_task

from voicereward.errors import UserError
from voicereward.rl.dqn import OPTIMIZERS, DQNConfig, QNetwork, train
from voicereward.rl.ensemble import (
    StackedQNetworks,
    _gather_patches,
    _unfold,
    check_compatible,
    train_ensemble,
)
from voicereward.rl.feedback import TextTrainer

# Small rendered banks with nuisance, so runs differ in which images they draw.
TASK, IMAGES = rendered_task(12, 8, nuisance=0.5)

Phrase = namedtuple("Phrase", "text label")
PHRASES = [Phrase("good", 1), Phrase("very good", 1), Phrase("bad", -1), Phrase("so bad", -1)]


def phrase_score(text: str) -> float:
    """A deterministic stand-in sentiment: sign from the phrase, size from its length."""
    return (1.0 if "good" in text else -1.0) * len(text) / 10


def trainer_for(config: DQNConfig) -> TextTrainer | None:
    """A trainer with its own random phrase stream, seeded like the run."""
    return None if config.feedback == "none" else TextTrainer(phrase_score, PHRASES, config.seed)


def grid_runs(optimizer: str, episodes: int = 60) -> list[DQNConfig]:
    """Runs of one optimizer with each feedback schedule (short Prdc-VF period)."""
    schedule = {"voice_feedbacks": 12, "feedback_period": 20, "feedback_per_period": 4}
    return [
        DQNConfig(episodes=episodes, optimizer=optimizer, feedback=f, seed=s, task=TASK, **schedule)
        for s, f in [(0, "consec"), (1, "none"), (2, "prdc"), (3, "consec")]
    ]


def assert_same_run(together, alone) -> None:
    """A batched run's result equals the same run trained alone."""
    # Same trajectory: every episode's length, the same feedback values at the same times.
    assert together.steps == alone.steps
    assert together.feedback_values == alone.feedback_values
    # Same learning, up to floating-point noise (batched vs single convolutions).
    np.testing.assert_allclose(together.episode_losses, alone.episode_losses, atol=1e-4)
    for name, weight in alone.q_network.state_dict().items():
        torch.testing.assert_close(
            together.q_network.state_dict()[name], weight, atol=1e-4, rtol=1e-3
        )


# The paper's grid runs Prdc-VF with SGD and Adam only; for Adagrad and Adadelta the faster
# different-lengths test below covers batched == sequential on the grid's schedules.
GRID_OPTIMIZERS = [
    o if o in ("sgd", "adam") else pytest.param(o, marks=pytest.mark.slow) for o in OPTIMIZERS
]


@pytest.mark.parametrize("optimizer", GRID_OPTIMIZERS)
def test_batched_runs_equal_sequential_runs(optimizer):
    configs = grid_runs(optimizer)
    batched = train_ensemble(configs, [trainer_for(c) for c in configs], IMAGES)
    for config, together in zip(configs, batched, strict=True):
        alone = train(config, trainer_for(config), images=IMAGES)
        assert_same_run(together, alone)
        assert together.feedback_episodes == alone.feedback_episodes
        assert together.per_state_accuracy == alone.per_state_accuracy
        assert together.converged == alone.converged


@pytest.mark.parametrize("optimizer", OPTIMIZERS)
def test_runs_of_different_lengths_stop_at_their_own_episode_count(optimizer):
    # Once the short runs are done the stacks are compacted to the long ones (with their
    # optimizer state): the long runs must still equal their sequential selves.
    lengths = [(0, 15, "none"), (1, 40, "consec"), (2, 15, "none"), (3, 25, "none")]
    schedule = {"voice_feedbacks": 12}
    configs = [
        DQNConfig(episodes=n, optimizer=optimizer, feedback=f, seed=s, task=TASK, **schedule)
        for s, n, f in lengths
    ]
    batched = train_ensemble(configs, [trainer_for(c) for c in configs], IMAGES)
    assert [len(r.episode_losses) for r in batched] == [15, 40, 15, 25]
    for config, together in zip(configs, batched, strict=True):
        alone = train(config, trainer_for(config), images=IMAGES)
        assert_same_run(together, alone)


def test_stacked_networks_give_each_member_its_own_q_values():
    torch.manual_seed(0)
    networks = [QNetwork() for _ in range(3)]
    stacked = StackedQNetworks(networks)
    inputs = networks[0].preprocess(torch.from_numpy(np.array(IMAGES.train.images[:3])))
    with torch.no_grad():
        alone = torch.cat([net.q_values(inputs[i : i + 1]) for i, net in enumerate(networks)])
        torch.testing.assert_close(stacked.q_values(inputs), alone, atol=1e-5, rtol=1e-4)
    for i, net in enumerate(networks):
        for name, weight in net.state_dict().items():
            assert torch.equal(stacked.member(i).state_dict()[name], weight)


def test_runs_that_cannot_share_an_ensemble_are_refused():
    adam, sgd = DQNConfig(optimizer="adam", task=TASK), DQNConfig(optimizer="sgd", task=TASK)
    with pytest.raises(UserError, match="differ only in"):
        check_compatible([adam, sgd])
    with pytest.raises(UserError, match="replay"):
        check_compatible([DQNConfig(replay_size=100, task=TASK)])
    with pytest.raises(UserError, match="needs a trainer"):
        train_ensemble([DQNConfig(feedback="consec", episodes=5, task=TASK)], images=IMAGES)


def test_runs_on_different_image_sets_share_an_ensemble_and_equal_their_runs_alone():
    # A difficulty sweep trains every nuisance level together: each run draws from its own
    # image set's part of the concatenated bank and is judged on its own held-out images.
    clean = dataclasses.replace(TASK, images=dataclasses.replace(TASK.images, nuisance=0.0))
    configs = [
        DQNConfig(episodes=30, optimizer="adam", seed=0, task=TASK),
        DQNConfig(episodes=30, optimizer="adam", seed=1, task=clean),
        DQNConfig(episodes=20, optimizer="adam", seed=2, task=clean),
    ]
    batched = train_ensemble(configs)
    for config, together in zip(configs, batched, strict=True):
        alone = train(config)
        assert_same_run(together, alone)
        assert together.per_state_accuracy == alone.per_state_accuracy


def test_the_thread_count_changes_no_result():
    # train_ensemble(threads=...) is a speed setting: one member's arithmetic never mixes
    # with another's, so two threads give the same bits as one.
    configs = grid_runs("adam", episodes=30)
    seen_threads = set()

    def counting(config):  # a trainer that also notes the thread count it is called under
        trainer = trainer_for(config)
        if trainer is None:
            return None
        return lambda reached: seen_threads.add(torch.get_num_threads()) or trainer(reached)

    one, two = (
        train_ensemble(configs, [counting(c) for c in configs], IMAGES, threads=n) for n in (1, 2)
    )
    assert seen_threads == {1, 2}
    for a, b in zip(one, two, strict=True):
        assert a.steps == b.steps
        assert np.array_equal(a.episode_losses, b.episode_losses)
        for name, weight in a.q_network.state_dict().items():
            assert torch.equal(b.q_network.state_dict()[name], weight)


@pytest.mark.parametrize(
    "conv",
    [
        torch.nn.Conv2d(8, 16, kernel_size=3, stride=2),
        torch.nn.Conv2d(3, 4, kernel_size=(3, 2), stride=(1, 2), padding=(1, 2), dilation=(2, 1)),
    ],
    ids=["network", "padded"],
)
def test_gathered_patches_equal_unfold_and_its_gradient(conv):
    inputs = torch.randn(5, conv.in_channels, 14, 19, dtype=torch.float64, requires_grad=True)
    unfolded = _unfold(inputs, conv)
    gathered = _gather_patches(inputs, conv)
    assert torch.equal(gathered, unfolded)
    weights = torch.randn_like(unfolded)
    (grad_unfold,) = torch.autograd.grad((unfolded * weights).sum(), inputs)
    (grad_gather,) = torch.autograd.grad((gathered * weights).sum(), inputs)
    torch.testing.assert_close(grad_gather, grad_unfold)
