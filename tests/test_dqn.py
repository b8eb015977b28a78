"""The interactive DQN: Table 3 defaults, learnability, feedback, options, checkpoints."""

import dataclasses

import numpy as np
import pytest
import torch
from rl_helpers import rendered_task

from voicereward.errors import UserError
from voicereward.rl.dqn import (
    OPTIMIZERS,
    DQNConfig,
    QNetwork,
    is_converged,
    load_checkpoint,
    make_optimizer,
    per_state_accuracy,
    save_checkpoint,
    train,
)
from voicereward.rl.feedback import OracleTrainer
from voicereward.rl.fused_adadelta import FusedAdadelta

# The "easy image setting": one clean canonical view per state (like SB3's identity env).
EASY, EASY_IMAGES = rendered_task(4, 4, nuisance=0.0)


def easy(**changes) -> DQNConfig:
    return DQNConfig(task=EASY, **changes)


def test_defaults_are_table_3_and_algorithm_1():
    config = DQNConfig()
    assert config.learning_rate == 0.001
    assert config.gamma == 0.9
    assert config.epsilon == 0.2
    assert config.episodes == 20_000
    assert config.voice_feedbacks == 100
    assert config.target_sync_steps == 5
    assert config.replay_size == 0  # one gradient step per transition, no replay
    assert config.convergence_threshold == 0.95


def test_a_few_thousand_steps_reach_the_optimal_policy_on_easy_images():
    # Seeds 0-3 all converged within 750 episodes here; 1,500 leaves a margin.
    result = train(easy(episodes=1500, optimizer="adam", seed=0), images=EASY_IMAGES)
    assert result.steps < 4000
    assert result.per_state_accuracy == {s: 1.0 for s in result.per_state_accuracy}
    assert result.converged


def test_an_untrained_network_is_not_converged():
    accuracy = per_state_accuracy(QNetwork(), EASY_IMAGES.test, EASY)
    assert not is_converged(accuracy, 0.95)
    assert is_converged({"a": 0.95, "b": 1.0}, 0.95) and not is_converged({"a": 0.94}, 0.95)


def test_each_optimizer_name_builds_its_torch_optimizer_with_the_learning_rate():
    expected = {
        "sgd": torch.optim.SGD,
        "adam": torch.optim.Adam,
        "adagrad": torch.optim.Adagrad,
        "adadelta": FusedAdadelta,  # torch's Adadelta, its update compiled for large tensors
    }
    assert OPTIMIZERS == tuple(expected)
    for name, kind in expected.items():
        optimizer = make_optimizer(name, QNetwork().parameters(), 0.0123)
        assert type(optimizer) is kind, name
        assert [group["lr"] for group in optimizer.param_groups] == [0.0123], name
    with pytest.raises(UserError, match="unknown optimizer 'rmsprop'"):
        make_optimizer("rmsprop", QNetwork().parameters(), 0.001)


def test_every_optimizer_trains_and_training_uses_the_configured_one():
    losses = {
        name: train(easy(episodes=30, optimizer=name), images=EASY_IMAGES).episode_losses
        for name in OPTIMIZERS
    }
    for name, curve in losses.items():
        assert np.isfinite(curve).all(), name
    # same seed, same first observations: only the optimizer's update makes the curves differ
    assert len({curve.tobytes() for curve in losses.values()}) == len(OPTIMIZERS)


def test_training_is_reproducible_by_seed():
    first = train(easy(episodes=40, seed=3), images=EASY_IMAGES)
    again = train(easy(episodes=40, seed=3), images=EASY_IMAGES)
    other = train(easy(episodes=40, seed=4), images=EASY_IMAGES)
    faster = train(easy(episodes=40, seed=3, learning_rate=0.01), images=EASY_IMAGES)
    np.testing.assert_array_equal(first.episode_losses, again.episode_losses)
    assert not np.array_equal(first.episode_losses, other.episode_losses)
    assert not np.array_equal(first.episode_losses, faster.episode_losses)  # lr is used


def test_feedback_is_added_to_the_reward_in_scheduled_episodes_only():
    base = train(easy(episodes=30, seed=1), images=EASY_IMAGES)
    loud = OracleTrainer(value=50.0)  # so large it dominates the squared TD error
    spoken = train(
        easy(episodes=30, seed=1, feedback="consec", voice_feedbacks=10),
        trainer=loud,
        images=EASY_IMAGES,
    )
    assert spoken.feedback_episodes == spoken.feedback_given == 10
    assert set(np.abs(spoken.feedback_values)) == {50.0}
    assert spoken.episode_losses[0] > 100 * base.episode_losses[0]
    assert spoken.summary()["trainer"] == loud.label


def test_not_understood_feedback_changes_nothing():
    class Mumbler:
        label = "never understood"

        def __call__(self, target_reached):
            return None

    base = train(easy(episodes=20, seed=2), images=EASY_IMAGES)
    mumbled = train(
        easy(episodes=20, seed=2, feedback="prdc", feedback_period=10, feedback_per_period=3),
        trainer=Mumbler(),
        images=EASY_IMAGES,
    )
    assert mumbled.feedback_episodes == 6 and mumbled.feedback_given == 0
    np.testing.assert_array_equal(base.episode_losses, mumbled.episode_losses)


def test_a_feedback_schedule_without_trainer_is_a_user_error():
    with pytest.raises(UserError, match="needs a trainer"):
        train(easy(episodes=5, feedback="consec"), images=EASY_IMAGES)
    with pytest.raises(UserError):
        DQNConfig(optimizer="rmsprop")


def test_replay_buffer_option_trains_on_minibatches():
    result = train(easy(episodes=40, replay_size=64, batch_size=8), images=EASY_IMAGES)
    losses = result.episode_losses
    assert np.isnan(losses[0]) and np.isfinite(losses[-1])  # no loss before a batch is stored


def test_periodic_evaluation_records_the_first_convergence():
    result = train(easy(episodes=40, eval_every=20), images=EASY_IMAGES)
    assert [e["episode"] for e in result.evaluations] == [20, 40]
    # the last evaluation sees the final network, as the final accuracy does
    last = result.evaluations[-1]
    assert last["per_state_accuracy"] == result.per_state_accuracy
    assert last["converged"] == result.converged
    first = next((e["episode"] for e in result.evaluations if e["converged"]), None)
    summary = result.summary()
    assert summary["first_converged_episode"] == first
    assert summary["converged"] == result.converged
    assert summary["per_state_accuracy"] == result.per_state_accuracy
    assert (summary["episodes"], summary["feedback_given"], summary["optimizer"]) == (40, 0, "adam")
    assert summary["seconds"] > 0


def test_checkpoint_round_trip(tmp_path):
    network = QNetwork(dataclasses.replace(DQNConfig().network, hidden=16))
    path = save_checkpoint(network, tmp_path / "q.safetensors")
    loaded = load_checkpoint(path)
    images = torch.from_numpy(np.array(EASY_IMAGES.test.images[:3]))
    with torch.no_grad():
        torch.testing.assert_close(loaded(images), network(images))
    assert loaded.config.hidden == 16


def test_cli_train_smoke_run_writes_checkpoint_loss_curve_and_summary(tmp_path):
    import json

    from click.testing import CliRunner

    from voicereward.cli import main

    out = tmp_path / "run"
    args = ["train", "--feedback", "consec", "--optimizer", "sgd", "--episodes", "30"]
    args += ["--seed", "1", "--trainer", "oracle", "--nuisance", "0", "--out", str(out), "--json"]
    args += ["--train-images", "3", "--test-images", "2"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert summary["episodes"] == 30 and summary["feedback_given"] == 30
    assert set(summary["per_state_accuracy"]) == {"downdown", "down", "keep", "up", "upup"}
    accuracy = summary["per_state_accuracy"]
    assert summary["converged"] is all(v >= 0.95 for v in accuracy.values())
    assert summary["seconds"] > 0
    assert (out / "loss_curve.png").stat().st_size > 1000
    assert json.loads((out / "summary.json").read_text())["seed"] == 1
    assert load_checkpoint(out / "q_network.safetensors").config == DQNConfig().network
