"""The update equations of IRRL, written once for one learner and for ``K`` learners stacked on a leading axis.

:meth:`sb3_irrl.IRRL.train` and :class:`~sb3_irrl.algorithms.irrl.batched.BatchedIRRL` run the same functions of
this module; only the forward passes they hand in differ (the learner's own modules, or the same modules called
with ``K`` stacked parameter sets under :func:`torch.func.vmap`, see
:class:`~sb3_irrl.algorithms.irrl.batched_state.StackedModule`). The per-learner
numbers (reward, discount, TD scale, temperature, the losses) are *learner values*: a Python float for one
learner, whose parameters have no learner axis, or a ``(K,)`` float64 tensor for ``K`` learners whose parameters,
gradients and optimizer states carry a leading learner axis. The arithmetic on them is the same code, and
float64 tensors follow IEEE double arithmetic exactly as Python floats do, so a batched learner reproduces a
separate one up to the rounding of the batched matrix products.

Autograd needs no ``vmap``: the ``K`` learners are independent, so the gradient of the *sum* of their losses
with respect to the stacked parameters is, slice by slice, each learner's own gradient; and Adam, the weight
averaging and the temperature step are element-wise, so one optimizer step on the stacked tensors is ``K``
separate steps (all learners share the step count and the learning rates, as lockstep learners do).

References: AVG (Vasan et al. 2024, https://arxiv.org/abs/2411.15370) for the incremental actor-critic update;
the IRRL paper's Algorithms 1-3 for the TD-error scaling; ``torch.func`` (``stack_module_state``, ``vmap``,
https://pytorch.org/docs/stable/func.html) for the stacked forward passes.
"""

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple, TypeAlias

import torch as th
from stable_baselines3.common.type_aliases import PyTorchObs

from sb3_irrl.algorithms.irrl.fast_adam import FastAdamStep
from sb3_irrl.common.td_scaling import ScaleTDError

__all__ = [
    "Acted",
    "LearnerValue",
    "ScoreInputs",
    "UpdateLosses",
    "UpdateState",
    "ar1_noise",
    "irrl_update",
    "td_scale_step",
]

#: a per-learner number: a Python float (one learner, no learner axis) or a ``(K,)`` float64 tensor (K learners)
LearnerValue: TypeAlias = float | th.Tensor
#: ``sample(obs, noise) -> (action in [-1, 1], log_prob)``; ``noise=None`` draws it (one learner only)
SampleFn: TypeAlias = Callable[[PyTorchObs, th.Tensor | None], tuple[th.Tensor, th.Tensor]]
#: ``q_rows(obs_1, actions_1, obs_2, actions_2, ...) -> (K, n)``: the critic on ``n`` (observation, action) rows
#: in one forward pass
QRowsFn: TypeAlias = Callable[..., th.Tensor]


class UpdateState(NamedTuple):
    """What one update changes: parameter lists (the optimizers' order), their steppers and the temperature."""

    actor_params: Sequence[th.Tensor]
    critic_params: Sequence[th.Tensor]
    #: the averaged actor's parameters (empty without averaging), same order as ``actor_params``
    average_params: Sequence[th.Tensor]
    actor_step: FastAdamStep
    critic_step: FastAdamStep
    #: None with a fixed temperature
    alpha_step: FastAdamStep | None
    #: ``log alpha`` (``(1,)``, or ``(K, 1)`` stacked), None with a fixed temperature
    log_ent_coef: th.Tensor | None
    #: the running mean of the executed sample that the residual penalty pulls toward, shaped as the actions
    #: (None: the penalty pulls toward 0)
    residual_mean: th.Tensor | None = None
    #: the eligibility trace of the actor's score (same order and layout as ``actor_params``), None without the
    #: likelihood-ratio term
    actor_trace: Sequence[th.Tensor] | None = None
    #: the running mean of the likelihood-ratio term's advantages (``(1,)``, or ``(K,)`` stacked, float64), None:
    #: the advantages are not centered
    advantage_mean: th.Tensor | None = None


class Acted(NamedTuple):
    """A step's action, kept with the actor's graph from acting to the update."""

    #: the observation acted on
    obs: PyTorchObs
    #: the executed ``[-1, 1]`` sample, attached to the actor's graph
    actions: th.Tensor
    #: its log-probability, attached to the actor's graph
    log_prob: th.Tensor
    #: the score surrogate and the deterministic action (:meth:`SquashedGaussianActor.sample_with_score`), None
    #: without the likelihood-ratio term
    score: tuple[th.Tensor, th.Tensor] | None = None


class ScoreInputs(NamedTuple):
    """What the likelihood-ratio actor term reads besides the transition (:meth:`SquashedGaussianActor.sample_with_score`)."""

    #: ``sum_i (eps_i / sigma_i) mu_i`` with ``eps / sigma`` detached, attached to the actor's graph: its gradient is
    #: ``d log pi(a|s) / d theta`` at the executed action through the mean (the standard deviation held)
    score: th.Tensor
    #: ``tanh(mu(s))``, the deterministic action (detached), where the critic gives the state's value ``V(s)``
    mean_actions: th.Tensor
    #: the coefficient ``c`` of the term
    coef: float
    #: ``gamma lambda`` of the trace at this update per learner, 0 at an episode's first update
    trace_decay: "LearnerValue"
    #: the actor's :meth:`~SquashedGaussianActor.sample_with_score` (the bootstrap sample and ``tanh(mu(s'))``)
    sample_with_score: Callable[..., tuple[th.Tensor, ...]]


class UpdateLosses(NamedTuple):
    """The losses of one update, per learner (floats for one learner, ``(K,)`` float64 tensors for K)."""

    actor_loss: LearnerValue
    critic_loss: LearnerValue
    ent_coef_loss: LearnerValue


def _per_learner(value: LearnerValue, like: th.Tensor) -> float | th.Tensor:
    """``value`` ready to multiply ``like``: a float as is, a ``(K,)`` tensor cast and shaped ``(K, 1, ...)``."""
    if isinstance(value, th.Tensor):
        return value.to(like.dtype).view(-1, *([1] * (like.dim() - 1)))
    return value


def _learner_values(tensor: th.Tensor, stacked: bool) -> LearnerValue:
    """The per-learner sums of a detached tensor: a float, or a ``(K,)`` float64 tensor over the leading axis."""
    tensor = tensor.detach()
    if stacked:
        return tensor.reshape(tensor.shape[0], -1).sum(1).to(th.float64)
    return float(tensor.item() if tensor.numel() == 1 else tensor.sum().item())


def _rate_values(rate: LearnerValue) -> float | list[float]:
    """A learning rate for :meth:`FastAdamStep.set_learning_rates`: a float, or one float per learner."""
    return rate.tolist() if isinstance(rate, th.Tensor) else rate


def ar1_noise(previous: th.Tensor | None, fresh: th.Tensor, rho: float) -> th.Tensor:
    """
    Temporally correlated standard normal noise, ``eps_t = rho eps_{t-1} + sqrt(1 - rho^2) xi_t`` (``eps_0 = xi_0``):
    each ``eps_t`` is standard normal, deviations last about ``1 / (1 - rho)`` steps (Ornstein-Uhlenbeck noise of
    DDPG, Lillicrap et al. 2016; colored-noise exploration, Eberhard et al. 2023).

    :param previous: ``eps_{t-1}``, or None at an episode start
    :param fresh: ``xi_t``, standard normal
    :param rho: the correlation in ``[0, 1)``; 0 returns ``fresh``
    :return: ``eps_t``
    """
    if previous is None or rho == 0.0:
        return fresh
    return rho * previous + math.sqrt(1.0 - rho * rho) * fresh


def td_scale_step(
    scaler: ScaleTDError, reward: float, gamma: float, terminated: bool, episode_return: float
) -> tuple[float, float]:
    """
    Feed one transition to the TD-error scale (the paper's Algorithm 2): ``ScaleTDError(r, 0, G)`` at a termination,
    ``ScaleTDError(r, gamma, None)`` otherwise, ``G`` the undiscounted return since the episode started.

    :param scaler: the learner's statistics (updated in place)
    :param reward: ``r_t``
    :param gamma: the discount factor
    :param terminated: whether the episode terminated at this step (a time-limit truncation is not a termination)
    :param episode_return: ``G`` before this step
    :return: ``sigma_delta`` and ``G`` including this step
    """
    episode_return += reward
    if terminated:
        return scaler.update(reward, 0.0, episode_return), episode_return
    return scaler.update(reward, gamma, None), episode_return


def irrl_update(
    state: UpdateState,
    sample: SampleFn,
    q_rows: QRowsFn,
    obs: PyTorchObs,
    actions: th.Tensor,
    log_prob: th.Tensor,
    next_obs: PyTorchObs,
    next_noise: th.Tensor | None,
    reward: LearnerValue,
    discount: LearnerValue,
    sigma: LearnerValue,
    ent_coef: LearnerValue,
    learning_rates: tuple[LearnerValue, LearnerValue, LearnerValue],
    target_entropy: float,
    residual_penalty: float,
    actor_averaging: float,
    burn_in: bool,
    residual_mean_rate: float = 0.0,
    score_inputs: ScoreInputs | None = None,
    action_gradient_coef: float = 1.0,
    advantage_centering: float = 0.0,
    speed_excess: th.Tensor | None = None,
    speed_excess_penalty: float = 0.0,
) -> UpdateLosses:
    """
    One IRRL update (actor, critic, temperature) on the latest transition of every learner (see :class:`~sb3_irrl.IRRL`
    for the equations and their sources). All losses are built from the pre-update parameters, then the actor,
    the critic and the temperature are stepped (AVG's order).

    :param state: the parameters, their steppers and the temperature
    :param sample: the actor's reparameterised sampler (used without gradient for the bootstrap action)
    :param q_rows: the critic on the rows ``(s, a), (s', a')`` (and ``(s, tanh mu(s)), (s', tanh mu(s'))`` with the
        likelihood-ratio term)
    :param obs: the observation acted on (the input of ``actions``)
    :param actions: the executed ``[-1, 1]`` sample, still attached to the actor's graph
    :param log_prob: its log-probability, attached to the actor's graph
    :param next_obs: the next observation
    :param next_noise: the standard normal noise of the bootstrap sample (None: ``sample`` draws it)
    :param reward: ``r_t``
    :param discount: ``gamma``, or 0 after a termination
    :param sigma: the TD-error scale ``sigma_delta``
    :param ent_coef: the temperature ``alpha`` before the update
    :param learning_rates: actor, critic and temperature learning rates of this step (per learner: each learner
        follows its own schedule)
    :param target_entropy: ``H_target``
    :param residual_penalty: ``lambda`` of the penalty ``lambda ||a - m||^2`` on the executed action (``m``:
        ``state.residual_mean``, or 0)
    :param actor_averaging: rate of the averaged actor (unused when ``state.average_params`` is empty)
    :param burn_in: train the critic only (actor and temperature frozen)
    :param residual_mean_rate: rate of ``state.residual_mean``, moved toward the executed sample after the actor step
    :param score_inputs: the inputs of the likelihood-ratio actor term (None: without it; ``state.actor_trace``
        must then be set)
    :param action_gradient_coef: the weight ``k`` of the critic's reparameterised action gradient in the actor's
        loss ``alpha log pi - k Q(s, a)`` (1: the paper's)
    :param advantage_centering: rate of ``state.advantage_mean``: the likelihood-ratio term uses ``A - m`` with
        ``m`` the mean of the earlier advantages, then ``m <- m + rate (A - m)``
    :param speed_excess: the part of ``base + residual`` beyond the speed limit for the executed sample, attached
        to the actor's graph (``QCritic.speed_excess``), or None
    :param speed_excess_penalty: ``kappa`` of the penalty ``kappa ||excess||^2`` added to the actor's loss
    :return: the losses, per learner
    """
    stacked = isinstance(reward, th.Tensor)
    actor_step, critic_step, alpha_step = state.actor_step, state.critic_step, state.alpha_step
    actor_step.set_learning_rates(_rate_values(learning_rates[0]))
    critic_step.set_learning_rates(_rate_values(learning_rates[1]))

    with th.inference_mode():
        if score_inputs is None:
            next_actions, next_log_prob = sample(next_obs, next_noise)
        else:
            next_actions, next_log_prob, _, next_mean_actions = score_inputs.sample_with_score(next_obs, next_noise)
    # One critic forward on [s; s']: column 0 carries the gradients, column 1 is the bootstrap (no gradient).
    if score_inputs is None:
        q_values = q_rows(obs, actions, next_obs, next_actions)
    else:  # the values of s and s' at the deterministic actions in the same forward pass, rows 3 and 4
        q_values = q_rows(obs, actions, next_obs, next_actions, obs, score_inputs.mean_actions, next_obs, next_mean_actions)
    q_detached = q_values.detach()
    if stacked:
        q_float: LearnerValue = q_detached[:, 0].to(th.float64)
        q_next: LearnerValue = q_detached[:, 1].to(th.float64)
    else:
        q_float, q_next = q_detached.view(-1).tolist()[:2]
    log_prob_float = _learner_values(log_prob, stacked)
    next_log_prob_float = _learner_values(next_log_prob, stacked)
    target = reward + discount * (q_next - ent_coef * next_log_prob_float)
    delta = target - q_float
    critic_loss = (delta / sigma) ** 2
    actor_loss = ent_coef * log_prob_float - action_gradient_coef * q_float

    # One backward pass through the critic gives dQ/dphi and dQ/da. The critic loss (delta / sigma)^2 has
    # dL/dphi = -2 delta / sigma^2 * dQ/dphi (target without gradient); the actor loss alpha log pi - Q(s, a)
    # has dL/dtheta = alpha dlog pi/dtheta - dQ/da da/dtheta, one backward pass through the actor of the
    # surrogate alpha log pi - <a, dQ/da>. The learners are independent: the gradients of the sums over the
    # learners are each learner's own gradients.
    critic_params = state.critic_params
    n_critic = len(critic_params)
    grads_q = th.autograd.grad(q_values[:, 0].sum(), [*critic_params, actions], allow_unused=True)
    dq_da = grads_q[n_critic]
    assert dq_da is not None
    critic_grads = list(grads_q[:n_critic])
    if any(g is None for g in critic_grads):
        critic_grads = [th.zeros_like(p) if g is None else g for p, g in zip(critic_params, critic_grads, strict=True)]
    critic_scale = -2.0 * delta / (sigma * sigma)
    if isinstance(critic_scale, th.Tensor):
        th._foreach_mul_(critic_grads, [_per_learner(critic_scale, g) for g in critic_grads])  # type: ignore[misc, arg-type]
    else:
        th._foreach_mul_(critic_grads, critic_scale)  # type: ignore[arg-type]
    if action_gradient_coef != 1.0:
        dq_da = action_gradient_coef * dq_da
    surrogate = (_per_learner(ent_coef, log_prob) * log_prob).sum() - (actions * dq_da).sum()
    residual_mean = state.residual_mean
    if residual_penalty > 0.0:
        offset = actions if residual_mean is None else actions - residual_mean
        squared = offset * offset
        squared_sum = squared.sum()
        surrogate = surrogate + residual_penalty * squared_sum
        squared_value = _learner_values(squared, True) if stacked else float(squared_sum.detach().item())
        actor_loss = actor_loss + residual_penalty * squared_value
    if speed_excess is not None and speed_excess_penalty > 0.0:
        excess_squared = speed_excess * speed_excess
        surrogate = surrogate + speed_excess_penalty * excess_squared.sum()
        if stacked:
            actor_loss = actor_loss + speed_excess_penalty * _learner_values(excess_squared, True)
        else:
            actor_loss = actor_loss + speed_excess_penalty * float(excess_squared.sum().detach().item())
    actor_params = state.actor_params
    trace = state.actor_trace
    if score_inputs is not None and trace is not None:
        _accumulate_score_trace(trace, score_inputs, actor_params)
    actor_grads = th.autograd.grad(surrogate, actor_params, allow_unused=True)
    if any(g is None for g in actor_grads):
        actor_grads = tuple(th.zeros_like(p) if g is None else g for p, g in zip(actor_params, actor_grads, strict=True))
    if score_inputs is not None and trace is not None:
        if stacked:
            v_state: LearnerValue = q_detached[:, 2].to(th.float64)
            v_next: LearnerValue = q_detached[:, 3].to(th.float64)
        else:
            v_state, v_next = q_detached.view(-1).tolist()[2:]
        # the advantage of the executed action: the one-step return against the value of the deterministic action
        advantage: LearnerValue = reward + discount * v_next - v_state
        advantage_mean = state.advantage_mean
        if advantage_mean is not None:
            # centered on the running mean of the earlier ones: the trace sums the advantages over an episode, so a
            # critic whose TD errors have a nonzero mean would push toward shorter or longer episodes
            centered: LearnerValue
            if isinstance(advantage, th.Tensor):
                centered = advantage - advantage_mean
                advantage_mean.lerp_(advantage, advantage_centering)
            else:
                previous = float(advantage_mean.item())
                centered = advantage - previous
                advantage_mean.fill_(previous + advantage_centering * centered)
            advantage = centered
        scale = -score_inputs.coef * advantage
        if isinstance(scale, th.Tensor):
            extra = [_per_learner(scale, z) * z for z in trace]
        else:
            extra = [scale * z for z in trace]
        actor_grads = tuple(th._foreach_add(list(actor_grads), extra))  # type: ignore[arg-type]

    if not burn_in:
        actor_step.step(actor_grads)  # type: ignore[arg-type]
        # without gradient: an in-place lerp toward parameters that require it would chain one autograd node per step
        with th.no_grad():
            if state.average_params:
                th._foreach_lerp_(state.average_params, actor_params, actor_averaging)  # type: ignore[call-overload]
            if residual_mean is not None:
                residual_mean.lerp_(actions.detach(), residual_mean_rate)
    critic_step.step(critic_grads)  # type: ignore[arg-type]
    ent_coef_loss: LearnerValue = th.zeros_like(reward) if isinstance(reward, th.Tensor) else 0.0
    log_ent_coef = state.log_ent_coef
    if alpha_step is not None and log_ent_coef is not None and not burn_in:
        alpha_step.set_learning_rates(_rate_values(learning_rates[2]))
        # alpha * (-log pi - H_target), bracket detached: d/d(log alpha) = alpha * (-log pi - H_target)
        entropy_gap = -(log_prob_float + target_entropy)
        ent_coef_loss = ent_coef * entropy_gap
        alpha_step.step([log_ent_coef.detach().exp() * _per_learner(entropy_gap, log_ent_coef)])
    return UpdateLosses(actor_loss, critic_loss, ent_coef_loss)


def _accumulate_score_trace(trace: Sequence[th.Tensor], inputs: ScoreInputs, actor_params: Sequence[th.Tensor]) -> None:
    """``z <- gamma lambda z + d log pi(a|s) / d theta`` (in place; the actor's graph is kept for its update)."""
    grads = th.autograd.grad(inputs.score.sum(), actor_params, retain_graph=True, allow_unused=True)
    decay, traces = inputs.trace_decay, list(trace)
    if isinstance(decay, th.Tensor):
        th._foreach_mul_(traces, [_per_learner(decay, z) for z in traces])  # type: ignore[misc]
    else:
        th._foreach_mul_(traces, decay)
    for z, grad in zip(trace, grads, strict=True):
        if grad is not None:
            z.add_(grad)
