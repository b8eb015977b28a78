"""The llm backend's many-shot prompts: the draw, the fitted offsets, the committed file."""

from __future__ import annotations

import json
from collections import Counter

import pytest
import torch
from llm_helpers import save_tiny_lm

from voicereward.language import llm as llm_sentiment
from voicereward.language import llm_prompts, load_sentiment
from voicereward.language.base import SentimentModelError
from voicereward.language.llm import LABELS, LanguageModelSentiment
from voicereward.language.training import prompts as prompt_training
from voicereward.language.training.student import development_lists, student_exclusions
from voicereward.language.training.utterances import Utterance


def _utterances(n_per_stratum: int = 5) -> list[Utterance]:
    return [
        Utterance(f"{kind} {label} {i}", label, kind)
        for kind in ("praise", "correction", "neutral", "idiom")
        for label in (-1, 0, 1)
        for i in range(n_per_stratum)
    ]


def test_draw_covers_every_label_and_kind_and_is_seeded():
    utterances = _utterances()
    drawn = prompt_training.draw_examples(utterances, 24, seed=0)
    assert len(drawn) == 24 and len(set(drawn)) == 24
    assert set(Counter(label for _, label in drawn)) == set(LABELS)
    assert {text.split()[0] for text, _ in drawn} == {"praise", "correction", "neutral", "idiom"}
    # twelve strata, 24 draws: round-robin takes exactly two of each
    assert set(Counter(text.rsplit(" ", 1)[0] for text, _ in drawn).values()) == {2}
    assert prompt_training.draw_examples(utterances, 24, seed=0) == drawn
    assert prompt_training.draw_examples(utterances, 24, seed=1) != drawn
    with pytest.raises(ValueError, match="cannot draw"):
        prompt_training.draw_examples(utterances[:3], 4, seed=0)


def test_fitted_offsets_remove_a_prompt_label_bias():
    # prompt 0 is fair; prompt 1 leans to "positive" on every text
    generator = torch.Generator().manual_seed(0)
    labels = [(-1, 0, 1)[i % 3] for i in range(90)]
    fair = torch.full((90, 3), 0.1)
    fair[torch.arange(90), torch.tensor(labels) + 1] = 0.8
    biased = fair * torch.tensor([0.2, 0.2, 6.0])
    noisy = torch.stack([fair, biased]) * (1 + 0.1 * torch.rand(2, 90, 3, generator=generator))
    probabilities = noisy / noisy.sum(2, keepdim=True)
    offsets = prompt_training.fit_label_offsets(probabilities, labels)
    assert offsets.shape == (2, 3)
    assert torch.allclose(offsets.sum(1), torch.zeros(2), atol=1e-5)  # centred
    assert offsets[1, 2] < offsets[1, 0] - 1  # the biased prompt's "positive" pulled down
    calibrated = (probabilities.log() + offsets[:, None, :]).argmax(2) - 1
    assert (calibrated[1] == torch.tensor(labels)).all()
    assert not (probabilities[1].argmax(1) - 1 == torch.tensor(labels)).all()


@pytest.fixture(scope="module")
def tiny_lm_dir(tmp_path_factory):
    return save_tiny_lm(tmp_path_factory.mktemp("tiny-lm"))


def test_offsets_replace_content_free_calibration(tiny_lm_dir):
    prompts = [(("good job", "positive"), ("bad", "negative"), ("a cup", "neutral"))] * 2
    offsets = [dict(zip(LABELS, (0.5, 0.0, -0.5), strict=True)), dict.fromkeys(LABELS, 0.0)]
    model = LanguageModelSentiment(model_dir=tiny_lm_dir, prompts=prompts, label_offsets=offsets)
    assert model.baselines is None
    texts = ["well done", "no"]
    raw = model.label_probabilities_per_prompt(texts)
    expected = (raw.log() + torch.tensor([[0.5, 0.0, -0.5], [0.0, 0.0, 0.0]])[:, None]).softmax(2)
    assert torch.allclose(model.probabilities(texts), expected.mean(0), atol=1e-6)
    plain = LanguageModelSentiment(model_dir=tiny_lm_dir, prompts=prompts)
    assert plain.label_offsets is None and plain.baselines is not None
    with pytest.raises(SentimentModelError, match="1 label offset sets for 2 prompts"):
        LanguageModelSentiment(model_dir=tiny_lm_dir, prompts=prompts, label_offsets=offsets[:1])


def test_other_models_keep_the_hand_written_prompts(tiny_lm_dir):
    model = LanguageModelSentiment(model_dir=tiny_lm_dir)
    assert len(model.prompt_lengths) == len(llm_sentiment.PROMPTS)
    assert model.label_offsets is None


def test_committed_prompt_file_is_complete_and_holds_no_evaluation_text():
    prompts, offsets, record = llm_prompts.read()
    assert record["model"] == llm_sentiment.DEFAULT_LANGUAGE_MODEL
    assert record["model_sha256"] == llm_sentiment.LANGUAGE_MODELS[record["model"]].sha256
    assert record["instruction"] == llm_sentiment.INSTRUCTION
    assert len(prompts) == prompt_training.PROMPT_SETS
    assert {len(p) for p in prompts} == {prompt_training.EXAMPLES_PER_PROMPT}
    assert all(set(o) == set(LABELS) for o in offsets)
    excluded = student_exclusions()
    for prompt in prompts:
        assert {label for _, label in prompt} == set(LABELS)
        # no evaluation or development text, nor one inside an example
        assert not [text for text, _ in prompt if excluded.excludes(text)]
    # the committed design reads no retrieved examples (build's default)
    assert llm_prompts.retriever_of(record) is None and prompt_training.RETRIEVED_EXAMPLES == 0
    # the development lists of its build (a list added later is not in it)
    assert {"dev", "dev2", "dev3", "dev4", "dev5"} <= set(record["development_accuracy"])
    assert set(record["development_accuracy"]) <= set(development_lists())


def test_build_writes_a_file_the_backend_reads(tiny_lm_dir, tmp_path, monkeypatch):
    made = []

    def tiny_backend(model, prompts, retriever):
        made.append(
            LanguageModelSentiment(model_dir=tiny_lm_dir, prompts=prompts, retriever=retriever)
        )
        return made[-1]

    monkeypatch.setattr(llm_sentiment, "LanguageModelSentiment", tiny_backend)
    out = tmp_path / "prompts.json"
    record = prompt_training.build(
        out=out, examples_per_prompt=6, sets=2, fit_texts=12, retrieved=2
    )
    assert json.loads(out.read_text()) == record
    prompts, offsets, _ = llm_prompts.read(out)
    assert len(prompts) == 2 and all(len(p) == 6 for p in prompts)
    assert prompts[0] != prompts[1]  # two seeds, two draws
    # the retrieval examples: the generated texts not shown in a prompt
    retriever = llm_prompts.retriever_of(record)
    assert retriever.k == 2 and made[0].retriever.examples == retriever.examples
    in_prompts = {text for prompt in prompts for text, _ in prompt}
    assert not in_prompts & {text for text, _ in retriever.examples}
    excluded = student_exclusions()
    assert not [text for text, _ in retriever.examples if excluded.excludes(text)]
    assert {label for _, label in retriever.examples} == set(LABELS)
    assert (
        len(retriever.examples) + len(in_prompts) == record["provenance"]["training_set_utterances"]
    )
    assert llm_prompts.retriever_of({**record, "retrieval": None}) is None
    # a built file is read back whole with prompt_file=, as the README's call does
    monkeypatch.undo()  # the real backend class again
    reread = load_sentiment("llm", model_dir=tiny_lm_dir, prompt_file=out)
    assert len(reread.prompt_lengths) == 2 and reread.retriever.examples == retriever.examples
    assert torch.allclose(reread.label_offsets, made[0].label_offsets)
    with pytest.raises(SentimentModelError, match="prompt file is missing"):
        LanguageModelSentiment(model_dir=tiny_lm_dir, prompt_file=tmp_path / "none.json")
    with pytest.raises(SentimentModelError, match="not both"):
        LanguageModelSentiment(model_dir=tiny_lm_dir, prompts=prompts, prompt_file=out)
    assert torch.allclose(
        made[0].label_offsets, torch.tensor([[o[label] for label in LABELS] for o in offsets])
    )
    assert all(0 <= v <= 1 for v in record["development_accuracy"].values())


@pytest.mark.slow
def test_real_model_reproduces_the_recorded_development_accuracy():
    from voicereward.language import load_sentiment
    from voicereward.language.training import head as st

    _, _, record = llm_prompts.read()
    model = load_sentiment("llm")
    lists = development_lists()
    for name in record["development_accuracy"]:
        texts = lists[name]
        scores = model.score_batch([t.text for t in texts])
        accuracy = st.accuracy(scores, [t.label for t in texts])
        assert accuracy == pytest.approx(record["development_accuracy"][name], abs=0.01)
