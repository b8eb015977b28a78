"""A lean inference forward for BERT encoders such as all-MiniLM-L6-v2.

Why: at one short phrase, transformers' ``BertModel`` spends about a third of its time outside
the arithmetic (module calls, mask construction, output containers). Measured on 2 cores, in
one process on the same texts, one student call took 16.3 ms through ``BertModel`` (weights
already input-major) and 10.5-10.9 ms through this forward (another run: 12.4-12.8 against
8.6-9.7 ms); the scores of 738 texts agreed to 7e-6.

:class:`BertInference` computes what ``BertModel(...).last_hidden_state`` computes in
evaluation mode (absolute position embeddings, post-layer-norm blocks, exact GELU, no dropout),
from the model's own weight tensors: the linear weights are re-stored input-major in place
(:func:`voicereward.language.fast_linear.store_weights_input_major`) and read as ``(in, out)``
views; only query, key and value are copied, fused into one product per layer. :func:`supports` says
whether a model is of that kind; callers keep ``BertModel`` for any other.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F


def supports(model: Any) -> bool:
    """Whether ``model`` is a transformers ``BertModel`` this forward reproduces."""
    config = getattr(model, "config", None)
    return (
        type(model).__name__ == "BertModel"
        and getattr(config, "position_embedding_type", "absolute") == "absolute"
        and getattr(config, "hidden_act", None) == "gelu"
        and not getattr(config, "is_decoder", False)
    )


def _input_major(linear: torch.nn.Linear) -> tuple[torch.Tensor, torch.Tensor]:
    return linear.weight.detach().T.contiguous(), linear.bias.detach()


class BertInference:
    """``last_hidden_state`` of a ``BertModel`` in evaluation mode, without the module tree.

    :param model: a loaded ``BertModel`` (see :func:`supports`); its weights are shared, so
        load any fine-tuned weights into it before building this.
    """

    def __init__(self, model: Any) -> None:
        if not supports(model):
            raise ValueError(f"not a BERT encoder this forward reproduces: {type(model).__name__}")
        from voicereward.language.fast_linear import store_weights_input_major

        store_weights_input_major(model)  # so the (in, out) views below are free
        config = model.config
        self.heads = config.num_attention_heads
        self.width = config.hidden_size
        embeddings = model.embeddings
        self.words = embeddings.word_embeddings.weight.detach()
        self.positions = embeddings.position_embeddings.weight.detach()
        self.token_types = embeddings.token_type_embeddings.weight.detach()
        self.embedding_norm = embeddings.LayerNorm
        self.layers = []
        for layer in model.encoder.layer:
            attention = layer.attention
            parts = [attention.self.query, attention.self.key, attention.self.value]
            self.layers.append(
                (
                    torch.cat([p.weight.detach() for p in parts]).T.contiguous(),
                    torch.cat([p.bias.detach() for p in parts]),
                    *_input_major(attention.output.dense),
                    attention.output.LayerNorm,
                    *_input_major(layer.intermediate.dense),
                    *_input_major(layer.output.dense),
                    layer.output.LayerNorm,
                )
            )

    def __call__(
        self,
        input_ids: torch.Tensor,
        attention_mask: torch.Tensor,
        token_type_ids: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Hidden states ``(batch, tokens, width)`` of padded token ids ``(batch, tokens)``."""
        batch, length = input_ids.shape
        width, heads = self.width, self.heads
        with torch.inference_mode():
            types = self.token_types[0 if token_type_ids is None else token_type_ids]
            hidden = self.words[input_ids] + self.positions[:length] + types
            hidden = _norm(hidden.reshape(batch * length, width), self.embedding_norm)
            # Padded keys are masked; a phrase alone (no padding) needs no mask.
            mask = None if bool(attention_mask.all()) else attention_mask[:, None, None, :].bool()
            for layer in self.layers:
                qkv_w, qkv_b, out_w, out_b, norm1, mid_w, mid_b, down_w, down_b, norm2 = layer
                qkv = torch.addmm(qkv_b, hidden, qkv_w).view(batch, length, 3, heads, -1)
                q, k, v = qkv.permute(2, 0, 3, 1, 4)  # each (batch, heads, tokens, head width)
                context = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
                context = context.transpose(1, 2).reshape(batch * length, width)
                hidden = _norm(torch.addmm(out_b, context, out_w) + hidden, norm1)
                middle = F.gelu(torch.addmm(mid_b, hidden, mid_w))
                hidden = _norm(torch.addmm(down_b, middle, down_w) + hidden, norm2)
            return hidden.view(batch, length, width)


def _norm(hidden: torch.Tensor, norm: torch.nn.LayerNorm) -> torch.Tensor:
    return F.layer_norm(hidden, norm.normalized_shape, norm.weight, norm.bias, norm.eps)
