"""Making the ``llm`` backend's many-shot prompts (read back by ``language.llm_prompts``).

Measured on the five development lists of the time (852 hand-written texts,
``corpora/sentiment_dev.csv`` to ``sentiment_dev5.csv``; 2026-12-17), Gemma 3 270M read with the
three hand-written six-example prompts of :data:`voicereward.language.llm.PROMPTS` got 72.5%
right: it called 179 of 368 criticisms and corrections positive or neutral. Longer prompts of
generated feedback read better, and content-free calibration then *hurts* (it assumes "N/A"
carries the label bias that real feedback does): with three prompts of 24 examples, uncalibrated
85.0-88.1%, content-free calibrated 77.8-84.4%, and with per-prompt label offsets fitted on
generated texts 89.1-90.1% (two disjoint triples of example sets). 48 examples per prompt were
no better than 24 and slower (content-free calibrated; not tried with offsets); eight prompts
with offsets no better than three.

So the default prompts are :func:`build`'s output, committed as ``voicereward/data/
llm_prompts.json``:

1. each prompt's examples are drawn from the student's generated training texts
   (:func:`voicereward.language.student.training_examples`: every evaluation and development
   text excluded), stratified round-robin over (kind, label) so that every kind of feedback
   and every label appears (:func:`draw_examples`);
2. each prompt's label offsets (one bias per label on the log-probabilities: the correction
   of Zhao et al. 2021, but fitted by cross-entropy on :data:`FIT_TEXTS` other generated
   texts with their construction labels instead of read off content-free inputs;
   :func:`fit_label_offsets`);
3. the development lists' accuracy is measured and recorded (never the evaluation lists').

The committed file (seed 0): 89.3% on the development lists (91 errors of 852).

``build(retrieved=k)`` also records the generated texts not in a prompt as retrieval examples:
each text is then read with its ``k`` nearest ones (:mod:`voicereward.language.example_retrieval`).
One prompt (seed 2) with four: 51 errors on dev..dev5, but on ``sentiment_dev6.csv`` 19 against the
committed file's 22 of 211, and one text took 400.6 ms: not adopted (README, sentiment).

``voicereward sentiment llm-prompts`` rebuilds the file (a few minutes on 2 cores).
"""

from __future__ import annotations

import json
import random
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from voicereward.language.example_retrieval import ExampleRetriever
from voicereward.language.llm_prompts import LABEL_WORDS, PROMPT_FILE, Prompt

EXAMPLES_PER_PROMPT = 24
PROMPT_SETS = 3
FIT_TEXTS = 300
RETRIEVED_EXAMPLES = 0
PROMPT_SEED = 0


def draw_examples(utterances: Sequence[Any], k: int, seed: int) -> Prompt:
    """``k`` ``(text, label word)`` examples, one (kind, label) stratum after another in a
    seeded order, then shuffled so that no label sits in a fixed place."""
    rng = random.Random(seed)
    strata: dict[tuple[str, int], list[Any]] = defaultdict(list)
    for utterance in utterances:
        strata[(utterance.kind, utterance.label)].append(utterance)
    keys = sorted(strata)
    rng.shuffle(keys)
    pools = {key: rng.sample(strata[key], len(strata[key])) for key in keys}
    if k > len(utterances):
        raise ValueError(f"cannot draw {k} examples from {len(utterances)} utterances")
    drawn: list[tuple[str, str]] = []
    while len(drawn) < k:
        for key in keys:
            if pools[key] and len(drawn) < k:
                utterance = pools[key].pop()
                drawn.append((utterance.text, LABEL_WORDS[utterance.label]))
    rng.shuffle(drawn)
    return tuple(drawn)


def fit_label_offsets(probabilities: Any, labels: Sequence[int]) -> Any:
    """Per-prompt log-probability offsets ``[prompts, 3]`` that minimise the cross-entropy of
    ``softmax(log p + offset)`` against ``labels`` (-1, 0, +1), each prompt on its own.

    ``probabilities``: ``[prompts, texts, 3]`` uncalibrated label probabilities (label order
    negative, neutral, positive). The offsets are centred (only their differences matter).
    """
    import torch

    logs = probabilities.double().clamp_min(1e-12).log()
    target = torch.tensor([label + 1 for label in labels]).repeat(logs.shape[0])
    offsets = torch.zeros(logs.shape[0], 1, 3, dtype=torch.float64, requires_grad=True)
    optimiser = torch.optim.LBFGS([offsets], max_iter=200, line_search_fn="strong_wolfe")

    def loss() -> Any:
        optimiser.zero_grad()
        value = torch.nn.functional.cross_entropy((logs + offsets).reshape(-1, 3), target)
        value.backward()
        return value

    optimiser.step(loss)
    fitted = offsets.detach()[:, 0]
    return (fitted - fitted.mean(1, keepdim=True)).float()


def build(
    out: str | Path = PROMPT_FILE,
    examples_per_prompt: int = EXAMPLES_PER_PROMPT,
    sets: int = PROMPT_SETS,
    fit_texts: int = FIT_TEXTS,
    retrieved: int = RETRIEVED_EXAMPLES,
    seed: int = PROMPT_SEED,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Draw the prompts, fit their offsets for the default language model (each text read
    with its ``retrieved`` nearest other generated examples; 0: none), measure the
    development lists; write ``out``."""
    from voicereward.files import write_atomic
    from voicereward.language import llm as llm_sentiment
    from voicereward.language.training import head as st
    from voicereward.language.training.student import development_lists, training_examples

    name = llm_sentiment.DEFAULT_LANGUAGE_MODEL
    utterances, stats = training_examples()
    prompts = [draw_examples(utterances, examples_per_prompt, seed + i) for i in range(sets)]
    in_prompts = {text for prompt in prompts for text, _ in prompt}
    pool = [u for u in utterances if u.text not in in_prompts]
    fit_set = random.Random(seed + sets).sample(pool, fit_texts)
    # the retrieval examples: every generated text not in a prompt (a fit text is never shown
    # its own labelled copy: the retriever skips the text itself)
    examples = [(u.text, LABEL_WORDS[u.label]) for u in pool]
    retriever = ExampleRetriever(examples, retrieved) if retrieved else None
    lm = llm_sentiment.LanguageModelSentiment(model=name, prompts=prompts, retriever=retriever)
    if progress:
        progress(f"fitting label offsets on {fit_texts} generated texts")
    raw = lm.label_probabilities_per_prompt([u.text for u in fit_set])
    offsets = fit_label_offsets(raw, [u.label for u in fit_set])
    lm.label_offsets = offsets
    development = {}
    for list_name, texts in development_lists().items():
        if progress:
            progress(f"development list {list_name} ({len(texts)} texts)")
        scores = lm.score_batch([t.text for t in texts])
        development[list_name] = st.accuracy(scores, [t.label for t in texts])
    spec = llm_sentiment.LANGUAGE_MODELS[name]
    record = {
        "model": name,
        "model_sha256": spec.sha256,
        "instruction": llm_sentiment.INSTRUCTION,
        "prompts": [
            {
                "seed": seed + i,
                "examples": [list(example) for example in prompt],
                "label_offsets": {
                    label: round(float(value), 6)
                    for label, value in zip(llm_sentiment.LABELS, offsets[i], strict=True)
                },
            }
            for i, prompt in enumerate(prompts)
        ],
        "provenance": {
            "examples": "drawn from voicereward.language.training.utterances via "
            "sentiment_student.training_examples (evaluation and development texts excluded), "
            "stratified by (kind, label); see voicereward.language.training.prompts.draw_examples",
            "training_set_utterances": stats["utterances"],
            "fit_texts": fit_texts,
            "fit_sample_seed": seed + sets,
            "fit": "per-prompt label offsets, cross-entropy against construction labels",
        },
        "development_accuracy": development,
        "accuracy_rule": f"sign for +-1; |score| < {st.NEUTRAL_MAX} for 0",
    }
    if retriever is not None:
        record["retrieval"] = {"k": retrieved, "examples": [list(e) for e in examples]}
        record["provenance"]["retrieval"] = (
            "the k generated examples nearest each text by word overlap, between the prompt "
            "and the text (voicereward.language.example_retrieval)"
        )
    write_atomic(Path(out), json.dumps(record, indent=1) + "\n")
    return record
