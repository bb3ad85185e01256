"""What an IRRL learner keeps from one step to the next, and which of it a saved model holds."""

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.type_aliases import Schedule

from sb3_irrl.algorithms.irrl.actor_critic import QCritic, SquashedGaussianActor
from sb3_irrl.algorithms.irrl.fast_adam import FastAdamStep
from sb3_irrl.algorithms.irrl.functional import Acted
from sb3_irrl.algorithms.irrl.policies import IRRLPolicy
from sb3_irrl.common.td_scaling import ScaleTDError

__all__ = ["IRRLStateMixin", "older_file_defaults"]

#: Options added after the first saved models: a file saved before an option existed lacks it.
_LATER_OPTIONS = (
    "noise_correlation",
    "actor_averaging",
    "residual_penalty",
    "residual_penalty_mean_rate",
    "likelihood_ratio_coef",
    "likelihood_ratio_lambda",
    "advantage_centering",
    "speed_excess_penalty",
)


def older_file_defaults() -> dict[str, Any]:
    """
    :return: the values that ``load()`` gives the options a file saved before they existed lacks: off, as that
        file was trained (SB3's ``load()`` builds the model with ``_init_setup_model=False``, then restores the
        saved attributes); a fresh dict
    """
    # the critic's action gradient was always the actor's whole gradient before its weight became an option
    return {**dict.fromkeys(_LATER_OPTIONS, 0.0), "action_gradient_coef": 1.0, "policy_kwargs": {}}


class IRRLStateMixin(OffPolicyAlgorithm):
    """
    The state of an IRRL learner between two steps (base of :class:`~sb3_irrl.algorithms.irrl.IRRL`).

    * Saved with the model's data (pickled): the TD-error scale's statistics (``td_scaler``), the return of the
      current episode (``episode_return``), the AR(1) exploration noise of the current episode
      (``exploration_noise``), the running mean the residual penalty pulls toward (``residual_mean``) and the
      trace of the likelihood-ratio actor term (``actor_trace``, ``trace_restart``) with the running mean of its
      advantages (``advantage_mean``).
      ``load()`` restores them and then re-runs ``_setup_model()``, so they are set in ``__init__``
      (:meth:`_init_learner_state`), not there.
    * Saved as state dicts and torch variables (:meth:`_get_torch_save_params`): the policy (with the averaged
      actor and the input statistics), the actor's and the critic's optimizers, and the learned temperature with
      its optimizer or the fixed temperature.
    * Never saved (:meth:`_excluded_save_params`): the parameter lists, the fused Adam steppers, the actor graph
      kept from acting to the update and the observation already checked for NaN/inf, which ``_setup_model()``
      rebuilds (:meth:`_build_step_caches`), and the noise generator (None after a load: torch's global one).
    """

    policy: IRRLPolicy
    actor: SquashedGaussianActor
    critic: QCritic
    # the options the step reads (checked and set by IRRL.__init__)
    target_entropy: str | float
    critic_burn_in: int
    residual_penalty: float
    residual_penalty_mean_rate: float
    noise_correlation: float
    actor_averaging: float
    likelihood_ratio_coef: float
    likelihood_ratio_lambda: float
    action_gradient_coef: float
    advantage_centering: float
    speed_excess_penalty: float
    actor_lr_schedule: Schedule
    ent_coef_lr_schedule: Schedule
    # the temperature: learned (log_ent_coef and its optimizer) or fixed (ent_coef_tensor)
    log_ent_coef: th.Tensor | None
    ent_coef_optimizer: th.optim.Optimizer | None
    ent_coef_tensor: th.Tensor
    # saved with the model's data
    td_scaler: ScaleTDError
    episode_return: float
    exploration_noise: th.Tensor | None
    residual_mean: th.Tensor | None
    actor_trace: list[th.Tensor] | None
    trace_restart: bool
    advantage_mean: th.Tensor | None
    # rebuilt, never saved
    noise_generator: th.Generator | None
    _actor_params: list[th.nn.Parameter]
    _critic_params: list[th.nn.Parameter]
    _average_params: list[th.nn.Parameter]
    _obs_float_dtype: np.dtype
    _pending: Acted | None
    _discrete_obs_keys: tuple[str, ...]
    _steppers: tuple[FastAdamStep, FastAdamStep, FastAdamStep | None] | None
    _checked_obs: Any
    _learn_callback: BaseCallback | None
    _interrupt_requested: bool

    def _init_learner_state(self, td_min_variance: float) -> None:
        """Start the state that is saved with the model's data, and the temperature (set by ``_setup_model()``)."""
        self.td_scaler = ScaleTDError(td_min_variance)
        self.episode_return = 0.0
        self.exploration_noise = None
        self.residual_mean = None  # None: not started (zeros of the action's shape at the first update)
        self.actor_trace = None  # None: not started (zeros of the actor's parameters at the first update)
        self.trace_restart = True  # the next update is an episode's first (the trace restarts)
        self.advantage_mean = None  # None: not started (0 at the first update)
        #: the generator of the exploration noise (not saved); None: torch's global generator (seeded by ``seed``)
        self.noise_generator = None
        self.log_ent_coef = None
        self.ent_coef_optimizer = None

    def _build_step_caches(self) -> None:
        """Rebuild what a step keeps that is not saved (after the policy and the temperature exist)."""
        self._actor_params = list(self.actor.parameters())
        self._critic_params = list(self.critic.parameters())
        average = self.policy.actor_average
        self._average_params = [] if average is None else list(average.parameters())
        # floating observations are fed in the parameters' dtype (float64 learners read float32 spaces)
        self._obs_float_dtype = th.empty((), dtype=self._actor_params[0].dtype).numpy().dtype
        self._pending = None
        space = self.observation_space
        if isinstance(space, spaces.Dict):
            self._discrete_obs_keys = tuple(key for key, sub in space.spaces.items() if isinstance(sub, spaces.Discrete))
        else:
            self._discrete_obs_keys = ("",) if isinstance(space, spaces.Discrete) else ()
        self._steppers = None
        self._checked_obs = None
        self._interrupt_requested = False

    def _start_episode(self) -> None:
        """A new episode starts: its return from 0, its exploration noise and the actor's score trace afresh."""
        self.episode_return = 0.0
        self.exploration_noise = None
        self.trace_restart = True

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "actor",
            "critic",
            "_actor_params",
            "_critic_params",
            "_average_params",
            "_pending",
            "_steppers",
            "noise_generator",
            "_learn_callback",
            "_discrete_obs_keys",
            "_checked_obs",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "actor.optimizer", "critic.optimizer"]
        if self.ent_coef_optimizer is not None:
            state_dicts.append("ent_coef_optimizer")
            return state_dicts, ["log_ent_coef"]
        return state_dicts, ["ent_coef_tensor"]
