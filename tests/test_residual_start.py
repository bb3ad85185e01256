"""Stock SB3 SAC / TD3 / PPO with the GATv2 extractor start from the base (zero residual) and still learn."""

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_irrl.envs import CrowdNavEnv
from sb3_irrl.policies import (
    GATv2Extractor,
    ResidualActorCriticPolicy,
    ResidualSACPolicy,
    ResidualTD3Policy,
    last_linear,
    zero_init_residual,
)
from sb3_irrl.wrappers import ResidualActionWrapper

MAX_HUMANS = 5
SCALE = 0.5


class TinyCrowdEnv(gym.Env):
    """Contract-shaped toy task: reach a goal with a biased base controller; static pedestrians as distractors."""

    def __init__(self, max_humans: int = MAX_HUMANS) -> None:
        super().__init__()
        self.max_humans = max_humans
        self.observation_space = spaces.Dict(
            {
                "robot": spaces.Box(-np.inf, np.inf, (5,), np.float32),
                "humans": spaces.Box(-np.inf, np.inf, (max_humans, 4), np.float32),
                "mask": spaces.Box(0.0, 1.0, (max_humans,), np.float32),
                "base_action": spaces.Box(-1.0, 1.0, (2,), np.float32),
            }
        )
        self.action_space = spaces.Box(-SCALE, SCALE, (2,), np.float32)
        self._goal = np.zeros(2)
        self._humans = np.zeros((0, 2))
        self._t = 0

    def _base(self) -> np.ndarray:
        d = self._goal
        ang = np.arctan2(d[1], d[0]) + 0.6  # biased towards the left
        return np.array([np.cos(ang), np.sin(ang)], dtype=np.float32)

    def _obs(self) -> dict[str, np.ndarray]:
        humans = np.zeros((self.max_humans, 4), np.float32)
        mask = np.zeros(self.max_humans, np.float32)
        n = len(self._humans)
        humans[:n, :2] = self._humans
        mask[:n] = 1.0
        g = self._goal
        robot = np.array([g[0], g[1], np.arctan2(g[1], g[0]), 0.0, 0.0], np.float32)
        return {"robot": robot, "humans": humans, "mask": mask, "base_action": self._base()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        ang = self.np_random.uniform(-np.pi, np.pi)
        self._goal = 4.0 * np.array([np.cos(ang), np.sin(ang)])
        self._humans = self.np_random.uniform(-4, 4, (int(self.np_random.integers(0, self.max_humans + 1)), 2))
        self._t = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]:
        u = self._base() + np.clip(action, -SCALE, SCALE)
        u = u / max(1.0, float(np.linalg.norm(u)))
        before = np.linalg.norm(self._goal)
        self._goal = self._goal - 0.25 * u
        self._humans = self._humans - 0.25 * u
        self._t += 1
        after = np.linalg.norm(self._goal)
        done = bool(after < 0.3)
        return self._obs(), float(before - after) + (1.0 if done else 0.0), done, self._t >= 30, {}


POLICY_KWARGS: dict[str, Any] = {
    "features_extractor_class": GATv2Extractor,
    "features_extractor_kwargs": {"hidden_dim": 16},
    "net_arch": [32, 32],
}
SMALL: dict[type[BaseAlgorithm], dict[str, Any]] = {
    SAC: {"learning_starts": 50, "batch_size": 32, "buffer_size": 1000},
    TD3: {"learning_starts": 50, "batch_size": 32, "buffer_size": 1000},
    PPO: {"n_steps": 64, "batch_size": 32, "n_epochs": 2},
}
RESIDUAL_POLICIES = {SAC: ResidualSACPolicy, TD3: ResidualTD3Policy, PPO: ResidualActorCriticPolicy}


def _mean_layer(model: BaseAlgorithm) -> torch.nn.Linear:
    policy: Any = model.policy
    if isinstance(model, PPO):
        return policy.action_net
    return last_linear(policy.actor.mu)


def _observations(env: gym.Env, n: int = 40) -> dict[str, np.ndarray]:
    """A batch of observations from random episodes (various crowd sizes, including none)."""
    rows = []
    for seed in range(n):
        obs, _ = env.reset(seed=seed)
        rows.append(obs)
    rows[0]["mask"][:] = 0.0  # make sure an empty crowd is in the batch
    rows[0]["humans"][:] = 0.0
    return {k: np.stack([r[k] for r in rows]) for k in rows[0]}


def _build(algo: type[BaseAlgorithm], how: str, env: gym.Env, seed: int = 0) -> BaseAlgorithm:
    policy = RESIDUAL_POLICIES[algo] if how == "class" else "MultiInputPolicy"
    model = algo(policy, env, policy_kwargs=dict(POLICY_KWARGS), seed=seed, device="cpu", **SMALL[algo])  # type: ignore[arg-type]
    if how == "function":
        zero_init_residual(model)
    return model


@pytest.mark.parametrize("how", ["class", "function"])
@pytest.mark.parametrize("algo", [SAC, TD3, PPO], ids=lambda a: a.__name__)
def test_zero_residual_at_init(algo: type[BaseAlgorithm], how: str) -> None:
    torch.set_num_threads(1)
    env = TinyCrowdEnv()
    model = _build(algo, how, env)
    layer = _mean_layer(model)
    assert torch.count_nonzero(layer.weight) == 0 and torch.count_nonzero(layer.bias) == 0
    if algo is TD3:
        td3_policy: Any = model.policy
        target = last_linear(td3_policy.actor_target.mu)
        assert torch.count_nonzero(target.weight) == 0
    obs = _observations(env)
    actions, _ = model.predict(obs, deterministic=True)
    assert actions.shape == (40, 2)
    assert np.array_equal(actions, np.zeros_like(actions))  # exactly zero, not just small


def test_stock_policy_is_not_zero() -> None:
    """Control: without the residual start the untrained residual is not zero."""
    env = TinyCrowdEnv()
    model = SAC("MultiInputPolicy", env, policy_kwargs=dict(POLICY_KWARGS), seed=0, device="cpu", **SMALL[SAC])
    actions, _ = model.predict(_observations(env), deterministic=True)
    assert np.abs(actions).max() > 1e-3


@pytest.mark.parametrize("algo", [SAC, TD3, PPO], ids=lambda a: a.__name__)
def test_gradients_reach_the_zeroed_layer(algo: type[BaseAlgorithm]) -> None:
    """A few hundred steps: the zeroed mean layer is not stuck at zero (gradients reach it) and the residual
    moves away from zero. A check of the gradient path, not of learning (see test_sac1_td3_1.py's Pendulum tests)."""
    torch.set_num_threads(1)
    env = TinyCrowdEnv()
    model = _build(algo, "class", env, seed=1)
    model.learn(300)
    layer = _mean_layer(model)
    assert torch.isfinite(layer.weight).all()
    assert layer.weight.abs().max() > 1e-4
    actions, _ = model.predict(_observations(env), deterministic=True)
    assert np.isfinite(actions).all() and np.abs(actions).max() > 1e-4


def test_save_load_keeps_trained_weights(tmp_path: Any) -> None:
    """load() rebuilds the policy (which zero-initialises) and then loads the saved weights over it."""
    env = TinyCrowdEnv()
    model = _build(SAC, "class", env, seed=2)
    model.learn(120)
    obs = _observations(env, 8)
    before, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "sac")
    loaded = SAC.load(tmp_path / "sac", env=env, device="cpu")
    after, _ = loaded.predict(obs, deterministic=True)
    assert np.abs(before).max() > 0 and np.array_equal(before, after)


def test_log_std_init_option() -> None:
    env = TinyCrowdEnv()
    sac = _build(SAC, "class", env)
    zero_init_residual(sac, log_std_init=-2.0)
    sac_policy: Any = sac.policy
    log_std = sac_policy.actor.log_std
    assert torch.count_nonzero(log_std.weight) == 0 and torch.all(log_std.bias == -2.0)
    ppo = _build(PPO, "class", env)
    zero_init_residual(ppo, log_std_init=-1.5)
    ppo_policy: Any = ppo.policy
    assert torch.all(ppo_policy.log_std == -1.5)


def test_bad_model() -> None:
    with pytest.raises(ValueError, match="supports"):
        zero_init_residual(torch.nn.Linear(2, 2))
    with pytest.raises(ValueError, match="Linear"):
        last_linear(torch.nn.Tanh())


def test_crowd_nav_env_drives_like_its_base() -> None:
    """With the real CrowdNavEnv and ResidualActionWrapper: executed action == base action at init."""
    torch.set_num_threads(1)
    env = ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), base_policy="sfm", residual_scale=SCALE)
    for algo in (SAC, TD3, PPO):
        model = _build(algo, "class", env)
        obs, _ = env.reset(seed=3)
        for _ in range(10):
            action, _ = model.predict(obs, deterministic=True)
            assert np.array_equal(action, np.zeros(2, np.float32))
            obs, _, terminated, truncated, info = env.step(action)
            assert np.array_equal(info["executed_action"], info["base_action"])
            if terminated or truncated:
                obs, _ = env.reset()
