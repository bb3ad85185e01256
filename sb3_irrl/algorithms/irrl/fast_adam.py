"""A lean step for a ``torch.optim.Adam(fused=True)`` optimizer, for one update per environment step.

``Adam.step()`` walks its parameters in Python every call (grad checks, state look-ups, grouping by device)
before launching the fused kernel; with a batch of one that bookkeeping costs more than the arithmetic. This
class keeps the optimizer (and so its ``state_dict``, saved by SB3) as the single source of truth, caches the
lists of its state tensors, and calls the same fused kernel with the same arguments as ``Adam.step()`` does.
The result is bit-identical to ``Adam(fused=True).step()`` (pinned by a test, since ``torch._fused_adam_`` is a
private op). When the optimizer is anything else (another class, several parameter groups, amsgrad, ...),
:meth:`FastAdamStep.step` falls back to writing ``.grad`` and calling ``optimizer.step()``.

An optimizer over parameters stacked on a leading learner axis (``K`` independent learners) may give every learner
its own learning rate and its own step count (:meth:`FastAdamStep.set_learning_rates`, ``learner_steps``): Adam is
element-wise, so learner ``k``'s slices are stepped by the same kernel (``torch.optim.adam.adam``, fused or not as the
optimizer is) with learner ``k``'s learning rate and bias corrections, exactly as its own optimizer would.
"""

from collections.abc import Callable, Sequence
from typing import Any

import torch as th
from torch.optim.adam import adam as adam_kernel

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
    :param learner_steps: for parameters stacked on a leading learner axis, every learner's step count (None: the
        learners share the optimizer's own count). The optimizer's ``state["step"]`` then holds learner 0's count.
    """

    def __init__(self, optimizer: th.optim.Optimizer, learner_steps: Sequence[float] | None = None):
        self.optimizer = optimizer
        self.params: list[th.Tensor] = [p for group in optimizer.param_groups for p in group["params"]]
        self.fast = _fast_path_possible(optimizer)
        self.exp_avgs: list[th.Tensor] = []
        self.exp_avg_sqs: list[th.Tensor] = []
        self.state_steps: list[th.Tensor] = []
        #: one learning rate per learner (None: the parameter group's, shared)
        self.learner_lrs: list[float] | None = None
        #: per learner, one step-count tensor per parameter (None: shared); the kernel increments them
        self.learner_steps: list[list[th.Tensor]] | None = None
        if learner_steps is not None:
            self._check_per_learner_possible()
            self.learner_steps = [[th.tensor(float(count), dtype=th.float32) for _ in self.params] for count in learner_steps]
        self._slices: tuple[list[list[th.Tensor]], list[list[th.Tensor]], list[list[th.Tensor]]] | None = None

    def _check_per_learner_possible(self) -> None:
        group = self.optimizer.param_groups[0]
        if type(self.optimizer) is not th.optim.Adam or len(self.optimizer.param_groups) != 1 or group.get("amsgrad"):
            raise ValueError(
                "per-learner learning rates and step counts need a torch.optim.Adam with one parameter group and "
                f"amsgrad=False, got {type(self.optimizer).__name__} with {len(self.optimizer.param_groups)} groups"
            )

    @property
    def n_learners(self) -> int:
        """The size of the parameters' leading axis."""
        return int(self.params[0].shape[0])

    def set_learning_rates(self, lr: float | Sequence[float]) -> None:
        """
        :param lr: the learning rate, or one per learner (stacked parameters; equal values share one kernel call)
        """
        group = self.optimizer.param_groups[0]
        if isinstance(lr, float | int):
            group["lr"], self.learner_lrs = float(lr), None
            return
        values = [float(value) for value in lr]
        if len(values) != self.n_learners:
            raise ValueError(f"{len(values)} learning rates for {self.n_learners} learners")
        group["lr"] = values[0]  # what the optimizer's state_dict shows
        if self.learner_steps is None and all(value == values[0] for value in values):
            self.learner_lrs = None
        else:
            self._check_per_learner_possible()
            self.learner_lrs = values

    def learner_step(self, k: int) -> float:
        """:return: learner ``k``'s step count"""
        if self.learner_steps is not None:
            return float(self.learner_steps[k][0])
        state = self.optimizer.state.get(self.params[0])
        return float(state["step"]) if state else 0.0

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
        if self.learner_lrs is not None or self.learner_steps is not None:
            self._step_per_learner(grads)
            return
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

    @th.no_grad()
    def _step_per_learner(self, grads: Sequence[th.Tensor]) -> None:
        """Step learner ``k``'s slices with its learning rate and step count, one kernel call per learner."""
        n_learners = self.n_learners
        state0 = self.optimizer.state.get(self.params[0])
        if self._slices is None or not self.exp_avgs or state0 is None or state0.get("exp_avg") is not self.exp_avgs[0]:
            self._refresh()
            per_learner = [list(tensors) for tensors in zip(*(p.detach().unbind(0) for p in self.params), strict=True)]
            exp_avgs = [list(tensors) for tensors in zip(*(m.unbind(0) for m in self.exp_avgs), strict=True)]
            exp_avg_sqs = [list(tensors) for tensors in zip(*(v.unbind(0) for v in self.exp_avg_sqs), strict=True)]
            self._slices = (per_learner, exp_avgs, exp_avg_sqs)
        if self.learner_steps is None:  # from now on every learner keeps its own count
            shared = float(self.state_steps[0])
            self.learner_steps = [[th.tensor(shared, dtype=th.float32) for _ in self.params] for _ in range(n_learners)]
        params, exp_avgs, exp_avg_sqs = self._slices
        grad_slices = list(zip(*(g.unbind(0) for g in grads), strict=True))
        group = self.optimizer.param_groups[0]
        beta1, beta2 = group["betas"]
        lrs = self.learner_lrs if self.learner_lrs is not None else [float(group["lr"])] * n_learners
        settings: dict[str, Any] = {
            "amsgrad": False,
            "beta1": beta1,
            "beta2": beta2,
            "weight_decay": group["weight_decay"],
            "eps": group["eps"],
        }
        kernel: Callable[..., Any]
        if self.fast:  # the kernel of Adam(fused=True).step(), called as in step(): the counts incremented first
            th._foreach_add_([count for counts in self.learner_steps for count in counts], 1)
            kernel = th._fused_adam_
            settings.update(maximize=False, grad_scale=None, found_inf=None)
        else:
            kernel = adam_kernel
            settings.update(
                foreach=False,
                maximize=group.get("maximize", False),
                decoupled_weight_decay=group.get("decoupled_weight_decay", False),
            )
        for k in range(n_learners):
            kernel(
                params[k], list(grad_slices[k]), exp_avgs[k], exp_avg_sqs[k], [], self.learner_steps[k], lr=lrs[k], **settings
            )
        for step in self.state_steps:  # the optimizer's own count: learner 0's
            step.copy_(self.learner_steps[0][0])
