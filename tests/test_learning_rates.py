"""Learning rates per optimizer (issue 32): the rate reaches every optimizer, runs keep their
keys at Table 3's rate, and ensembles never mix two rates."""

from __future__ import annotations

import pytest
import torch
from click.testing import CliRunner

from voicereward.cli import main
from voicereward.errors import UserError
from voicereward.experiments.grid import grid_keys, plan_grid, split_batches
from voicereward.rl.dqn import OPTIMIZERS, DQNConfig, make_optimizer
from voicereward.rl.ensemble import check_compatible


def first_step(name: str, rate: float) -> torch.Tensor:
    """The change one step of optimizer ``name`` at ``rate`` makes to a weight at 0 (not 1:
    float32 near 1 would round away most digits of a 1e-6 step)."""
    weight = torch.nn.Parameter(torch.zeros(4))
    optimizer = make_optimizer(name, [weight], rate)
    (weight * torch.tensor([1.0, -2.0, 3.0, 0.5])).sum().backward()
    optimizer.step()
    return weight.detach().clone()


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_the_rate_scales_each_optimizers_first_step(name):
    small, large = first_step(name, 0.001), first_step(name, 1.0)
    assert torch.all(small != 0)
    # every one of the four scales its update by the rate (Adadelta too: torch's lr
    # multiplies Zeiler's step, which is why Table 3's 0.001 makes it 1,000 times smaller)
    assert torch.allclose(large, small * 1000, rtol=1e-4)


def test_a_grid_sets_rates_per_optimizer_and_keeps_table_3_keys():
    plain = plan_grid(2, 10, ("adam", "adadelta"), ("none",), "oracle")
    rated = plan_grid(2, 10, ("adam", "adadelta"), ("none",), "oracle", {"adadelta": 1.0})
    base = DQNConfig()
    assert [s.learning_rate for s in plain] == [None] * 4
    assert {s.optimizer: s.learning_rate for s in rated} == {"adam": None, "adadelta": 1.0}
    assert {s.optimizer: s.config(base).learning_rate for s in rated} == {
        "adam": 0.001,
        "adadelta": 1.0,
    }
    plain_keys = grid_keys(plain, base, {"trainer": "oracle"})
    rated_keys = grid_keys(rated, base, {"trainer": "oracle"})
    assert plain_keys[:2] == rated_keys[:2] and plain_keys[2:] != rated_keys[2:]
    # Table 3's rate given explicitly is the same run as the default
    explicit = plan_grid(2, 10, ("adam",), ("none",), "oracle", {"*": 0.001})
    assert grid_keys(explicit, base, {"trainer": "oracle"}) == plain_keys[:2]


def test_ensembles_never_mix_two_rates():
    specs = plan_grid(4, 10, ("sgd",), ("none",), "oracle", {"sgd": 0.01})
    specs += plan_grid(4, 10, ("sgd",), ("none",), "oracle")
    for batch in split_batches(specs, batch_size=64, workers=1):
        assert len({spec.learning_rate for spec in batch}) == 1
        check_compatible([spec.config(DQNConfig()) for spec in batch])
    with pytest.raises(UserError, match="may differ only"):
        check_compatible([DQNConfig(), DQNConfig(learning_rate=1.0, seed=1)])


@pytest.mark.parametrize(
    "rates", [{"adam": 0.0}, {"adam": float("nan")}, {"rmsprop": 0.1}, {"sgd": -1.0}]
)
def test_bad_rates_are_refused(rates):
    with pytest.raises(UserError):
        plan_grid(1, 10, ("sgd", "adam"), ("none",), "oracle", rates)


@pytest.mark.parametrize("value", ["adadelta=0", "adadelta=nan", "nesterov=0.1", "fast", "inf"])
def test_the_option_refuses_bad_rates_before_any_run(value, tmp_path):
    result = CliRunner().invoke(
        main, ["experiment", "--report-only", "--learning-rate", value, "--out", str(tmp_path)]
    )
    assert result.exit_code == 2 and "--learning-rate" in result.output
    assert not (tmp_path / "runs.sqlite").exists()
