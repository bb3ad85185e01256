"""A lean step for a ``torch.optim.Adam(fused=True)`` optimizer, for one update per environment step.

``Adam.step()`` walks its parameters in Python every call (grad checks, state look-ups, grouping by device)
before launching the fused kernel; with a batch of one that bookkeeping costs more than the arithmetic. This
class keeps the optimizer (and so its ``state_dict``, saved by SB3) as the single source of truth, caches the
lists of its state tensors, and calls the same fused kernel with the same arguments as ``Adam.step()`` does.
The result is bit-identical to ``Adam(fused=True).step()`` (pinned by a test, since ``torch._fused_adam_`` is a
private op). When the optimizer is anything else (another class, several parameter groups, amsgrad, ...),
:meth:`FastAdamStep.step` falls back to writing ``.grad`` and calling ``optimizer.step()``.
"""

from collections.abc import Sequence

import torch as th

__all__ = ["FastAdamStep"]


def _fast_path_possible(optimizer: th.optim.Optimizer) -> bool:
    if type(optimizer) is not th.optim.Adam or len(optimizer.param_groups) != 1 or not hasattr(th, "_fused_adam_"):
        return False
    group = optimizer.param_groups[0]
    return (
        bool(group.get("fused"))
        and not group.get("amsgrad", False)
        and not group.get("capturable", False)
        and not group.get("differentiable", False)
        and not group.get("decoupled_weight_decay", False)
        and not group.get("maximize", False)
        and not th.is_tensor(group["lr"])
        and all(p.dtype == th.float32 and not p.is_complex() for p in group["params"])
        and len({p.device for p in group["params"]}) == 1
    )


class FastAdamStep:
    """
    Apply an optimizer step from a list of gradients (one per parameter, in the optimizer's order).

    :param optimizer: the optimizer to step (its state is created here if empty, as Adam does lazily)
    """

    def __init__(self, optimizer: th.optim.Optimizer):
        self.optimizer = optimizer
        self.params: list[th.Tensor] = [p for group in optimizer.param_groups for p in group["params"]]
        self.fast = _fast_path_possible(optimizer)
        self.exp_avgs: list[th.Tensor] = []
        self.exp_avg_sqs: list[th.Tensor] = []
        self.state_steps: list[th.Tensor] = []

    def _refresh(self) -> None:
        """(Re)build the cached state lists; needed after ``optimizer.load_state_dict`` replaced the tensors."""
        exp_avgs, exp_avg_sqs, steps = [], [], []
        for p in self.params:
            state = self.optimizer.state[p]
            if len(state) == 0:  # the lazy initialisation of Adam._init_group for fused=True
                state["step"] = th.zeros((), dtype=th.float32, device=p.device)
                state["exp_avg"] = th.zeros_like(p, memory_format=th.preserve_format)
                state["exp_avg_sq"] = th.zeros_like(p, memory_format=th.preserve_format)
            exp_avgs.append(state["exp_avg"])
            exp_avg_sqs.append(state["exp_avg_sq"])
            steps.append(state["step"])
        self.exp_avgs, self.exp_avg_sqs, self.state_steps = exp_avgs, exp_avg_sqs, steps

    def step(self, grads: Sequence[th.Tensor]) -> None:
        """
        :param grads: the gradient of each parameter (same order as the optimizer's parameters)
        """
        # The fused kernel walks a gradient in its parameter's memory layout: a gradient with other strides (e.g.
        # the transposed weight gradient of a linear layer run under torch.func.vmap) is copied into that layout.
        grads = [
            g if g.stride() == p.stride() else th.empty_like(p, memory_format=th.preserve_format).copy_(g)
            for p, g in zip(self.params, grads, strict=True)
        ]
        if not self.fast:
            for p, g in zip(self.params, grads, strict=True):
                p.grad = g
            self.optimizer.step()
            for p in self.params:
                p.grad = None
            return
        state0 = self.optimizer.state.get(self.params[0])
        if not self.exp_avgs or state0 is None or state0.get("exp_avg") is not self.exp_avgs[0]:
            self._refresh()
        group = self.optimizer.param_groups[0]
        beta1, beta2 = group["betas"]
        th._foreach_add_(self.state_steps, 1)
        th._fused_adam_(
            self.params,
            grads,
            self.exp_avgs,
            self.exp_avg_sqs,
            [],
            self.state_steps,
            amsgrad=False,
            lr=group["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=group["weight_decay"],
            eps=group["eps"],
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )
