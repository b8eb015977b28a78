"""Linear layers stored input-major, for fast inference on a few rows.

``nn.Linear`` keeps its weight ``(out, in)`` and multiplies by its transpose. On the CPU, at the
few rows of one short phrase (a token per row), MKL's product with a transposed operand is
several times slower than with a contiguous ``(in, out)`` one: measured on 2 cores, 8 rows
through a 384x384 layer took 240 us as ``F.linear`` and 45 us as ``addmm`` with the weight
stored ``(in, out)``; 1536-wide layers 2x. With hundreds of rows the two are within noise of
each other. The sentence encoders swap their linear layers for :class:`InputMajorLinear` once
loaded; the products are the same, summed by another kernel (differences ~1e-6).
"""

from __future__ import annotations

import torch
from torch import nn


class InputMajorLinear(nn.Module):
    """``y = x W^T + b`` with ``W^T`` stored contiguous; inference only (no state-dict
    compatibility with ``nn.Linear``).

    :param linear: the layer to copy (not modified)
    """

    def __init__(self, linear: nn.Linear) -> None:
        super().__init__()
        self.in_features, self.out_features = linear.in_features, linear.out_features
        self.weight_t = nn.Parameter(linear.weight.detach().T.contiguous(), requires_grad=False)
        bias = linear.bias.detach() if linear.bias is not None else torch.zeros(self.out_features)
        self.bias = nn.Parameter(bias.clone(), requires_grad=False)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        rows = inputs.reshape(-1, self.in_features)
        return torch.addmm(self.bias, rows, self.weight_t).view(*inputs.shape[:-1], -1)


def use_input_major_linears(module: nn.Module) -> int:
    """Replace every ``nn.Linear`` inside ``module`` by an :class:`InputMajorLinear`, in place;
    returns how many were replaced."""
    replaced = 0
    for name, child in list(module.named_children()):
        if isinstance(child, nn.Linear):
            setattr(module, name, InputMajorLinear(child))
            replaced += 1
        else:
            replaced += use_input_major_linears(child)
    return replaced
