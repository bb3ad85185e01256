"""Shared fixtures of the capability tests: the four algorithms, small environments, and a learner-state snapshot."""

import copy
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from sb3_irrl import IRRL, SAC1, TD3_1, StreamAC

th.set_num_threads(1)

#: The four algorithms of the package.
ALGORITHMS: list[type[BaseAlgorithm]] = [IRRL, SAC1, TD3_1, StreamAC]

#: Small networks, so that every capability test runs in a second or two.
_TINY: dict[type[BaseAlgorithm], dict[str, Any]] = {
    IRRL: {"net_arch": [8, 8]},
    SAC1: {"net_arch": [16, 16]},
    TD3_1: {"net_arch": [16, 16]},
    StreamAC: {"net_arch": [16, 16]},
}


def tiny_policy_kwargs(algo: type[BaseAlgorithm]) -> dict[str, Any]:
    """A fresh dict (SB3 adds keys to ``policy_kwargs``)."""
    return copy.deepcopy(_TINY[algo])


def make_model(algo: type[BaseAlgorithm], env: Any, policy: str = "MlpPolicy", seed: int = 0, **kwargs: Any) -> Any:
    """``algo`` with small networks on the CPU."""
    return algo(policy, env, seed=seed, policy_kwargs=tiny_policy_kwargs(algo), device="cpu", **kwargs)


@pytest.fixture
def float64() -> Iterator[None]:
    """Torch's default dtype float64 for the test (restored after it)."""
    previous = th.get_default_dtype()
    th.set_default_dtype(th.float64)
    try:
        yield
    finally:
        th.set_default_dtype(previous)


@pytest.fixture(params=ALGORITHMS, ids=lambda algo: algo.__name__)
def algo(request: pytest.FixtureRequest) -> type[BaseAlgorithm]:
    """Each of IRRL, SAC1, TD3_1 and StreamAC."""
    return request.param


def pendulum(max_steps: int = 20) -> gym.Env:
    """Pendulum-v1 with short episodes (several episode ends in a short run)."""
    return TimeLimit(gym.make("Pendulum-v1").unwrapped, max_episode_steps=max_steps)


@pytest.fixture
def make_pendulum() -> Callable[..., gym.Env]:
    return pendulum


class ObservationKindsEnv(gym.Env):
    """
    A tiny task with a chosen observation space: ``"box"``, ``"discrete"``, ``"dict"`` (a ``Box`` and a
    ``Discrete`` key) or ``"multi"`` (``Box``, ``Discrete``, ``MultiDiscrete`` and ``MultiBinary`` keys). The
    reward is higher for an action close to a target that the observation determines.
    """

    def __init__(self, kind: str = "box", max_steps: int = 10) -> None:
        self.kind = kind
        box = spaces.Box(-1.0, 1.0, (2,), np.float32)
        if kind == "box":
            self.observation_space: spaces.Space = box
        elif kind == "discrete":
            self.observation_space = spaces.Discrete(4)
        elif kind == "dict":
            self.observation_space = spaces.Dict({"position": box, "cell": spaces.Discrete(4)})
        elif kind == "multi":
            self.observation_space = spaces.Dict(
                {
                    "position": box,
                    "cell": spaces.Discrete(4),
                    "grid": spaces.MultiDiscrete([3, 2]),
                    "flags": spaces.MultiBinary(3),
                }
            )
        else:
            raise ValueError(kind)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.max_steps = max_steps
        self.state = 0
        self.steps = 0

    def _obs(self) -> Any:
        position = np.array([np.cos(self.state), np.sin(self.state)], np.float32)
        if self.kind == "box":
            return position
        if self.kind == "discrete":
            return self.state
        obs: dict[str, Any] = {"position": position, "cell": self.state}
        if self.kind == "multi":
            obs["grid"] = np.array([self.state % 3, self.state % 2])
            obs["flags"] = np.array([self.state & 1, (self.state >> 1) & 1, 1], np.int8)
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        self.state = int(self.np_random.integers(4))
        self.steps = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict]:
        target = self.state / 1.5 - 1.0
        reward = -float(abs(float(action[0]) - target))
        self.state = int(self.np_random.integers(4))
        self.steps += 1
        return self._obs(), reward, False, self.steps >= self.max_steps, {}


class BadData(gym.Wrapper):
    """
    Replace the observation or the reward of the ``at_step``-th call of ``step()`` (counted over the wrapper's
    life, across episodes) by ``value`` (NaN or inf); every other step is passed through.
    """

    def __init__(self, env: gym.Env, what: str, value: float, at_step: int) -> None:
        super().__init__(env)
        if what not in ("observation", "reward"):
            raise ValueError(what)
        self.what, self.value, self.at_step = what, value, at_step
        self.calls = 0

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.calls += 1
        if self.calls == self.at_step:
            if self.what == "observation":
                obs = np.array(obs, copy=True)
                obs[0] = self.value
            else:
                reward = self.value
        return obs, reward, terminated, truncated, info


# ------------------------------------------------------------------------------------------ learner state
def _clone(value: Any) -> Any:
    if isinstance(value, th.Tensor):
        return value.detach().clone()
    if isinstance(value, dict):
        return {key: _clone(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_clone(item) for item in value)
    return copy.deepcopy(value)


def learner_state(model: BaseAlgorithm) -> dict[str, Any]:
    """
    Every piece of a learner's state, as copies: all the state dicts that ``save()`` writes (weights, target
    networks, observation-normaliser buffers, optimizer moments and step counts, eligibility traces, the reward
    scaler's statistics), the torch variables (``log_ent_coef`` or the fixed ``ent_coef`` tensor), and the
    statistics kept as attributes (IRRL's TD-error scaler, return and exploration noise), with the step and update
    counts.
    """
    state: dict[str, Any] = {f"params.{key}": _clone(value) for key, value in model.get_parameters().items()}
    _, variables = model._get_torch_save_params()
    for name in variables:
        obj: Any = model
        for part in name.split("."):
            obj = getattr(obj, part)
        state[f"variable.{name}"] = _clone(obj)
    td_scaler = getattr(model, "td_scaler", None)
    if td_scaler is not None:
        state["td_scaler"] = _clone(td_scaler.state_dict())
    names = ("episode_return", "exploration_noise", "residual_mean", "actor_trace", "trace_restart", "advantage_mean")
    for name in (*names, "num_timesteps", "_n_updates"):
        if hasattr(model, name):
            state[name] = _clone(getattr(model, name))
    return state


def _assert_same(first: Any, second: Any, where: str) -> None:
    if isinstance(first, th.Tensor):
        assert isinstance(second, th.Tensor), where
        assert first.shape == second.shape and th.equal(first, second), where
    elif isinstance(first, dict):
        assert isinstance(second, dict) and first.keys() == second.keys(), where
        for key in first:
            _assert_same(first[key], second[key], f"{where}.{key}")
    elif isinstance(first, (list, tuple)):
        assert isinstance(second, (list, tuple)) and len(first) == len(second), where
        for index, (a, b) in enumerate(zip(first, second)):
            _assert_same(a, b, f"{where}[{index}]")
    else:
        assert first == second, where


def assert_same_state(first: dict[str, Any], second: dict[str, Any]) -> None:
    """Bit-for-bit equality of two :func:`learner_state` results (the message names the first difference)."""
    _assert_same(first, second, "state")


def all_finite(value: Any) -> bool:
    """Whether every float tensor and number in a :func:`learner_state` result is finite."""
    if isinstance(value, th.Tensor):
        return not value.is_floating_point() or bool(th.isfinite(value).all())
    if isinstance(value, dict):
        return all(all_finite(item) for item in value.values())
    if isinstance(value, (list, tuple)):
        return all(all_finite(item) for item in value)
    if isinstance(value, float):
        return bool(np.isfinite(value))
    return True


class SnapshotAt(BaseCallback):
    """Record :func:`learner_state` right after the environment step ``step`` (before anything learns from it)."""

    def __init__(self, step: int) -> None:
        super().__init__()
        self.step = step
        self.state: dict[str, Any] | None = None

    def _on_step(self) -> bool:
        if self.num_timesteps == self.step:
            self.state = learner_state(self.model)
        return True
