"""SAC-1: Soft Actor-Critic with a buffer of one, one update per environment step on the latest transition."""

from typing import Any, ClassVar, TypeVar

import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.sac.policies import SACPolicy

from sb3_irrl.algorithms.sac1.policies import CnnPolicy, GNNPolicy, MlpPolicy, MultiInputPolicy
from sb3_irrl.common.incremental import INCREMENTAL_SETTINGS, LatestTransitionMixin
from sb3_irrl.common.saved_model import RefuseOtherAlgorithmsMixin

SelfSAC1 = TypeVar("SelfSAC1", bound="SAC1")

__all__ = ["SAC1"]


class SAC1(RefuseOtherAlgorithmsMixin, LatestTransitionMixin, SAC):
    """
    SAC-1: incremental Soft Actor-Critic, the baseline of the AVG paper.

    Paper: Vasan, Elsayed et al. 2024, "Deep Policy Gradient Methods Without Batch Updates, Target Networks, or
    Replay Buffers" (AVG, NeurIPS 2024), https://arxiv.org/abs/2411.15370; reference code
    https://github.com/gauthamvasan/avg (its ``isac`` agent). SAC itself: Haarnoja et al. 2018, https://arxiv.org/abs/1812.05905.

    SB3's :class:`~stable_baselines3.SAC` with the buffer-of-one settings fixed
    (``buffer_size=1, batch_size=1, learning_starts=0, train_freq=1, gradient_steps=1``): every environment step
    is followed by exactly one update on that step's transition (terminal observation as ``s'`` at the end of an
    episode, bootstrapping on time-outs). SAC-1 keeps SAC's twin critics and Polyak-averaged target critics,
    which is what distinguishes it from IRRL. One environment only.

    Defaults of the reference's ``isac``: initial entropy coefficient 0.1 (``ent_coef="auto_0.1"``), entropy
    coefficient optimizer Adam with ``betas=(0.5, 0.999)``, ``tau=0.005``, ``gamma=0.99``. Everything else is
    SB3's SAC (learning rate 3e-4 for all networks, Adam betas (0.9, 0.999), 256-256 ReLU networks, the loss on
    ``log alpha``); the reference uses separate actor/critic learning rates and 256-256 LeakyReLU networks, which
    can be set through ``learning_rate`` and ``policy_kwargs`` (e.g. ``optimizer_kwargs=dict(betas=(0.0,
    0.999))``, ``activation_fn=nn.LeakyReLU``). ``policy_kwargs=dict(optimizer_kwargs=dict(fused=True))`` makes a
    CPU step about 15% cheaper.

    :param policy: The policy model (``"MlpPolicy"``, ``"MultiInputPolicy"``, ``"GNNPolicy"``, ``"CnnPolicy"`` or a
        class).
    :param env: The environment to learn from (one environment only).
    :param learning_rate: Adam learning rate of all networks (and of the entropy coefficient); constant or a
        schedule of the progress remaining.
    :param tau: The soft update coefficient of the target critics ("Polyak update", between 0 and 1).
    :param gamma: The discount factor.
    :param action_noise: Optional action noise (not used by SAC by default).
    :param ent_coef: Entropy coefficient; ``"auto_<init>"`` learns it from ``<init>``; a float keeps it fixed.
    :param ent_coef_betas: Adam betas of the entropy-coefficient optimizer.
    :param target_update_interval: Update the target critics every ``target_update_interval`` updates.
    :param target_entropy: Target entropy when learning ``ent_coef`` (``"auto"``: ``-dim(A)``).
    :param use_sde: Use generalized State Dependent Exploration.
    :param sde_sample_freq: Sample a new gSDE noise matrix every n steps (-1: only at the start of a rollout).
    :param stats_window_size: Window size for the rollout logging (episodes).
    :param tensorboard_log: The log location for TensorBoard (if None, no logging).
    :param policy_kwargs: Additional arguments to be passed to the policy on creation.
    :param verbose: Verbosity level: 0 none, 1 training information, 2 debug.
    :param seed: Seed for the pseudo random generators.
    :param device: Device on which the code should run.
    :param _init_setup_model: Whether or not to build the networks at the creation of the instance.
    """

    saved_policy_base = SACPolicy
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
        "GNNPolicy": GNNPolicy,
    }

    def __init__(
        self,
        policy: str | type[SACPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        tau: float = 0.005,
        gamma: float = 0.99,
        action_noise: ActionNoise | None = None,
        ent_coef: str | float = "auto_0.1",
        ent_coef_betas: tuple[float, float] = (0.5, 0.999),
        target_update_interval: int = 1,
        target_entropy: str | float = "auto",
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        try:
            super().__init__(
                policy,
                env,
                learning_rate,
                tau=tau,
                gamma=gamma,
                action_noise=action_noise,
                ent_coef=ent_coef,
                target_update_interval=target_update_interval,
                target_entropy=target_entropy,
                use_sde=use_sde,
                sde_sample_freq=sde_sample_freq,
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
        self.ent_coef_betas = tuple(ent_coef_betas)
        self._reset_log_sums()
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        super()._setup_model()
        if self.ent_coef_optimizer is not None:
            # SB3 builds it with Adam's default betas; the reference's isac uses (0.5, 0.999)
            self.ent_coef_optimizer = th.optim.Adam(
                [self.log_ent_coef],  # type: ignore[list-item, arg-type]
                lr=self.lr_schedule(1),
                betas=tuple(self.ent_coef_betas),  # type: ignore[arg-type]
            )

    def learn(
        self: SelfSAC1,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "SAC1",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfSAC1:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
