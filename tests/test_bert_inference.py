"""The lean BERT forward: BertModel's hidden states, used by the sentence encoders."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from voicereward.language import bert_inference
from voicereward.language.base import EncoderHeadModel, SentenceEncoder
from voicereward.language.student import StudentModel


@pytest.fixture(scope="module")
def encoder():
    return SentenceEncoder()


def test_hidden_states_equal_bert_models_with_and_without_padding(encoder):
    lean = bert_inference.BertInference(encoder.model)
    for texts in (["good job"], ["no, the other way", "ok", "that was not even close at all"]):
        tokens = encoder.tokenize(texts)
        with torch.inference_mode():
            expected = encoder.model(**tokens).last_hidden_state
        got = lean(**tokens)
        mask = tokens["attention_mask"].bool()
        assert got.shape == expected.shape
        # Padded positions are never read (pooling masks them); compare the real tokens.
        assert torch.allclose(got[mask], expected[mask], atol=1e-4)


def test_only_architectures_it_reproduces_are_supported(encoder):
    assert bert_inference.supports(encoder.model)
    assert not bert_inference.supports(torch.nn.Linear(2, 2))

    @dataclasses.dataclass
    class Config:
        position_embedding_type: str = "relative_key"
        hidden_act: str = "gelu"

    relative = type("BertModel", (), {"config": Config()})()
    assert not bert_inference.supports(relative)
    with pytest.raises(ValueError, match="not a BERT encoder"):
        bert_inference.BertInference(relative)


@pytest.mark.parametrize("backend", [StudentModel, EncoderHeadModel])
def test_the_minilm_backends_score_through_it_as_through_bert_model(backend):
    model = backend()  # not load_sentiment's shared instance: this test changes it
    assert model.encoder._lean is not None
    texts = ["No, the other way.", "good job", "not even close", "Spot on!", "uh, nice"]
    lean = model.score_batch(texts)
    one_at_a_time = [model.score(t) for t in texts]
    model.encoder._lean = None  # the transformers module tree
    assert model.score_batch(texts) == pytest.approx(lean, abs=1e-4)
    assert one_at_a_time == pytest.approx(lean, abs=1e-4)
