"""The stacked state of :class:`~sb3_irrl.algorithms.irrl.BatchedIRRL`: ``K`` learners' parameters, optimizer states,
temperatures and input statistics stacked on a leading learner axis, and written back into the learners.

:class:`StackedLearnersMixin` builds the stacks from the learners (:meth:`~StackedLearnersMixin._build`) and writes
them back (:meth:`~StackedLearnersMixin.sync`), as :mod:`~sb3_irrl.algorithms.irrl.learner_state` does for one
IRRL learner's saved state; :class:`StackedModule` runs ``K`` copies of one network as one call; the helpers
stack observations, optimizer states and the input statistics' update.
"""

import copy
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import nn

from sb3_irrl.algorithms.irrl.fast_adam import FastAdamStep
from sb3_irrl.algorithms.irrl.functional import Acted, UpdateState
from sb3_irrl.algorithms.irrl.irrl import IRRL
from sb3_irrl.common.normalization import InputNormalizer

__all__ = ["StackedLearnersMixin", "StackedModule"]


class StackedModule:
    """
    ``K`` copies of one module architecture with their own parameters, run as one call under :func:`torch.func.vmap`.

    The parameters are stacked on a leading learner axis (:func:`torch.func.stack_module_state`); they are leaf
    tensors with gradient, so ``torch.autograd.grad`` of a sum over the learners gives the stacked per-learner
    gradients. ``buffer_names`` lists the buffers that differ between the copies and that the forward pass reads
    (the input normalizer's statistics), stacked too; the other buffers are shared constants. Each call swaps the
    learner slices into ``template``'s parameter and buffer dicts (a lean ``functional_call``: a few dict writes).

    :param modules: the ``K`` modules (same architecture); their values are copied
    :param template: a module of the same architecture that runs the forward passes (a copy of ``modules[0]``
        not used elsewhere)
    :param buffer_names: the buffers to stack (dotted names)
    """

    def __init__(self, modules: Sequence[nn.Module], template: nn.Module, buffer_names: Sequence[str] = ()) -> None:
        self.template = template
        names = [name for name, _ in template.named_parameters()]
        # The weights of nn.Linear layers are held as (K, in, out) leaves and handed to the module as their
        # transposed (K, out, in) views: vmap's linear backward writes the weight gradient in that layout, so the
        # gradients of the leaves come out contiguous and the fused optimizer step needs no copy of them.
        self.transposed: list[bool] = []
        for name in names:
            module_name, _, attr = name.rpartition(".")
            self.transposed.append(attr == "weight" and isinstance(template.get_submodule(module_name), nn.Linear))
        self.params: list[th.Tensor] = [
            self.stack(i, [m.get_parameter(name).detach() for m in modules]).requires_grad_(True)
            for i, name in enumerate(names)
        ]
        self.buffer_names = list(buffer_names)
        self.buffers = [th.stack([m.get_buffer(name).detach() for m in modules]) for name in self.buffer_names]
        self._slots: list[tuple[dict[str, th.Tensor | None], str]] = []
        for name in names:
            module_name, _, attr = name.rpartition(".")
            self._slots.append((template.get_submodule(module_name)._parameters, attr))  # type: ignore[arg-type]
        for name in self.buffer_names:
            module_name, _, attr = name.rpartition(".")
            self._slots.append((template.get_submodule(module_name)._buffers, attr))  # type: ignore[arg-type]

    def stack(self, i: int, tensors: Sequence[th.Tensor]) -> th.Tensor:
        """
        :param i: the parameter's index (``template.named_parameters()`` order)
        :param tensors: one tensor per learner, shaped as the parameter (its value, or an optimizer moment)
        :return: the stacked tensor in the layout of :attr:`params` ``[i]``
        """
        if self.transposed[i]:
            return th.stack([t.t() for t in tensors])
        return th.stack(list(tensors))

    def unstack(self, i: int, stacked: th.Tensor, k: int) -> th.Tensor:
        """
        :param i: the parameter's index
        :param stacked: a tensor in the layout of :attr:`params` ``[i]``
        :param k: the learner
        :return: learner ``k``'s slice, shaped as the parameter (a view)
        """
        return stacked[k].t() if self.transposed[i] else stacked[k]

    def call(self, method: Callable[..., th.Tensor | tuple[th.Tensor, ...]], *args: object) -> object:
        """
        Run ``method`` (a bound method of ``template``, or any function of it) for every learner.

        :param method: the function to run; it reads the template's parameters
        :param args: its arguments, each with a leading learner axis (tensors or dicts of tensors)
        :return: its outputs, with a leading learner axis
        """
        slots = self._slots

        def run(tensors: list[th.Tensor], *inputs: object) -> object:
            saved = [slot[attr] for slot, attr in slots]
            for (slot, attr), value in zip(slots, tensors, strict=True):
                slot[attr] = value
            try:
                return method(*inputs)
            finally:
                for (slot, attr), value in zip(slots, saved, strict=True):  # type: ignore[assignment]
                    slot[attr] = value

        params = [p.transpose(1, 2) if t else p for p, t in zip(self.params, self.transposed, strict=True)]
        return th.func.vmap(run)([*params, *self.buffers], *args)


def _stack_obs(observations: Sequence[PyTorchObs]) -> PyTorchObs:
    """Stack per-learner observations (tensors or dicts of tensors) on a new leading learner axis."""
    first = observations[0]
    if isinstance(first, dict):
        return {key: th.stack([obs[key] for obs in observations]) for key in first}  # type: ignore[index]
    return th.stack(observations)  # type: ignore[arg-type]


def _normalizer_buffer_names(module: th.nn.Module) -> list[str]:
    """The dotted names of the input-normalizer buffers that ``module``'s forward pass reads."""
    return [
        f"{prefix}.{name}" if prefix else name
        for prefix, sub in module.named_modules()
        if isinstance(sub, InputNormalizer)
        for name in sub.affine_buffer_names
    ]


def _stacked_optimizer(
    optimizers: Sequence[th.optim.Optimizer], params: list[th.Tensor], stack: Callable[[int, list[th.Tensor]], th.Tensor]
) -> FastAdamStep:
    """
    One optimizer of the same class and settings over the stacked parameters, its state stacked from the learners'.

    :param optimizers: the learners' optimizers
    :param params: the stacked parameters (the optimizers' order)
    :param stack: stacks the learners' tensors of parameter ``i`` in the layout of ``params[i]``
    :return: its stepper; every learner keeps its step count (an optimizer that has not stepped: 0, zero moments)
    """
    first = optimizers[0]
    if len(first.param_groups) != 1:
        raise ValueError("BatchedIRRL needs optimizers with one parameter group")
    settings = {key: value for key, value in first.param_groups[0].items() if key not in ("params", "initial_lr")}
    stacked = type(first)(params, **settings)
    counts = [0.0] * len(optimizers)
    for i, param in enumerate(params):
        own = [opt.param_groups[0]["params"][i] for opt in optimizers]
        states = [opt.state[p] for opt, p in zip(optimizers, own, strict=True)]
        if all(len(state) == 0 for state in states):
            continue
        if any(len(state) == 0 for state in states) and type(first) is not th.optim.Adam:
            raise ValueError(f"BatchedIRRL: some learners' {type(first).__name__} optimizers have stepped and others not")
        template = next(state for state in states if len(state) > 0)
        entry: dict[str, Any] = {}
        for key, value in template.items():
            if key == "step":
                counts = [float(state["step"]) if state else 0.0 for state in states]
                entry[key] = th.full_like(value, counts[0])
            else:  # Adam's moments start at zero
                tensors = [state[key] if state else th.zeros_like(p.detach()) for state, p in zip(states, own, strict=True)]
                entry[key] = stack(i, tensors)
        stacked.state[param] = entry
    shared = all(count == counts[0] for count in counts)
    return FastAdamStep(stacked, None if shared else counts)


class StackedLearnersMixin:
    """
    The stacks of :class:`~sb3_irrl.algorithms.irrl.BatchedIRRL` (its base): built from the learners in
    :attr:`_members`, written back into them by :meth:`sync`.
    """

    learners: list[IRRL]
    #: the learners stacked now (indices into :attr:`learners`): those still learning
    _members: list[int]

    def _build(self) -> None:
        """Stack the parameters, optimizer states and temperatures of the learners in :attr:`_members`."""
        learners = [self.learners[i] for i in self._members]
        first = learners[0]
        actor_template, critic_template = copy.deepcopy(first.actor), copy.deepcopy(first.critic)
        for template in (actor_template, critic_template):
            template.train(False)  # SB3's rollouts put the policy in evaluation mode, as IRRL learns
            for module in template.modules():
                if hasattr(module, "skip_unpadded_mask"):
                    module.skip_unpadded_mask = False  # type: ignore[assignment]  # no data-dependent check under vmap
        self._actor = StackedModule([m.actor for m in learners], actor_template, _normalizer_buffer_names(actor_template))
        self._critic = StackedModule([m.critic for m in learners], critic_template, _normalizer_buffer_names(critic_template))
        # one shared input normalizer per learner: the actor's and the critic's stacked statistics are the same tensors
        if self._critic.buffer_names == self._actor.buffer_names:
            self._critic.buffers = self._actor.buffers
        self._normalizer_keys = [name.rpartition(".")[2] for name in self._actor.buffer_names]
        #: the stacked float32 mean and 1/std that the forward passes read, per normalized key
        self._affine_buffers = dict(zip(self._normalizer_keys, self._actor.buffers, strict=True))
        average = first.policy.actor_average
        self._average: list[th.Tensor] = []
        if average is not None:  # in the actor's stacked layout (the averaging is element-wise over the two)
            self._average = [
                self._actor.stack(i, [p.detach() for p in params])
                for i, params in enumerate(zip(*(m._average_params for m in learners), strict=True))
            ]
        self._residual_mean: th.Tensor | None = None
        if first.residual_penalty_mean_rate > 0.0:
            dtype = self._actor.params[0].dtype
            shape = (1, first.action_space.shape[0])  # type: ignore[index]
            self._residual_mean = th.stack(
                [th.zeros(shape, dtype=dtype) if m.residual_mean is None else m.residual_mean.to(dtype) for m in learners]
            )
        self._actor_trace: list[th.Tensor] | None = None
        if first.likelihood_ratio_coef > 0.0:  # in the actor's stacked layout, zeros for a learner not started
            self._actor_trace = [
                self._actor.stack(i, [p.detach() * 0 if m.actor_trace is None else m.actor_trace[i] for m in learners])
                for i, p in enumerate(first._actor_params)
            ]
        self._advantage_mean: th.Tensor | None = None
        if first.advantage_centering > 0.0:
            self._advantage_mean = th.cat(
                [th.zeros(1, dtype=th.float64) if m.advantage_mean is None else m.advantage_mean for m in learners]
            )
        self._log_ent_coef: th.Tensor | None = None
        alpha_step = None
        if first.log_ent_coef is not None:
            self._log_ent_coef = th.stack([m.log_ent_coef.detach() for m in learners]).requires_grad_(True)  # type: ignore[union-attr]
            alpha_step = _stacked_optimizer(
                [m.ent_coef_optimizer for m in learners],  # type: ignore[misc]
                [self._log_ent_coef],
                lambda i, tensors: th.stack(tensors),
            )
        else:
            self._fixed_ent_coef = th.tensor([float(m.ent_coef_tensor.item()) for m in learners], dtype=th.float64)
        actor_step = _stacked_optimizer([m.actor.optimizer for m in learners], self._actor.params, self._actor.stack)
        critic_step = _stacked_optimizer([m.critic.optimizer for m in learners], self._critic.params, self._critic.stack)
        self._state = UpdateState(
            self._actor.params,
            self._critic.params,
            self._average,
            actor_step,
            critic_step,
            alpha_step,
            self._log_ent_coef,
            self._residual_mean,
            self._actor_trace,
            self._advantage_mean,
        )
        self._pending: Acted | None = None

    @property
    def _stacked(self) -> list[IRRL]:
        """The learners in the stacks, in stack order."""
        return [self.learners[i] for i in self._members]

    @th.no_grad()
    def sync(self, positions: Sequence[int] | None = None) -> None:
        """
        Write the stacked parameters, optimizer states and temperatures back into the learners.

        :param positions: the stack positions to write (None: every learner in the stacks)
        """
        state = self._state
        members = self._stacked
        for k in range(len(members)) if positions is None else positions:
            learner = members[k]
            actor, critic = self._actor, self._critic
            for i, (stacked, param) in enumerate(zip(actor.params, learner._actor_params, strict=True)):
                param.copy_(actor.unstack(i, stacked, k))
            for i, (stacked, param) in enumerate(zip(critic.params, learner._critic_params, strict=True)):
                param.copy_(critic.unstack(i, stacked, k))
            for i, (stacked, param) in enumerate(zip(self._average, learner._average_params, strict=True)):
                param.copy_(actor.unstack(i, stacked, k))
            pairs: list[tuple[th.optim.Optimizer | None, FastAdamStep | None, Callable[[int, th.Tensor, int], th.Tensor]]] = [
                (learner.actor.optimizer, state.actor_step, actor.unstack),
                (learner.critic.optimizer, state.critic_step, critic.unstack),
                (learner.ent_coef_optimizer, state.alpha_step, lambda i, stacked, k: stacked[k]),
            ]
            for optimizer, step, unstack in pairs:
                if optimizer is None or step is None:
                    continue
                for i, (param, stacked_param) in enumerate(zip(optimizer.param_groups[0]["params"], step.params, strict=True)):
                    entry = step.optimizer.state.get(stacked_param)
                    if entry:
                        optimizer.state[param] = {
                            key: th.full_like(value, step.learner_step(k))
                            if key == "step"
                            else unstack(i, value, k).clone(memory_format=th.contiguous_format)
                            for key, value in entry.items()
                        }
            if self._log_ent_coef is not None:
                learner.log_ent_coef.copy_(self._log_ent_coef[k])  # type: ignore[union-attr]
            if self._residual_mean is not None:
                learner.residual_mean = self._residual_mean[k].clone()
            if self._advantage_mean is not None:
                learner.advantage_mean = self._advantage_mean[k : k + 1].clone()
            if self._actor_trace is not None:
                learner.actor_trace = [
                    actor.unstack(i, z, k).clone(memory_format=th.contiguous_format) for i, z in enumerate(self._actor_trace)
                ]

    def sync_learner(self, k: int) -> None:
        """
        Write learner ``k``'s stacked state back into it (e.g. before a callback evaluates it during :meth:`learn`).

        :param k: the learner's index (a learner not in the stacks any more is synchronised already)
        """
        if k in self._members:
            self.sync([self._members.index(k)])

    def to_irrl(self, k: int) -> IRRL:
        """
        :param k: the learner's index
        :return: learner ``k``, synchronised: an ordinary IRRL model (it keeps its noise generator)
        """
        self.sync()
        return self.learners[k]

    def save(self, k: int, path: str) -> None:
        """
        Save learner ``k`` as a standard IRRL ``.zip`` (:meth:`IRRL.load` reads it and continues learning).

        :param k: the learner's index
        :param path: the file
        """
        self.to_irrl(k).save(path)

    def _refresh_normalizers(self) -> None:
        """Copy every learner's input statistics (updated in place on acting) into the stacked buffers."""
        if not self._normalizer_keys:
            return
        normalizers = [learner.policy.obs_normalizer for learner in self._stacked]
        for name, stacked in zip(self._normalizer_keys, self._actor.buffers, strict=True):
            th.stack([normalizer._buffers[name] for normalizer in normalizers], out=stacked)  # type: ignore[union-attr,misc]


def _update_statistics(normalizers: Sequence[InputNormalizer], obs: PyTorchObs, affine: dict[str, th.Tensor]) -> None:
    """
    :meth:`InputNormalizer.update` of every learner with its own observation (a batch of one), the Welford merge
    (Chan, Golub and LeVeque) computed for all learners at once; writes each learner's statistics and affine
    buffers, and the stacked affine buffers ``affine`` (``affine_mean_<key>`` / ``affine_inv_std_<key>``).

    :param normalizers: the learners' input normalizers (same keys and shapes)
    :param obs: the stacked observations, ``(K, 1, ...)`` per key
    """
    first = normalizers[0]
    values_of = obs if isinstance(obs, dict) else {"obs": obs}
    n_learners = len(normalizers)
    for key in first.keys or ["obs"]:
        stats = [normalizer.stats[key] for normalizer in normalizers]
        count = np.array([float(s.count) for s in stats])  # type: ignore[arg-type]
        mean = np.stack([s.mean.numpy() for s in stats])  # type: ignore[operator]
        m2 = np.stack([s.m2.numpy() for s in stats])  # type: ignore[operator]
        values = values_of[key].detach().numpy().astype(np.float64, copy=False)  # type: ignore[index]
        rows = values.reshape(n_learners, -1, *mean.shape[1:])
        if key in first.row_keys:  # the valid pedestrian rows only
            valid = values_of[first.mask_key].detach().numpy().reshape(n_learners, -1) > 0.5  # type: ignore[index]
            weight = valid.reshape(*valid.shape, *([1] * (rows.ndim - 2)))
            n = valid.sum(1).astype(np.float64)
            batch_mean = (rows * weight).sum(1) / np.maximum(n, 1.0).reshape(-1, *([1] * (rows.ndim - 2)))
            squares = (np.square(rows - batch_mean[:, None]) * weight).sum(1)
        else:
            n = np.full(n_learners, float(rows.shape[1]))
            batch_mean = rows.mean(1)
            squares = np.square(rows - batch_mean[:, None]).sum(1)
        total = count + n
        # the products and quotients in WelfordStatistics.update_batch's order (the same rounding)
        share = np.divide(n, total, out=np.zeros_like(n), where=total > 0)  # no rows, no change
        cross = np.divide(count * n, total, out=np.zeros_like(n), where=total > 0)
        shape = (-1, *([1] * (mean.ndim - 1)))
        delta = batch_mean - mean
        m2 = m2 + np.where(n.reshape(shape) > 0, squares + np.square(delta) * cross.reshape(shape), 0.0)
        mean = mean + delta * share.reshape(shape)
        var = np.where(total.reshape(shape) >= 2, m2 / np.maximum(total - 1.0, 1.0).reshape(shape), 1.0)
        inv_std = 1.0 / np.sqrt(np.maximum(var, first.min_variance))
        for k, (normalizer, stat) in enumerate(zip(normalizers, stats, strict=True)):
            stat.count.numpy()[...] = total[k]  # type: ignore[operator]
            stat.mean.numpy()[...] = mean[k]  # type: ignore[operator]
            stat.m2.numpy()[...] = m2[k]  # type: ignore[operator]
            assert normalizer._views is not None
            mean32, inv_std32 = normalizer._views[key]
            mean32[...] = mean[k]
            inv_std32[...] = inv_std[k]
        affine[f"affine_mean_{key}"].numpy()[...] = mean
        affine[f"affine_inv_std_{key}"].numpy()[...] = inv_std


def _select(obs: PyTorchObs, k: int) -> PyTorchObs:
    """Learner ``k``'s slice of a stacked observation."""
    if isinstance(obs, dict):
        return {key: value[k] for key, value in obs.items()}
    return obs[k]
