"""TD3-1: TD3 with a buffer of one, one update per environment step on the latest transition."""

from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import TD3
from stable_baselines3.common.noise import ActionNoise, NormalActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.td3.policies import TD3Policy

from sb3_irrl.algorithms.td3_1.policies import CnnPolicy, GNNPolicy, MlpPolicy, MultiInputPolicy
from sb3_irrl.common.incremental import INCREMENTAL_SETTINGS, LatestTransitionMixin
from sb3_irrl.common.saved_model import RefuseOtherAlgorithmsMixin

SelfTD3_1 = TypeVar("SelfTD3_1", bound="TD3_1")

__all__ = ["TD3_1"]


class TD3_1(RefuseOtherAlgorithmsMixin, LatestTransitionMixin, TD3):
    """
    TD3-1: incremental Twin Delayed DDPG, a baseline of the IRRL paper.

    TD3: Fujimoto et al. 2018, "Addressing Function Approximation Error in Actor-Critic Methods",
    https://arxiv.org/abs/1802.09477. There is no public reference code of TD3-1; it is defined here, like SAC-1
    in the AVG paper (https://arxiv.org/abs/2411.15370), as SB3's :class:`~stable_baselines3.TD3` with the
    buffer-of-one settings fixed (``buffer_size=1, batch_size=1, learning_starts=0, train_freq=1,
    gradient_steps=1``): every environment step is followed by exactly one critic update on that step's transition
    (terminal observation as ``s'`` at the end of an episode, bootstrapping on time-outs), the actor and the
    target networks being updated every ``policy_delay`` updates. Twin critics, target actor and target critics
    are kept (unlike IRRL). One environment only.

    With no warm-up phase (``learning_starts=0``) the deterministic actor needs exploration noise from the first
    step: by default Gaussian noise of standard deviation ``exploration_noise_std = 0.1`` in the normalised action
    space ``[-1, 1]`` (i.e. 10% of the half-range of each action dimension, the TD3 paper's setting), unless an
    ``action_noise`` is given. Everything else is SB3's TD3 (learning rate 1e-3, 400-300 ReLU networks, target
    policy noise 0.2 clipped at 0.5, policy delay 2, ``tau=0.005``).

    :param policy: The policy model (``"MlpPolicy"``, ``"MultiInputPolicy"``, ``"GNNPolicy"``, ``"CnnPolicy"`` or a
        class).
    :param env: The environment to learn from (one environment only).
    :param learning_rate: Adam learning rate of actor and critics; constant or a schedule of the progress
        remaining.
    :param tau: The soft update coefficient of the target networks ("Polyak update", between 0 and 1).
    :param gamma: The discount factor.
    :param action_noise: The exploration noise; ``None`` means Gaussian noise of std ``exploration_noise_std``.
    :param exploration_noise_std: Std of the default Gaussian exploration noise, in units of the normalised
        action space ``[-1, 1]``; 0 disables it (only used when ``action_noise`` is None).
    :param policy_delay: The actor and the target networks are updated every ``policy_delay`` critic updates.
    :param target_policy_noise: Std of the Gaussian noise added to the target policy (smoothing).
    :param target_noise_clip: Limit of the absolute value of the target policy smoothing noise.
    :param stats_window_size: Window size for the rollout logging (episodes).
    :param tensorboard_log: The log location for TensorBoard (if None, no logging).
    :param policy_kwargs: Additional arguments to be passed to the policy on creation.
    :param verbose: Verbosity level: 0 none, 1 training information, 2 debug.
    :param seed: Seed for the pseudo random generators.
    :param device: Device on which the code should run.
    :param _init_setup_model: Whether or not to build the networks at the creation of the instance.
    """

    saved_policy_base = TD3Policy
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
        "GNNPolicy": GNNPolicy,
    }

    def __init__(
        self,
        policy: str | type[TD3Policy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        tau: float = 0.005,
        gamma: float = 0.99,
        action_noise: ActionNoise | None = None,
        exploration_noise_std: float = 0.1,
        policy_delay: int = 2,
        target_policy_noise: float = 0.2,
        target_noise_clip: float = 0.5,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if exploration_noise_std < 0:
            raise ValueError(f"exploration_noise_std must be >= 0, got {exploration_noise_std}")
        try:
            super().__init__(
                policy,
                env,
                learning_rate,
                tau=tau,
                gamma=gamma,
                action_noise=action_noise,
                policy_delay=policy_delay,
                target_policy_noise=target_policy_noise,
                target_noise_clip=target_noise_clip,
                stats_window_size=stats_window_size,
                tensorboard_log=tensorboard_log,
                policy_kwargs=policy_kwargs,
                verbose=verbose,
                seed=seed,
                device=device,
                _init_setup_model=False,
                **INCREMENTAL_SETTINGS,
            )
        except AssertionError as error:  # SB3 checks the action space with assert
            raise ValueError(f"{type(self).__name__}: {error}") from error
        self._check_single_env(self.env)
        self.exploration_noise_std = exploration_noise_std
        action_space = getattr(self, "action_space", None)  # None when loading without an env
        if self.action_noise is None and exploration_noise_std > 0 and isinstance(action_space, spaces.Box):
            shape = action_space.shape
            self.action_noise = NormalActionNoise(np.zeros(shape), np.full(shape, exploration_noise_std))
        self._reset_log_sums()
        if _init_setup_model:
            self._setup_model()

    def learn(
        self: SelfTD3_1,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "TD3_1",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfTD3_1:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
