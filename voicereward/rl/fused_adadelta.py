"""Adadelta with its update compiled into one pass over memory, for the batched trainer.

torch has fused CPU kernels for SGD, Adam and Adagrad but not for Adadelta, whose update runs
as eight elementwise operations, each a pass over the parameter, gradient and state tensors.
On the stacked weights of a batched ensemble (:mod:`voicereward.rl.ensemble`; 60 runs hold 3.3 M
weights in their first linear layer) that is memory bound: measured on 2 cores, 40 ms per
step for that tensor eagerly and 4.7 ms compiled by inductor into one loop (so Adadelta took
~45% of an ensemble's time per transition, against ~16% for fused Adam).

:class:`FusedAdadelta` is :class:`torch.optim.Adadelta` (same state, same defaults) whose
step compiles :func:`adadelta_update` for tensors of at least ``compile_min_size`` elements.
Smaller tensors, and every tensor where compiling is not possible (no C++ compiler, say),
take the same function eagerly, which performs torch's own single-tensor update operation
for operation (equal bit for bit; ``tests/test_fused_adadelta.py``). Compiled, the result
equals it up to rounding.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from typing import Any

import torch

log = logging.getLogger(__name__)

COMPILE_MIN_SIZE = 1 << 20
"""Tensors smaller than this (a single network: 57 k weights) are updated eagerly: compiling
cost 37 s the first time on a machine (inductor then caches it on disk; a new process still
traces it, a few seconds) and its call overhead outweighs the gain on small tensors."""


def adadelta_update(
    param: torch.Tensor,
    grad: torch.Tensor,
    square_avg: torch.Tensor,
    acc_delta: torch.Tensor,
    lr: float,
    rho: float,
    eps: float,
) -> None:
    """One Adadelta step of one tensor, in place: torch's ``_single_tensor_adadelta`` without
    weight decay, maximisation or complex numbers, operation for operation."""
    square_avg.mul_(rho).addcmul_(grad, grad, value=1 - rho)
    std = square_avg.add(eps).sqrt_()
    delta = acc_delta.add(eps).sqrt_()
    delta.div_(std).mul_(grad)
    acc_delta.mul_(rho).addcmul_(delta, delta, value=1 - rho)
    param.add_(delta, alpha=-lr)


class FusedAdadelta(torch.optim.Adadelta):
    """:class:`torch.optim.Adadelta` whose update of large tensors is one compiled kernel.

    :param params: parameters (or parameter groups) to optimise
    :param lr: learning rate (Table 3: 0.001)
    :param compile_min_size: tensors with at least this many elements use the compiled update
    """

    def __init__(
        self,
        params: Iterable[Any],
        lr: float = 1.0,
        compile_min_size: int = COMPILE_MIN_SIZE,
    ) -> None:
        super().__init__(params, lr=lr)
        self.compile_min_size = compile_min_size

    @torch.no_grad()
    def step(self, closure: Callable[[], float] | None = None) -> float | None:
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        for group in self.param_groups:
            if group["weight_decay"] or group["maximize"] or group["differentiable"]:
                raise ValueError("FusedAdadelta implements plain Adadelta only")
            lr, rho, eps = float(group["lr"]), group["rho"], group["eps"]
            for param in group["params"]:
                if param.grad is None:
                    continue
                if param.grad.is_sparse or torch.is_complex(param):
                    raise ValueError("FusedAdadelta takes dense real tensors only")
                state = self.state[param]
                if not state:  # as torch's Adadelta initialises it
                    state["step"] = torch.zeros((), dtype=torch.get_default_dtype())
                    state["square_avg"] = torch.zeros_like(param)
                    state["acc_delta"] = torch.zeros_like(param)
                state["step"] += 1
                update = _compiled_update() if param.numel() >= self.compile_min_size else None
                args = (param, param.grad, state["square_avg"], state["acc_delta"], lr, rho, eps)
                if update is not None:
                    try:
                        update(*args)
                        continue
                    except Exception as exc:  # noqa: BLE001 - any compiler failure: run eagerly
                        _give_up_compiling(exc)
                adadelta_update(*args)
        return loss


_COMPILED: dict[str, Any] = {}


def _compiled_update() -> Callable[..., None] | None:
    """:func:`adadelta_update` compiled once per process (any tensor size), or ``None`` once
    compiling has failed here."""
    if "update" not in _COMPILED:
        _COMPILED["update"] = torch.compile(adadelta_update, dynamic=True)
    return _COMPILED["update"]


def _give_up_compiling(error: Exception) -> None:
    log.warning("Adadelta runs eagerly (slower): compiling its update failed: %s", error)
    _COMPILED["update"] = None
