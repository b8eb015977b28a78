"""Input-major linear layers: the same products as nn.Linear, swapped in place."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from voicereward.fast_linear import InputMajorLinear, use_input_major_linears


def test_input_major_linear_computes_what_nn_linear_computes():
    torch.manual_seed(0)
    linear = nn.Linear(24, 40)
    fast = InputMajorLinear(linear)
    for shape in [(5, 24), (3, 7, 24), (1, 1, 24)]:
        x = torch.randn(*shape)
        assert fast(x).shape == linear(x).shape
        assert torch.allclose(fast(x), linear(x), atol=1e-5)
    without_bias = nn.Linear(24, 8, bias=False)
    assert torch.allclose(InputMajorLinear(without_bias)(x), without_bias(x), atol=1e-5)


def test_swap_replaces_nested_linears_and_keeps_the_outputs():
    torch.manual_seed(1)
    model = nn.Sequential(nn.Linear(6, 9), nn.GELU(), nn.Sequential(nn.Linear(9, 3), nn.ReLU()))
    x = torch.randn(4, 6)
    expected = model(x)
    assert use_input_major_linears(model) == 2
    assert not any(isinstance(m, nn.Linear) for m in model.modules())
    assert torch.allclose(model(x), expected, atol=1e-5)


def test_the_sentence_encoders_score_as_before_the_swap():
    from voicereward import sentiment_student
    from voicereward.sentiment import load_sentiment

    texts = ["No, the other way.", "good job", "not even close", "Spot on!"]
    swapped = load_sentiment("student")
    assert not any(isinstance(m, nn.Linear) for m in swapped.encoder.model.modules())
    plain = sentiment_student.StudentModel()
    plain.encoder.model = _with_linears(plain.encoder.model)
    assert swapped.score_batch(texts) == pytest.approx(plain.score_batch(texts), abs=1e-5)


def _with_linears(model: nn.Module) -> nn.Module:
    """Undo the swap (back to nn.Linear) to compare against the stock layers."""
    for name, child in list(model.named_children()):
        if isinstance(child, InputMajorLinear):
            linear = nn.Linear(child.in_features, child.out_features)
            with torch.no_grad():
                linear.weight.copy_(child.weight_t.T)
                linear.bias.copy_(child.bias)
            setattr(model, name, linear)
        else:
            _with_linears(child)
    return model
