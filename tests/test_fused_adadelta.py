"""Adadelta with a compiled update: torch's Adadelta, bit for bit eagerly, to rounding compiled."""

import pytest
import torch

from voicereward.rl import fused_adadelta
from voicereward.rl.fused_adadelta import FusedAdadelta

SHAPES = [(6, 5, 4), (7,), (3, 1, 9)]


def run(make_optimizer, steps: int = 4) -> list[torch.Tensor]:
    """The parameters after ``steps`` steps on fixed pseudo-random gradients."""
    generator = torch.Generator().manual_seed(0)
    params = [torch.randn(s, generator=generator).requires_grad_() for s in SHAPES]
    optimizer = make_optimizer(params)
    for _ in range(steps):
        for p in params:
            p.grad = torch.randn(p.shape, generator=generator)
        optimizer.step()
    return [p.detach() for p in params] + [
        optimizer.state[p][k] for p in params for k in ("square_avg", "acc_delta", "step")
    ]


def torch_adadelta(params):
    return torch.optim.Adadelta(params, lr=0.001)


def test_the_eager_update_is_torchs_adadelta_bit_for_bit():
    ours = run(lambda ps: FusedAdadelta(ps, lr=0.001, compile_min_size=10**9))
    for a, b in zip(ours, run(torch_adadelta), strict=True):
        assert torch.equal(a, b)


def test_the_compiled_update_equals_torchs_adadelta_to_rounding():
    ours = run(lambda ps: FusedAdadelta(ps, lr=0.001, compile_min_size=1))
    assert fused_adadelta._compiled_update() is not None, "compiling failed on this machine"
    for a, b in zip(ours, run(torch_adadelta), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-7)


def test_a_failed_compile_falls_back_to_the_eager_update(monkeypatch, caplog):
    def broken(*_):
        raise RuntimeError("no C++ compiler")

    monkeypatch.setitem(fused_adadelta._COMPILED, "update", broken)
    ours = run(lambda ps: FusedAdadelta(ps, lr=0.001, compile_min_size=1))
    assert "compiling its update failed" in caplog.text
    assert fused_adadelta._COMPILED["update"] is None
    for a, b in zip(ours, run(torch_adadelta), strict=True):
        assert torch.equal(a, b)


def test_options_it_does_not_implement_are_refused():
    param = torch.zeros(3, requires_grad=True)
    optimizer = FusedAdadelta([param], lr=0.001)
    optimizer.param_groups[0]["weight_decay"] = 0.1
    param.grad = torch.ones(3)
    with pytest.raises(ValueError, match="plain Adadelta"):
        optimizer.step()
