"""Linear layers whose weights are stored input-major, for fast inference on a few rows.

``nn.Linear`` keeps its weight ``(out, in)`` row-major and multiplies by its transpose. On the
CPU, at the few rows of one short phrase (a token per row), MKL's product with that transposed
operand is several times slower than with one stored ``(in, out)`` contiguously: measured on 2
cores, 8 rows through a 384x384 layer took 230-240 us with the stock layout and 46 us with the
weight's storage transposed; 1536-wide layers 2x. :func:`store_weights_input_major` gives each
layer's weight that storage and leaves everything else as it was: the same ``nn.Linear``, the
same shape, values and state-dict keys (the weight becomes a column-major view), the same
products (the scores of every evaluation list came out identical).
"""

from __future__ import annotations

import torch
from torch import nn


def store_weights_input_major(module: nn.Module) -> int:
    """Re-store every ``nn.Linear`` weight inside ``module`` as the transpose of a contiguous
    ``(in, out)`` tensor, in place; returns how many layers were changed."""
    changed = 0
    with torch.no_grad():
        for layer in module.modules():
            if isinstance(layer, nn.Linear) and layer.weight.is_contiguous():
                # Transposed into its own storage: a new tensor per layer would leave the
                # freed originals in the allocator's heap (+52 MB resident for MiniLM).
                storage = layer.weight.data.view(-1)
                storage.copy_(layer.weight.data.T.contiguous().view(-1))
                layer.weight.data = storage.view(layer.in_features, layer.out_features).T
                changed += 1
    return changed


def is_input_major(weight: torch.Tensor) -> bool:
    """Whether ``weight`` ``(out, in)`` is stored as a contiguous ``(in, out)`` tensor."""
    return weight.T.is_contiguous() and not weight.is_contiguous()
