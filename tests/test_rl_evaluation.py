"""The one state-by-state grading of a Q-network, on a tiny network with a known policy."""

import numpy as np
import torch
from rl_helpers import rendered_task

from voicereward.rl import dqn, ensemble, evaluation
from voicereward.rl.dqn import NetworkConfig, QNetwork
from voicereward.rl.evaluation import (
    accuracy_of_actions,
    greedy_actions,
    is_converged,
    per_state_accuracy,
    state_accuracy,
)
from voicereward.rl.images import STATES

TASK, IMAGES = rendered_task(2, 3, nuisance=0.0)
TINY = NetworkConfig(downsample=8, channels=(2, 2), hidden=4)


def always(action: int) -> QNetwork:
    """A tiny network whose greedy action is ``action`` for every image."""
    network = QNetwork(TINY)
    with torch.no_grad():
        network.head[-1].weight.zero_()
        network.head[-1].bias.copy_(torch.arange(5.0) == action)
    return network


def test_a_network_with_one_action_is_right_on_that_actions_state_only():
    test = IMAGES.test
    accuracy = state_accuracy(always(3), test.images, test.labels, TASK)
    # with the default task the optimal action of state i is action i: 'up' is action 3
    assert accuracy == {name: float(name == "up") for name in STATES}
    assert not is_converged(accuracy, 0.95)
    assert is_converged({"a": 0.95, "b": 1.0}, 0.95) and not is_converged({"a": 0.94}, 0.95)


def test_accuracy_of_actions_is_the_share_per_state():
    labels = np.array([0, 0, 1, 1, 2, 3, 4, 4])
    actions = np.array([0, 1, 1, 1, 0, 3, 4, 0])
    assert accuracy_of_actions(actions, labels, TASK) == {
        "downdown": 0.5,
        "down": 1.0,
        "keep": 0.0,
        "up": 1.0,
        "upup": 0.5,
    }


def test_chunks_and_preprocessed_inputs_give_the_same_actions():
    torch.manual_seed(0)
    network = QNetwork(TINY)
    images = IMAGES.test.images
    inputs = network.preprocess(torch.from_numpy(np.array(images)))
    whole = greedy_actions(network, images, chunk=None)
    assert whole.shape == (len(images),)
    np.testing.assert_array_equal(greedy_actions(network, images, chunk=4), whole)
    np.testing.assert_array_equal(greedy_actions(network, inputs, preprocessed=True), whole)
    test = IMAGES.test
    graded = state_accuracy(network, test.images, test.labels, TASK)
    assert per_state_accuracy(network, test, TASK) == graded
    assert ensemble.held_out_accuracy(network, inputs, test.labels, TASK) == graded


def test_the_trainers_modules_grade_with_this_one_definition():
    for name in ("accuracy_of_actions", "greedy_actions", "is_converged", "per_state_accuracy"):
        assert getattr(dqn, name) is getattr(evaluation, name), name
