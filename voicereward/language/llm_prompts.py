"""The committed many-shot prompts of the ``llm`` backend: where they are and how to read them.

The file ``voicereward/data/llm_prompts.json`` holds each prompt's examples and label
offsets (and, optionally, retrieval examples). How it was made, and what it measured, is
:mod:`voicereward.language.training.prompts`; this module only reads it, so the backend never
imports training code.
"""

from __future__ import annotations

import json
from pathlib import Path

from voicereward import resources
from voicereward.language.example_retrieval import ExampleRetriever

PROMPT_FILE = resources.DATA_DIR / "llm_prompts.json"
LABEL_WORDS = {-1: "negative", 0: "neutral", 1: "positive"}

Prompt = tuple[tuple[str, str], ...]


def retriever_of(record: dict) -> ExampleRetriever | None:
    """The example retriever a prompt file records (``None``: the file has none)."""
    retrieval = record.get("retrieval")
    if not retrieval:
        return None
    return ExampleRetriever(retrieval["examples"], retrieval["k"])


def read(path: str | Path = PROMPT_FILE) -> tuple[list[Prompt], list[dict[str, float]], dict]:
    """``(prompts, label offsets per prompt, the whole record)`` of a prompt file."""
    record = json.loads(Path(path).read_text(encoding="utf-8"))
    prompts = [tuple((text, label) for text, label in p["examples"]) for p in record["prompts"]]
    offsets = [dict(p["label_offsets"]) for p in record["prompts"]]
    return prompts, offsets, record
