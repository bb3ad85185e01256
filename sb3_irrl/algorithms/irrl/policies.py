"""Policies for :class:`sb3_irrl.IRRL`: a squashed-Gaussian residual actor and one Q critic.

* ``MlpPolicy`` (Box observations) and ``MultiInputPolicy`` (Dict observations): no base action, the residual
  *is* the action (IRRL without the residual framework, the paper's ablation).
* ``GNNPolicy``: the crowd is encoded by :class:`sb3_irrl.policies.GATv2Extractor` (``include_base_action=False``);
  the actor reads ``crowd feature ++ obs["base_action"]``, the critic ``crowd feature ++ u`` with the executed action
  ``u = clip_norm(base + residual, v_pref)``. Needs the observation of
  :class:`sb3_irrl.wrappers.ResidualActionWrapper`.
"""

import copy
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    get_actor_critic_arch,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_irrl.algorithms.irrl.actor_critic import QCritic, SquashedGaussianActor
from sb3_irrl.common.normalization import InputNormalizer

__all__ = ["GNNPolicy", "IRRLPolicy", "MlpPolicy", "MultiInputPolicy"]

#: Adam settings of AVG (Vasan et al. 2024): no momentum (beta1 = 0), which suits one-sample updates.
DEFAULT_OPTIMIZER_KWARGS: dict[str, Any] = {"betas": (0.0, 0.999)}


def _fused_supported(device: th.device) -> bool:
    return device.type in ("cpu", "cuda", "mps", "xpu")


class IRRLPolicy(BasePolicy):
    """
    Actor and critic of IRRL, each with its own features extractor (no target network, one critic).

    :param observation_space: observation space
    :param action_space: action space (Box)
    :param lr_schedule: learning-rate schedule (IRRL sets the actor and critic rates itself every step)
    :param net_arch: hidden widths, a list for both networks or ``dict(pi=[...], qf=[...])`` (default 256-256)
    :param activation_fn: activation function (default LeakyReLU with slope 0.01, as AVG)
    :param log_std_init: initial bias of the actor's log-std head
    :param log_std_min: lower clamp of the log-std
    :param log_std_max: upper clamp of the log-std
    :param penultimate_normalization: normalise the last hidden features of both networks (Bjorck et al. 2022)
    :param base_action_key: observation key of the base action for the residual framework (actor input
        ``features ++ base``, critic input ``features ++ clip_norm(base + residual, v_pref)``), or ``None``
    :param features_extractor_class: features extractor class (one instance for the actor, one for the critic)
    :param features_extractor_kwargs: its keyword arguments
    :param normalize_images: SB3 image normalization flag
    :param optimizer_class: optimizer class (Adam)
    :param optimizer_kwargs: optimizer keyword arguments, merged over the default ``betas=(0, 0.999)`` and
        ``fused=True`` (when the optimizer is Adam and the device supports it)
    :param critic_lookahead: seconds of the critic's one-step lookahead (``QCritic(lookahead_dt=...)``: the
        crowd is encoded as it would be after executing the action; not in the paper), or None
    :param log_std_bound: ``"clamp"`` (hard) or ``"tanh"`` (soft) bound of the actor's log-std
        (:class:`~sb3_irrl.algorithms.irrl.actor_critic.SquashedGaussianActor`)
    :param normalize_inputs: online normalization of the encoders' inputs
        (:class:`~sb3_irrl.common.normalization.InputNormalizer`, one instance shared by actor and critic, updated
        by IRRL with each observation it acts on while learning): the whole Box observation, or every Dict key but
        ``mask`` and ``base_action_key`` (the ``humans`` rows of the crowd observation over valid rows only)
    :param clip_critic_action: the critic reads ``clip_norm(base + residual, v_pref)`` (True) or the unclipped sum
        (False); residual framework only
    :param critic_residual_input: the critic reads the residual itself, the base action only among its state
        features (``QCritic(residual_input=True)``); residual framework only
    :param averaged_actor: keep an exponential moving average of the actor's weights (``actor_average``), used
        by deterministic predictions; IRRL sets it from its ``actor_averaging`` rate
    :param residual_frame: the frame of the residual that the critic adds to the base action (``QCritic``):
        ``"world"`` or ``"base"``; IRRL sets it from the environment's
        :class:`~sb3_irrl.wrappers.ResidualActionWrapper`; residual framework only
    :param actor_optimizer_kwargs: optimizer keyword arguments of the actor only, merged over ``optimizer_kwargs``
        (e.g. ``dict(betas=(0.999, 0.999))``: a momentum that averages the actor's noisy one-sample gradients over
        many updates, so that Adam's step follows their mean rather than each sample)
    """

    actor: SquashedGaussianActor
    critic: QCritic

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.LeakyReLU,
        log_std_init: float = 0.0,
        log_std_min: float = -20.0,
        log_std_max: float = 2.0,
        penultimate_normalization: bool = True,
        base_action_key: str | None = None,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        critic_lookahead: float | None = None,
        log_std_bound: str = "clamp",
        normalize_inputs: bool = False,
        clip_critic_action: bool = True,
        averaged_actor: bool = False,
        critic_residual_input: bool = False,
        residual_frame: str = "world",
        actor_optimizer_kwargs: dict[str, Any] | None = None,
    ):
        if not isinstance(action_space, spaces.Box):
            raise ValueError(f"IRRL needs a continuous (Box) action space, got {action_space}")
        merged_kwargs = dict(DEFAULT_OPTIMIZER_KWARGS) if optimizer_class is th.optim.Adam else {}
        merged_kwargs.update(optimizer_kwargs or {})
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            optimizer_class=optimizer_class,
            optimizer_kwargs=merged_kwargs,
            squash_output=True,
            normalize_images=normalize_images,
        )
        if net_arch is None:
            net_arch = [256, 256]
        actor_arch, critic_arch = get_actor_critic_arch(net_arch)
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.log_std_init = log_std_init
        self.log_std_min = log_std_min
        self.log_std_max = log_std_max
        self.penultimate_normalization = penultimate_normalization
        self.base_action_key = base_action_key
        self.critic_lookahead = critic_lookahead
        self.log_std_bound = log_std_bound
        self.normalize_inputs = bool(normalize_inputs)
        self.clip_critic_action = bool(clip_critic_action)
        self.critic_residual_input = bool(critic_residual_input)
        self.residual_frame = residual_frame
        self.averaged_actor = bool(averaged_actor)
        self.actor_optimizer_kwargs = dict(actor_optimizer_kwargs or {})
        self.actor_average: SquashedGaussianActor | None = None
        self.obs_normalizer: InputNormalizer | None = None
        self.actor_arch = actor_arch
        self.critic_arch = critic_arch
        self._build(lr_schedule)

    def _make_optimizer(
        self, params: list[nn.Parameter], lr: float, extra_kwargs: dict[str, Any] | None = None
    ) -> th.optim.Optimizer:
        kwargs = {**self.optimizer_kwargs, **(extra_kwargs or {})}
        if self.optimizer_class is th.optim.Adam and "fused" not in kwargs and "foreach" not in kwargs:
            kwargs["fused"] = _fused_supported(self.device)
        return self.optimizer_class(params, lr=lr, **kwargs)  # type: ignore[call-arg]

    def _build(self, lr_schedule: Schedule) -> None:
        actor_extractor = self.make_features_extractor()
        self.actor = SquashedGaussianActor(
            self.observation_space,
            self.action_space,  # type: ignore[arg-type]
            net_arch=self.actor_arch,
            features_extractor=actor_extractor,
            features_dim=actor_extractor.features_dim,
            activation_fn=self.activation_fn,
            base_action_key=self.base_action_key,
            log_std_init=self.log_std_init,
            log_std_min=self.log_std_min,
            log_std_max=self.log_std_max,
            penultimate_normalization=self.penultimate_normalization,
            normalize_images=self.normalize_images,
            log_std_bound=self.log_std_bound,
        )
        critic_extractor = self.make_features_extractor()
        self.critic = QCritic(
            self.observation_space,
            self.action_space,  # type: ignore[arg-type]
            net_arch=self.critic_arch,
            features_extractor=critic_extractor,
            features_dim=critic_extractor.features_dim,
            activation_fn=self.activation_fn,
            base_action_key=self.base_action_key,
            penultimate_normalization=self.penultimate_normalization,
            normalize_images=self.normalize_images,
            lookahead_dt=self.critic_lookahead,
            clip_action=self.clip_critic_action,
            residual_input=self.critic_residual_input,
            residual_frame=self.residual_frame,
        )
        if self.normalize_inputs:
            self.obs_normalizer = self._make_normalizer()
            self.actor.obs_normalizer = self.obs_normalizer
            self.critic.obs_normalizer = self.obs_normalizer
        if self.averaged_actor:
            # a copy that only ever moves toward the actor's weights (no gradient, no optimizer); it shares the
            # input normalizer, so deterministic predictions see the same inputs as the learning actor
            average = copy.deepcopy(self.actor)
            average.requires_grad_(False)
            average.obs_normalizer = self.obs_normalizer
            self.actor_average = average
        self.actor.optimizer = self._make_optimizer(list(self.actor.parameters()), lr_schedule(1), self.actor_optimizer_kwargs)
        self.critic.optimizer = self._make_optimizer(list(self.critic.parameters()), lr_schedule(1))

    def _make_normalizer(self) -> InputNormalizer:
        space = self.observation_space
        if isinstance(space, spaces.Dict):
            keys = [
                key
                for key, sub in space.spaces.items()
                if isinstance(sub, spaces.Box) and key not in ("mask", self.base_action_key)
            ]
            return InputNormalizer(space, keys=keys)
        return InputNormalizer(space)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            {
                "log_std_bound": self.log_std_bound,
                "normalize_inputs": self.normalize_inputs,
                "clip_critic_action": self.clip_critic_action,
                "critic_residual_input": self.critic_residual_input,
                "residual_frame": self.residual_frame,
                "averaged_actor": self.averaged_actor,
                "actor_optimizer_kwargs": self.actor_optimizer_kwargs,
                "net_arch": self.net_arch,
                "activation_fn": self.activation_fn,
                "log_std_init": self.log_std_init,
                "log_std_min": self.log_std_min,
                "log_std_max": self.log_std_max,
                "penultimate_normalization": self.penultimate_normalization,
                "base_action_key": self.base_action_key,
                "critic_lookahead": self.critic_lookahead,
                "lr_schedule": self._dummy_schedule,
                "optimizer_class": self.optimizer_class,
                "optimizer_kwargs": self.optimizer_kwargs,
                "features_extractor_class": self.features_extractor_class,
                "features_extractor_kwargs": self.features_extractor_kwargs,
            }
        )
        return data

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._predict(obs, deterministic=deterministic)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        # deployment (deterministic) uses the averaged weights when kept; exploration the learning actor
        if deterministic and self.actor_average is not None:
            return self.actor_average(observation, True)
        return self.actor(observation, deterministic)

    def set_training_mode(self, mode: bool) -> None:
        """
        Put the policy in training or evaluation mode (a no-op when already in that mode: SB3 calls this every
        step, and walking the module tree costs more than an incremental update's arithmetic).

        :param mode: training mode flag
        """
        if self.training != mode or self.actor.training != mode or self.critic.training != mode:
            self.train(mode)


MlpPolicy = IRRLPolicy


class MultiInputPolicy(IRRLPolicy):
    """
    :class:`IRRLPolicy` for Dict observations (SB3's ``CombinedExtractor`` by default). No base action: the
    residual is the action. See :class:`IRRLPolicy` for the parameters.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.LeakyReLU,
        log_std_init: float = 0.0,
        log_std_min: float = -20.0,
        log_std_max: float = 2.0,
        penultimate_normalization: bool = True,
        base_action_key: str | None = None,
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        critic_lookahead: float | None = None,
        **kwargs: Any,
    ):
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            log_std_init=log_std_init,
            log_std_min=log_std_min,
            log_std_max=log_std_max,
            penultimate_normalization=penultimate_normalization,
            base_action_key=base_action_key,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            critic_lookahead=critic_lookahead,
            **kwargs,
        )


def _gatv2_extractor_class() -> type[BaseFeaturesExtractor]:
    # Imported lazily: the GNN encoder lives in sb3_irrl.policies.extractors.
    from sb3_irrl.policies.extractors import GATv2Extractor

    return GATv2Extractor


class GNNPolicy(IRRLPolicy):
    """
    The paper's residual policy: GATv2 crowd encoder (:class:`sb3_irrl.policies.GATv2Extractor`, one per network,
    ``include_base_action=False``), actor input ``crowd feature ++ obs["base_action"]``, critic input ``crowd
    feature ++ u`` with ``u = clip_norm(base + residual, v_pref)``. Needs the observation of
    :class:`sb3_irrl.wrappers.ResidualActionWrapper` (keys ``robot``, ``humans``, ``mask``, ``base_action``).
    See :class:`IRRLPolicy` for the parameters; ``features_extractor_class`` defaults to ``GATv2Extractor`` and
    ``features_extractor_kwargs["include_base_action"]`` is forced to False.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.LeakyReLU,
        log_std_init: float = 0.0,
        log_std_min: float = -20.0,
        log_std_max: float = 2.0,
        penultimate_normalization: bool = True,
        base_action_key: str | None = "base_action",
        features_extractor_class: type[BaseFeaturesExtractor] | None = None,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        critic_lookahead: float | None = None,
        **kwargs: Any,
    ):
        if base_action_key is None:
            raise ValueError("GNNPolicy is the residual policy: base_action_key cannot be None (use MultiInputPolicy)")
        if features_extractor_class is None:
            features_extractor_class = _gatv2_extractor_class()
        features_extractor_kwargs = dict(features_extractor_kwargs or {})
        if features_extractor_kwargs.get("include_base_action", False):
            raise ValueError("GNNPolicy concatenates the base action itself: include_base_action must be False")
        features_extractor_kwargs["include_base_action"] = False
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            log_std_init=log_std_init,
            log_std_min=log_std_min,
            log_std_max=log_std_max,
            penultimate_normalization=penultimate_normalization,
            base_action_key=base_action_key,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            critic_lookahead=critic_lookahead,
            **kwargs,
        )
