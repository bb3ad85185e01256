"""Shared by the buffer-of-one algorithms (SAC1, TD3_1): SB3's off-policy loop updating on the latest transition.

With ``buffer_size=1, batch_size=1, learning_starts=0, train_freq=1, gradient_steps=1`` and one environment,
SB3's ``ReplayBuffer`` (``DictReplayBuffer`` for ``Dict`` observations) holds exactly the transition of the
last environment step when ``train()`` samples it, with the terminal observation as ``next_obs`` at the end
of an episode and ``done = 0`` on time-outs (``handle_timeout_termination``). With several environments it
would sample one of them at random, so these algorithms accept one environment only.
"""

from typing import Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback
from stable_baselines3.common.vec_env import VecEnv

from sb3_irrl.common.finite import check_finite, require_env
from sb3_irrl.common.single_env import check_single_env

__all__ = ["INCREMENTAL_SETTINGS", "LatestTransitionMixin"]

#: The fixed settings of an incremental (buffer-of-one) off-policy algorithm.
INCREMENTAL_SETTINGS: dict[str, Any] = {
    "buffer_size": 1,
    "learning_starts": 0,
    "batch_size": 1,
    "train_freq": 1,
    "gradient_steps": 1,
}

#: Losses recorded by ``train()`` that are averaged over the updates between two log dumps.
_AVERAGED_KEYS = ("train/actor_loss", "train/critic_loss", "train/ent_coef", "train/ent_coef_loss")


class LatestTransitionMixin(OffPolicyAlgorithm):
    """
    Single-environment check, finite-data check and averaged training logs for buffer-of-one SB3 algorithms.

    Every transition is checked before it is stored: a NaN or inf in the observation, the next observation or
    the reward raises a ``ValueError`` before the update, so the weights, the optimizer moments and the entropy
    coefficient stay as they were (the environment is reset by the next ``learn()``).

    SB3's ``train()`` records the losses of its last gradient step only; with one update per environment step
    that would log one step out of every few hundred. Here ``train/actor_loss``, ``train/critic_loss``,
    ``train/ent_coef`` and ``train/ent_coef_loss`` are the means over all updates since the last dump, as
    IRRL logs them.
    """

    _log_sums: dict[str, float]
    _log_counts: dict[str, int]

    @classmethod
    def _check_single_env(cls, env: VecEnv | None) -> None:
        check_single_env(env, cls.__name__, "updates on the latest transition of one environment (buffer of one)")

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """Set a new environment (one environment only), see :meth:`BaseAlgorithm.set_env`."""
        super().set_env(env, force_reset)
        self._check_single_env(self.env)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        require_env(self)
        result = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        self._refuse_non_finite(self._last_obs, "observation")
        return result

    def _refuse_non_finite(self, value: Any, what: str) -> None:
        """Raise on NaN/inf in ``value``; the environment then starts afresh at the next ``learn()``."""
        try:
            check_finite(value, what, type(self).__name__, self.num_timesteps)
        except ValueError:
            self._last_obs = None  # type: ignore[assignment]
            raise

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        # checked before the buffer stores it, so no update ever sees it
        self._refuse_non_finite(reward, "reward")
        self._refuse_non_finite(new_obs, "observation")
        if dones[0] and infos[0].get("terminal_observation") is not None:
            self._refuse_non_finite(infos[0]["terminal_observation"], "next observation")
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def _reset_log_sums(self) -> None:
        self._log_sums = dict.fromkeys(_AVERAGED_KEYS, 0.0)
        self._log_counts = dict.fromkeys(_AVERAGED_KEYS, 0)

    def train(self, gradient_steps: int, batch_size: int = 1) -> None:
        """SB3's update on the latest transition; the recorded losses become running means between dumps."""
        if not hasattr(self, "_log_sums"):
            self._reset_log_sums()
        name_to_value = self.logger.name_to_value
        for key in _AVERAGED_KEYS:  # so that a key not recorded by this update (TD3's delayed actor) is not counted
            name_to_value.pop(key, None)
        super().train(gradient_steps, batch_size)
        for key in _AVERAGED_KEYS:
            if key in name_to_value:
                self._log_sums[key] += float(name_to_value[key])
                self._log_counts[key] += 1
        for key in _AVERAGED_KEYS:
            if self._log_counts[key] > 0:
                self.logger.record(key, self._log_sums[key] / self._log_counts[key])

    def dump_logs(self) -> None:
        """Write the log (SB3's keys) and restart the averages."""
        super().dump_logs()
        self._reset_log_sums()

    def _excluded_save_params(self) -> list[str]:
        return super()._excluded_save_params() + ["_log_sums", "_log_counts"]
