"""Streaming observation normalisation and reward scaling of Stream AC(lambda), as ``nn.Module`` buffers.

Reference: https://github.com/mohmdelsayed/streaming-drl (``normalization_wrappers.py``: ``SampleMeanStd``,
``NormalizeObservation``, ``ScaleReward``). The statistics are kept in float64 buffers, so they are part of a
``state_dict`` and are saved and restored with the model. On the CPU the per-step updates run in NumPy on views
of those buffers (a few microseconds instead of tens for the same handful of tiny torch ops).
"""

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space
from torch import nn

from sb3_irrl.common.normalization import WelfordStatistics

__all__ = ["ObservationNormalizer", "RewardScaler", "WelfordStatistics"]

TensorObs = torch.Tensor | dict[str, torch.Tensor]
#: The ``state_dict`` key of :class:`RewardScaler`'s statistics.
_STATISTICS = "statistics"


class ObservationNormalizer(nn.Module):
    """
    ``(obs - mean) / sqrt(var + epsilon)`` per element, with Welford statistics per normalised key.

    For a ``Box`` space the whole observation is normalised; for a ``Dict`` space the keys in ``norm_obs_keys``
    (default: every non-image ``Box`` key except ``"mask"``, whose 0/1 values select padded rows). Image and
    non-``Box`` keys are passed through unchanged. With ``enabled=False`` it is the identity.

    :param observation_space: The observation space.
    :param enabled: Normalise at all.
    :param norm_obs_keys: ``Dict`` keys to normalise (``None`` = the default above).
    :param epsilon: Added to the variance.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        enabled: bool = True,
        norm_obs_keys: Iterable[str] | None = None,
        epsilon: float = 1e-8,
    ) -> None:
        super().__init__()
        self.epsilon = float(epsilon)
        self.is_dict = isinstance(observation_space, spaces.Dict)
        self.keys: list[str] = []
        self.stats = nn.ModuleDict()
        if not enabled:
            return
        if isinstance(observation_space, spaces.Dict):
            if norm_obs_keys is None:
                keys = [
                    key
                    for key, space in observation_space.spaces.items()
                    if isinstance(space, spaces.Box) and not is_image_space(space) and key != "mask"
                ]
            else:
                keys = list(norm_obs_keys)
                for key in keys:
                    if key not in observation_space.spaces:
                        raise ValueError(f"norm_obs_keys: {key!r} is not a key of the observation space")
                    if not isinstance(observation_space.spaces[key], spaces.Box):
                        raise ValueError(f"norm_obs_keys: observation_space[{key!r}] must be a Box")
            for key in keys:
                self.stats[key] = WelfordStatistics(tuple(observation_space.spaces[key].shape or ()))
            self.keys = keys
        elif isinstance(observation_space, spaces.Box) and not is_image_space(observation_space):
            if norm_obs_keys is not None:
                raise ValueError("norm_obs_keys can only be used with a Dict observation space")
            self.stats["obs"] = WelfordStatistics(tuple(observation_space.shape))
            self.keys = ["obs"]

    def _normalize_one(self, stats: WelfordStatistics, obs: torch.Tensor, update: bool) -> torch.Tensor:
        if update:
            if obs.shape[0] != 1:
                raise ValueError(f"the observation statistics are updated one observation at a time, got {obs.shape[0]}")
            stats.update(obs[0])
        normalized = (obs.to(torch.float64) - stats.mean) / torch.sqrt(stats.var + self.epsilon)
        return normalized.to(torch.float32)

    def _normalize_one_numpy(self, stats: WelfordStatistics, obs: np.ndarray, update: bool) -> np.ndarray:
        obs = np.asarray(obs)
        if update:
            if obs.shape[0] != 1:
                raise ValueError(f"the observation statistics are updated one observation at a time, got {obs.shape[0]}")
            stats.update(obs[0])
        mean, var = stats.numpy_mean_var()
        return ((obs.astype(np.float64) - mean) / np.sqrt(var + self.epsilon)).astype(np.float32)

    def normalize_numpy(self, obs: Any, update: bool = False) -> Any:
        """
        :meth:`forward` for NumPy observations (the learning loop's path: the environment returns arrays).

        :param obs: A batch of observations (array or dict of arrays, batch first).
        :param update: First add the observation (batch of one) to the statistics.
        :return: The normalised observations (float32 arrays for normalised keys).
        """
        if not self.keys:
            return obs
        if isinstance(obs, dict):
            out = dict(obs)
            for key in self.keys:
                out[key] = self._normalize_one_numpy(self.stats[key], obs[key], update)  # type: ignore[arg-type]
            return out
        return self._normalize_one_numpy(self.stats["obs"], obs, update)  # type: ignore[arg-type]

    def forward(self, obs: TensorObs, update: bool = False) -> TensorObs:
        """
        :param obs: A batch of observations (tensor or dict of tensors, batch first).
        :param update: First add the observation (batch of one) to the statistics, as the reference does.
        :return: The normalised observations (float32 for normalised keys).
        """
        if not self.keys:
            return obs
        if isinstance(obs, dict):
            out = dict(obs)
            for key in self.keys:
                out[key] = self._normalize_one(self.stats[key], obs[key], update)  # type: ignore[arg-type]
            return out
        return self._normalize_one(self.stats["obs"], obs, update)  # type: ignore[arg-type]


class RewardScaler(nn.Module):
    """
    Divide rewards by the standard deviation of a discounted reward trace (no mean subtracted).

    Per step: ``trace = gamma * (1 - done) * trace + r``; the (scalar) Welford statistics are updated with
    ``trace``; the scaled reward is ``r / sqrt(var + epsilon)`` with the unbiased variance (1 before the second
    step). ``done`` is the end of the *current* step's episode (terminated or truncated), exactly as the
    reference's ``ScaleReward`` wrapper. The state is a handful of Python floats (cheap to update per step),
    written to the module's ``state_dict`` as one float64 tensor ``statistics = [trace, count, mean, m2]`` (so
    it is saved and restored with the model, and a ``state_dict`` holds tensors only); a ``state_dict`` of
    earlier versions, with the floats in ``_extra_state``, still loads.

    :param gamma: Discount of the trace.
    :param epsilon: Added to the variance.
    """

    def __init__(self, gamma: float = 0.99, epsilon: float = 1e-8) -> None:
        super().__init__()
        self.gamma = float(gamma)
        self.epsilon = float(epsilon)
        self.trace = 0.0
        self.count = 0.0
        self.mean = 0.0
        self.m2 = 0.0

    @property
    def var(self) -> float:
        """Unbiased variance of the trace (1 before the second step)."""
        return self.m2 / (self.count - 1.0) if self.count >= 2 else 1.0

    def forward(self, reward: float, done: bool) -> float:
        """
        :param reward: The raw reward of this step.
        :param done: Whether this step ended the episode.
        :return: The scaled reward.
        """
        reward = float(reward)
        self.trace = self.trace * self.gamma * (1.0 - float(done)) + reward
        self.count += 1.0
        delta = self.trace - self.mean
        self.mean += delta / self.count
        self.m2 += delta * (self.trace - self.mean)
        return reward / math.sqrt(self.var + self.epsilon)

    def reset_trace(self) -> None:
        """Zero the discounted reward trace (a new episode that did not follow a ``done``)."""
        self.trace = 0.0

    def _save_to_state_dict(self, destination: dict[str, Any], prefix: str, keep_vars: bool) -> None:
        super()._save_to_state_dict(destination, prefix, keep_vars)
        destination[prefix + _STATISTICS] = torch.tensor([self.trace, self.count, self.mean, self.m2], dtype=torch.float64)

    def _load_from_state_dict(
        self,
        state_dict: dict[str, Any],
        prefix: str,
        local_metadata: dict[str, Any],
        strict: bool,
        missing_keys: list[str],
        unexpected_keys: list[str],
        error_msgs: list[str],
    ) -> None:
        old_key = prefix + "_extra_state"  # the Python floats, as files of earlier versions hold them
        if prefix + _STATISTICS in state_dict:
            self.trace, self.count, self.mean, self.m2 = state_dict[prefix + _STATISTICS].tolist()
        elif old_key in state_dict:
            state = state_dict[old_key]
            self.trace, self.count = float(state["trace"]), float(state["count"])
            self.mean, self.m2 = float(state["mean"]), float(state["m2"])
        elif strict:
            missing_keys.append(prefix + _STATISTICS)
        super()._load_from_state_dict(state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys, error_msgs)
        for key in (prefix + _STATISTICS, old_key):
            if key in unexpected_keys:
                unexpected_keys.remove(key)
