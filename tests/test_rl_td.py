"""The one TD target and loss every trainer uses, on hand-computed examples."""

import pytest
import torch

from voicereward.rl.td import td_loss, td_target, transition_loss

GAMMA = 0.9


def test_the_batched_target_bootstraps_unless_the_episode_terminated():
    rewards = torch.tensor([0.5, -0.3, -0.3, 1.5])
    terminated = torch.tensor([True, False, False, True])
    next_values = torch.tensor([7.0, 2.0, -1.0, 100.0])  # ignored where terminated
    targets = td_target(rewards, terminated, next_values, GAMMA)
    expected = torch.tensor([0.5, -0.3 + 0.9 * 2.0, -0.3 - 0.9, 1.5])
    torch.testing.assert_close(targets, expected)
    assert targets[0] == rewards[0] and targets[3] == rewards[3]  # exactly r, nothing added


def test_one_transition_gives_the_bits_of_its_row_in_a_batch():
    rewards = torch.tensor([0.25, -0.3])
    next_values = torch.tensor([1.7, 3.1])
    batched = td_target(rewards, torch.tensor([False, True]), next_values, GAMMA)
    going_on = td_target(rewards[0], False, next_values[0], GAMMA)
    last_reward = rewards[1]
    terminal = td_target(last_reward, True, None, GAMMA)  # no next value needed
    assert torch.equal(going_on, batched[0]) and torch.equal(terminal, batched[1])
    assert terminal is last_reward


def test_the_loss_is_the_squared_td_error():
    q_values = torch.tensor([[1.0, 2.0, 3.0], [0.0, -1.0, 4.0]], requires_grad=True)
    actions = torch.tensor([2, 1])
    targets = torch.tensor([2.0, 1.0])
    per_transition = td_loss(q_values, actions, targets, reduction="none")
    torch.testing.assert_close(per_transition, torch.tensor([1.0, 4.0]))  # (3-2)^2, (-1-1)^2
    mean = td_loss(q_values, actions, targets)
    assert mean.item() == pytest.approx(2.5)
    mean.backward()
    # d/dQ(s, a) of the mean of (Q - y)^2 over 2 transitions: (Q - y); other actions get 0
    expected = torch.tensor([[0.0, 0.0, 1.0], [0.0, -2.0, 0.0]])
    torch.testing.assert_close(q_values.grad, expected)
    single = td_loss(q_values[1:].detach(), 2, torch.tensor(3.0))  # one int action, scalar y
    assert single.item() == pytest.approx(1.0)


class CountingTarget:
    """A target network with fixed Q-values that counts its forward passes."""

    def __init__(self, values: list[float]) -> None:
        self.values = torch.tensor([values])
        self.calls = 0

    def q_values(self, inputs: torch.Tensor) -> torch.Tensor:
        self.calls += 1
        return self.values


def test_one_transitions_loss_evaluates_the_target_network_only_when_it_goes_on():
    q_values = torch.tensor([[0.0, 1.0, 0.5]], requires_grad=True)
    target = CountingTarget([2.0, 4.0, 3.0])  # max 4
    next_input = torch.zeros(1, 3, 2, 2)
    going_on = transition_loss(q_values, 1, -0.3, False, next_input, target, GAMMA)
    assert going_on.item() == pytest.approx((1.0 - (-0.3 + 0.9 * 4.0)) ** 2)
    assert target.calls == 1
    terminal = transition_loss(q_values, 2, 0.5, True, next_input, target, GAMMA)
    assert terminal.item() == pytest.approx((0.5 - 0.5) ** 2)
    assert target.calls == 1  # no pass for a terminal transition
    going_on.backward()
    assert q_values.grad[0, 1] == pytest.approx(2 * (1.0 - 3.3))
