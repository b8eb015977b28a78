"""Input-major linear weights: same layers, same values and outputs, transposed storage."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from voicereward.language.fast_linear import is_input_major, store_weights_input_major


def test_relayout_keeps_layers_values_keys_and_outputs():
    torch.manual_seed(1)
    model = nn.Sequential(nn.Linear(6, 9), nn.GELU(), nn.Sequential(nn.Linear(9, 3, bias=False)))
    x = torch.randn(2, 4, 6)
    expected, state = model(x), {k: v.clone() for k, v in model.state_dict().items()}
    assert store_weights_input_major(model) == 2
    assert all(is_input_major(m.weight) for m in model.modules() if isinstance(m, nn.Linear))
    assert set(model.state_dict()) == set(state)
    for key, value in model.state_dict().items():
        assert torch.equal(value, state[key])
    assert torch.allclose(model(x), expected, atol=1e-5)
    assert store_weights_input_major(model) == 0  # already input-major: left alone


def test_loading_weights_afterwards_keeps_the_layout():
    layer = nn.Linear(5, 7)
    store_weights_input_major(layer)
    replacement = nn.Linear(5, 7)
    layer.load_state_dict(replacement.state_dict())
    assert is_input_major(layer.weight) and torch.equal(layer.weight, replacement.weight)


def test_the_sentence_encoders_score_as_with_the_stock_layout():
    from voicereward.language import student as sentiment_student

    texts = ["No, the other way.", "good job", "not even close", "Spot on!"]
    model = sentiment_student.StudentModel()  # not the shared instance: this test changes it
    linears = [m for m in model.encoder.model.modules() if isinstance(m, nn.Linear)]
    assert linears and all(is_input_major(m.weight) for m in linears)
    fast = model.score_batch(texts)
    model.encoder._lean = None  # transformers' own forward, and
    for layer in linears:  # back to the stock row-major storage
        layer.weight.data = layer.weight.data.contiguous()
    assert not is_input_major(linears[0].weight)
    assert model.score_batch(texts) == pytest.approx(fast, abs=1e-5)
    assert sentiment_student.StudentModel().score_batch(texts) == pytest.approx(fast, abs=1e-5)
