"""A tiny random causal language model for the llm backend's tests (says nothing true about
sentiment; it exercises the plumbing the real model runs through)."""

from __future__ import annotations

from pathlib import Path

import torch

from voicereward.language.base import default_encoder_path


def save_tiny_lm(folder: Path) -> Path:
    """Write a 2-layer GPT-2 with a local tokenizer into ``folder``; return it."""
    from transformers import AutoTokenizer, GPT2Config, GPT2LMHeadModel

    tokenizer = AutoTokenizer.from_pretrained(default_encoder_path())  # any local tokenizer
    torch.manual_seed(0)
    config = GPT2Config(
        vocab_size=tokenizer.vocab_size, n_positions=512, n_embd=32, n_layer=2, n_head=2
    )
    GPT2LMHeadModel(config).save_pretrained(folder)
    tokenizer.save_pretrained(folder)
    return folder
