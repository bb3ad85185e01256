"""Stream AC(lambda): streaming actor-critic with eligibility traces and ObGD, one update per environment step."""

import sys
import time
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, PyTorchObs, Schedule
from stable_baselines3.common.utils import obs_as_tensor, safe_mean, update_learning_rate
from stable_baselines3.common.vec_env import VecEnv

from sb3_irrl.algorithms.stream_ac.normalization import RewardScaler
from sb3_irrl.algorithms.stream_ac.policies import (
    GNNPolicy,
    MlpPolicy,
    MultiInputPolicy,
    StreamACPolicy,
    gaussian_entropy,
    gaussian_log_prob,
)
from sb3_irrl.common.finite import check_finite, require_env
from sb3_irrl.common.obgd import ObGD
from sb3_irrl.common.observations import cat_obs
from sb3_irrl.common.saved_model import RefuseOtherAlgorithmsMixin
from sb3_irrl.common.single_env import check_single_env

SelfStreamAC = TypeVar("SelfStreamAC", bound="StreamAC")

__all__ = ["StreamAC"]


def _batched(obs: Any) -> Any:
    """Add the batch axis to one (unbatched) observation, e.g. a VecEnv's ``terminal_observation``."""
    if isinstance(obs, dict):
        return {key: np.asarray(value)[None] for key, value in obs.items()}
    return np.asarray(obs)[None]


class StreamAC(RefuseOtherAlgorithmsMixin, BaseAlgorithm):
    """
    Stream AC(lambda) for continuous actions (Elsayed, Vasan & Mahmood 2024).

    Paper: "Streaming Deep Reinforcement Learning Finally Works", https://arxiv.org/abs/2410.14606.
    Reference implementation: https://github.com/mohmdelsayed/streaming-drl (``stream_ac_continuous.py``);
    the defaults are the reference's.

    No buffer and no batch: after every environment step,

    .. code-block:: text

        delta = r~ + gamma * (1 - done) * V(s') - V(s)
        value  ObGD step on the trace of grad V(s)                         (kappa_value)
        policy ObGD step on the trace of grad [log pi(a|s) + c * sign(delta) * H(pi(.|s))]   (kappa_policy)
        traces are zeroed at the end of every episode

    with ``r~`` the reward divided by the standard deviation of a discounted reward trace and the observations
    normalised by Welford running statistics (both updated once per step, as the reference's wrappers do). The
    action is sampled from the current policy and its unclipped value enters ``log pi``; the environment
    receives it clipped to the action bounds.

    Differences from the reference, all options: by default a time-out ends the episode *without* bootstrapping,
    as in the reference (``done = terminated or truncated``); ``bootstrap_on_truncation=True`` bootstraps from
    ``V(s')`` on time-outs instead (SB3's convention). The reference's time feature (``AddTimeInfo``) is an
    environment wrapper there and is not built in: add it to the environment if wanted (see
    ``benchmarks/stream_ac_pendulum.py``). A new ``learn()`` that resets the environment also zeroes the
    traces and the reward trace (a new episode starts). A NaN or inf in an observation or a reward raises a
    ``ValueError`` before the observation statistics, the reward scaler, the traces or the weights take anything
    from it; the next ``learn()`` then starts a new episode.

    :param policy: The policy model (``"MlpPolicy"``, ``"MultiInputPolicy"``, ``"GNNPolicy"`` or a class).
    :param env: The environment (one environment only).
    :param learning_rate: ObGD step size ``alpha`` of both networks (constant or a schedule of the progress
        remaining).
    :param gamma: Discount factor (also the decay of the traces and of the reward trace).
    :param trace_lambda: Trace-decay parameter ``lambda``.
    :param kappa_policy: ObGD bound factor of the policy.
    :param kappa_value: ObGD bound factor of the value function.
    :param ent_coef: Entropy coefficient ``c``, applied with the sign of the TD error.
    :param scale_rewards: Divide rewards by the running standard deviation of the discounted reward trace.
    :param reward_scale_epsilon: Added to that variance.
    :param bootstrap_on_truncation: Bootstrap from ``V(s')`` when an episode ends by a time-out.
    :param stats_window_size: Window size for the rollout logging (episodes).
    :param tensorboard_log: The log location for TensorBoard (if None, no logging).
    :param policy_kwargs: Additional arguments for the policy (net_arch, features extractor, observation
        normalisation options, see :class:`sb3_irrl.algorithms.stream_ac.policies.StreamACPolicy`).
    :param verbose: Verbosity level: 0 none, 1 training information, 2 debug.
    :param seed: Seed for the pseudo random generators.
    :param device: Device on which the code should run.
    :param _init_setup_model: Whether or not to build the networks at the creation of the instance.
    """

    saved_policy_base = StreamACPolicy
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "MultiInputPolicy": MultiInputPolicy,
        "GNNPolicy": GNNPolicy,
    }
    policy: StreamACPolicy
    actor_optimizer: ObGD
    critic_optimizer: ObGD
    reward_scaler: RewardScaler

    def __init__(
        self,
        policy: str | type[StreamACPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1.0,
        gamma: float = 0.99,
        trace_lambda: float = 0.8,
        kappa_policy: float = 3.0,
        kappa_value: float = 2.0,
        ent_coef: float = 0.01,
        scale_rewards: bool = True,
        reward_scale_epsilon: float = 1e-8,
        bootstrap_on_truncation: bool = False,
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
                policy_kwargs=policy_kwargs,
                stats_window_size=stats_window_size,
                tensorboard_log=tensorboard_log,
                verbose=verbose,
                device=device,
                support_multi_env=True,  # checked below with a clearer message
                seed=seed,
                use_sde=False,
                supported_action_spaces=(spaces.Box,),
            )
        except AssertionError as error:  # SB3 checks the action space with assert
            raise ValueError(f"StreamAC: {error}") from error
        self._check_single_env(self.env)
        if not 0.0 <= gamma <= 1.0 or not 0.0 <= trace_lambda <= 1.0:
            raise ValueError(f"StreamAC: gamma and trace_lambda must be in [0, 1], got {gamma}, {trace_lambda}")
        if kappa_policy <= 0 or kappa_value <= 0:
            raise ValueError(f"StreamAC: kappa_policy and kappa_value must be > 0, got {kappa_policy}, {kappa_value}")
        self.gamma = gamma
        self.trace_lambda = trace_lambda
        self.kappa_policy = kappa_policy
        self.kappa_value = kappa_value
        self.ent_coef = ent_coef
        self.scale_rewards = scale_rewards
        self.reward_scale_epsilon = reward_scale_epsilon
        self.bootstrap_on_truncation = bootstrap_on_truncation
        # normalised version of ``_last_obs`` (normalised when it was observed, as the reference's wrapper)
        self._last_norm_obs: PyTorchObs | None = None
        self._reset_log_stats()
        if _init_setup_model:
            self._setup_model()

    @staticmethod
    def _check_single_env(env: VecEnv | None) -> None:
        check_single_env(env, "StreamAC", "learns from one stream of experience")

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """Set a new environment (one environment only), see :meth:`BaseAlgorithm.set_env`."""
        super().set_env(env, force_reset)
        self._check_single_env(self.env)

    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space, self.action_space, self.lr_schedule, **self.policy_kwargs
        )
        self.policy = self.policy.to(self.device)
        lr = self.lr_schedule(1)
        self.actor_optimizer = ObGD(
            self.policy.actor_parameters(), lr=lr, gamma=self.gamma, trace_lambda=self.trace_lambda, kappa=self.kappa_policy
        )
        self.critic_optimizer = ObGD(
            self.policy.critic_parameters(), lr=lr, gamma=self.gamma, trace_lambda=self.trace_lambda, kappa=self.kappa_value
        )
        self._trained_params = self.policy.actor_parameters() + self.policy.critic_parameters()
        self.reward_scaler = RewardScaler(self.gamma, self.reward_scale_epsilon).to(self.device)
        assert isinstance(self.action_space, spaces.Box)
        self._env_action_shape = (1, *self.action_space.shape)
        self._action_low = self.action_space.low
        self._action_high = self.action_space.high

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "actor_optimizer", "critic_optimizer", "reward_scaler"], []

    def _excluded_save_params(self) -> list[str]:
        return super()._excluded_save_params() + ["_action_low", "_action_high", "_env_action_shape", "_trained_params"]

    # ------------------------------------------------------------------------------------------------ logging
    def _reset_log_stats(self) -> None:
        self._log_count = 0
        self._log_sums = dict.fromkeys(
            ("actor_loss", "critic_loss", "td_error", "entropy", "std", "actor_step_size", "critic_step_size"), 0.0
        )

    def dump_logs(self) -> None:
        """
        Write the log: SB3's ``time/`` and ``rollout/`` keys and, averaged over the updates since the last dump,
        ``train/actor_loss`` (``-(log pi + c sign(delta) H)``), ``train/critic_loss`` (``0.5 delta^2``),
        ``train/td_error`` (``|delta|``), ``train/entropy``, ``train/std``, ``train/actor_step_size`` and
        ``train/critic_step_size`` (the ObGD steps actually taken), plus ``train/ent_coef``, ``train/n_updates``
        and ``train/learning_rate``.
        """
        assert self.ep_info_buffer is not None
        assert self.ep_success_buffer is not None
        time_elapsed = max((time.time_ns() - self.start_time) / 1e9, sys.float_info.epsilon)
        fps = int((self.num_timesteps - self._num_timesteps_at_start) / time_elapsed)
        self.logger.record("time/episodes", self._episode_num, exclude="tensorboard")
        if len(self.ep_info_buffer) > 0 and len(self.ep_info_buffer[0]) > 0:
            self.logger.record("rollout/ep_rew_mean", safe_mean([ep_info["r"] for ep_info in self.ep_info_buffer]))
            self.logger.record("rollout/ep_len_mean", safe_mean([ep_info["l"] for ep_info in self.ep_info_buffer]))
        if len(self.ep_success_buffer) > 0:
            self.logger.record("rollout/success_rate", safe_mean(self.ep_success_buffer))
        self.logger.record("time/fps", fps)
        self.logger.record("time/time_elapsed", int(time_elapsed), exclude="tensorboard")
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        if self._log_count > 0:
            for key, total in self._log_sums.items():
                self.logger.record(f"train/{key}", total / self._log_count)
        self.logger.record("train/ent_coef", self.ent_coef)
        self.logger.record("train/learning_rate", self.lr_schedule(self._current_progress_remaining))
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.dump(step=self.num_timesteps)
        self._reset_log_stats()

    # ----------------------------------------------------------------------------------------------- learning
    def _normalized_tensor(self, obs: Any) -> PyTorchObs:
        """Add a raw NumPy observation (batch of one) to the statistics and return it normalised, as a tensor."""
        return obs_as_tensor(self.policy.obs_normalizer.normalize_numpy(obs, update=True), self.device)

    def _start_episode(self) -> None:
        """A new episode after an environment reset by ``learn()``: zero the traces, normalise the first obs."""
        self.actor_optimizer.reset_traces()
        self.critic_optimizer.reset_traces()
        self.reward_scaler.reset_trace()
        self._last_norm_obs = self._normalized_tensor(self._last_obs)

    def _update(
        self,
        norm_obs: PyTorchObs,
        mean: th.Tensor,
        std: th.Tensor,
        action: th.Tensor,
        reward: float,
        next_norm_obs: PyTorchObs,
        bootstrap: bool,
        reset: bool,
    ) -> None:
        """
        One Stream AC(lambda) update from the transition ``(s, a, r~, s')``.

        :param norm_obs: Normalised ``s`` (batch of one).
        :param mean: Policy mean at ``s``, with its graph (computed when the action was sampled, same parameters).
        :param std: Policy standard deviation at ``s``, with its graph.
        :param action: The unclipped sampled action.
        :param reward: The (scaled) reward.
        :param next_norm_obs: Normalised ``s'`` (the terminal observation at the end of an episode).
        :param bootstrap: Whether ``V(s')`` enters the target.
        :param reset: Zero the traces after the update (end of an episode).
        """
        values = self.policy.value(cat_obs(norm_obs, next_norm_obs))  # V(s), V(s') in one forward pass
        v_s = values[0, 0]
        v_s_value, v_next_value = values.detach().view(-1).tolist()
        delta = reward + (self.gamma * v_next_value if bootstrap else 0.0) - v_s_value
        sign = float(np.sign(delta))
        log_prob = gaussian_log_prob(action, mean, std)[0]
        entropy = gaussian_entropy(std)[0]
        actor_loss = -(log_prob + self.ent_coef * sign * entropy)
        critic_loss = -v_s
        for param in self._trained_params:  # = zero_grad(set_to_none=True), without its per-call overhead
            param.grad = None
        (critic_loss + actor_loss).backward()  # disjoint parameter sets: one backward pass for both
        actor_step = self.actor_optimizer.fast_step(delta, reset=reset)
        critic_step = self.critic_optimizer.fast_step(delta, reset=reset)
        self._n_updates += 1

        sums = self._log_sums
        sums["actor_loss"] += float(actor_loss.detach())
        sums["critic_loss"] += 0.5 * delta * delta
        sums["td_error"] += abs(delta)
        sums["entropy"] += float(entropy.detach())
        sums["std"] += float(std.detach().mean())
        sums["actor_step_size"] += actor_step
        sums["critic_step_size"] += critic_step
        self._log_count += 1

    def _refuse_non_finite(self, value: Any, what: str) -> None:
        """Raise on NaN/inf in ``value``; the environment then starts afresh at the next ``learn()``."""
        try:
            check_finite(value, what, "StreamAC", self.num_timesteps)
        except ValueError:
            self._last_obs = None
            raise

    def _one_step(self, callback: BaseCallback, log_interval: int | None) -> bool:
        """Act, observe, update. :return: ``False`` if a callback asked to stop (then no update is made)."""
        assert self.env is not None and self._last_norm_obs is not None
        callback.on_rollout_start()  # before anything of this step is drawn: a checkpoint here can be resumed exactly
        norm_obs = self._last_norm_obs
        mean, std = self.policy.action_dist_params(norm_obs)
        with th.no_grad():
            action = mean + std * th.randn_like(mean)
        env_action = np.clip(action.cpu().numpy().reshape(self._env_action_shape), self._action_low, self._action_high)

        new_obs, rewards, dones, infos = self.env.step(env_action)
        self.num_timesteps += 1
        callback.update_locals(locals())
        if not callback.on_step():
            return False
        self._update_info_buffer(infos, dones)
        callback.on_rollout_end()

        done = bool(dones[0])
        truncated = bool(infos[0].get("TimeLimit.truncated", False))
        next_raw = _batched(infos[0]["terminal_observation"]) if done else new_obs
        # before the statistics, the traces or the weights take anything from this transition
        self._refuse_non_finite(rewards, "reward")
        self._refuse_non_finite(next_raw, "next observation" if done else "observation")
        if done:
            self._refuse_non_finite(new_obs, "observation")
        next_norm_obs = self._normalized_tensor(next_raw)
        reward = float(rewards[0])
        if self.scale_rewards:
            reward = self.reward_scaler(reward, done)
        bootstrap = not done or (truncated and self.bootstrap_on_truncation)
        self._update(norm_obs, mean, std, action, reward, next_norm_obs, bootstrap, reset=done)

        if done:
            self._episode_num += 1
            self._last_norm_obs = self._normalized_tensor(new_obs)
            if log_interval is not None and self._episode_num % log_interval == 0:
                self.dump_logs()
        else:
            self._last_norm_obs = next_norm_obs
        self._last_obs = new_obs  # type: ignore[assignment]
        self._last_episode_starts = dones
        return True

    def learn(
        self: SelfStreamAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int | None = 4,
        tb_log_name: str = "StreamAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfStreamAC:
        """
        Learn for ``total_timesteps`` environment steps, one update per step.

        :param total_timesteps: Number of environment steps.
        :param callback: Callback(s) called at every step.
        :param log_interval: Dump the logs every ``log_interval`` episodes (``None``: never).
        :param tb_log_name: Name of the TensorBoard run.
        :param reset_num_timesteps: Reset the step counter (and the environment, which starts a new episode).
        :param progress_bar: Display a progress bar (tqdm and rich).
        :return: The trained model.
        """
        require_env(self)
        env_reset = reset_num_timesteps or self._last_obs is None
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        if env_reset or self._last_norm_obs is None:
            self._refuse_non_finite(self._last_obs, "observation")
            self._start_episode()
        callback.on_training_start(locals(), globals())
        self.policy.set_training_mode(True)
        optimizers = (self.actor_optimizer, self.critic_optimizer)
        while self.num_timesteps < total_timesteps:
            learning_rate = self.lr_schedule(self._current_progress_remaining)
            for optimizer in optimizers:
                update_learning_rate(optimizer, learning_rate)
            if not self._one_step(callback, log_interval):
                break
            self._update_current_progress_remaining(self.num_timesteps, total_timesteps)
        callback.on_training_end()
        return self
