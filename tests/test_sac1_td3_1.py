"""SAC1 and TD3_1: buffer of one, each update on exactly the latest transition, save/load, determinism, errors."""

import copy
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium.wrappers import TimeLimit
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.noise import NormalActionNoise

from sb3_irrl.algorithms.sac1 import SAC1
from sb3_irrl.algorithms.sac1 import GNNPolicy as SAC1GNNPolicy
from sb3_irrl.algorithms.td3_1 import TD3_1
from sb3_irrl.algorithms.td3_1 import GNNPolicy as TD3_1GNNPolicy

th.set_num_threads(1)

ALGOS = [SAC1, TD3_1]


def tiny() -> dict[str, Any]:
    return {"net_arch": [16, 16]}  # a fresh dict: SB3 adds keys to policy_kwargs


class ToyEnv(gym.Env):
    """Random walk that terminates at random times (success-like); truncations come from a TimeLimit."""

    def __init__(self, dict_obs: bool = False, terminate_prob: float = 0.15) -> None:
        box = gym.spaces.Box(-10.0, 10.0, (3,), np.float32)
        self.dict_obs = dict_obs
        self.observation_space: gym.spaces.Space = (
            gym.spaces.Dict({"a": box, "b": gym.spaces.Box(-1.0, 1.0, (2,), np.float32)}) if dict_obs else box
        )
        self.action_space = gym.spaces.Box(np.array([-2.0, -0.5], np.float32), np.array([2.0, 0.5], np.float32))
        self.terminate_prob = terminate_prob
        self.state = np.zeros(3)

    def _obs(self) -> Any:
        obs = self.state.astype(np.float32)
        if self.dict_obs:
            return {"a": obs, "b": np.tanh(obs[:2]).astype(np.float32)}
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        self.state = self.np_random.uniform(-1.0, 1.0, 3)
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict]:
        self.state = np.clip(self.state + 0.1 * np.array([action[0], action[1], 1.0]), -10, 10)
        reward = float(-np.sum(self.state[:2] ** 2))
        terminated = bool(self.np_random.random() < self.terminate_prob)
        return self._obs(), reward, terminated, False, {}


def make_toy(dict_obs: bool = False, max_steps: int = 6) -> gym.Env:
    return TimeLimit(ToyEnv(dict_obs), max_episode_steps=max_steps)


def make_crowd() -> gym.Env:
    from sb3_irrl.controllers import SocialForcePolicy
    from sb3_irrl.envs import CrowdNavEnv
    from sb3_irrl.wrappers import ResidualActionWrapper

    return ResidualActionWrapper(CrowdNavEnv(human_policy="sfm"), SocialForcePolicy())


def params_of(model: Any) -> dict[str, th.Tensor]:
    state = {f"policy.{k}": v.clone() for k, v in model.policy.state_dict().items()}
    if getattr(model, "log_ent_coef", None) is not None:
        state["log_ent_coef"] = model.log_ent_coef.detach().clone()
    return state


def assert_same_params(first: dict[str, th.Tensor], second: dict[str, th.Tensor]) -> None:
    assert first.keys() == second.keys()
    for key in first:
        assert th.equal(first[key], second[key]), key


# ---------------------------------------------------------------------------------------------------- settings
@pytest.mark.parametrize("algo", ALGOS)
def test_fixed_incremental_settings(algo: Any) -> None:
    model = algo("MlpPolicy", "Pendulum-v1", seed=0, policy_kwargs=tiny())
    assert (model.buffer_size, model.batch_size, model.learning_starts, model.gradient_steps) == (1, 1, 0, 1)
    assert model.train_freq.frequency == 1 and model.train_freq.unit.value == "step"
    assert model.replay_buffer.buffer_size == 1
    assert model.tau == 0.005 and model.gamma == 0.99
    assert len(model.critic.q_networks) == 2 and model.critic_target is not None  # twin critics and targets kept
    for fixed in ("buffer_size", "batch_size", "learning_starts", "train_freq", "gradient_steps"):
        with pytest.raises(TypeError):
            algo("MlpPolicy", "Pendulum-v1", **{fixed: 2})


def test_sac1_defaults() -> None:
    model = SAC1("MlpPolicy", "Pendulum-v1", seed=0, policy_kwargs=tiny())
    assert model.log_ent_coef is not None
    assert float(th.exp(model.log_ent_coef.detach())) == pytest.approx(0.1)
    assert model.ent_coef_optimizer is not None
    assert model.ent_coef_optimizer.param_groups[0]["betas"] == (0.5, 0.999)
    assert model.ent_coef_optimizer.param_groups[0]["params"][0] is model.log_ent_coef


def test_td3_1_default_noise() -> None:
    model = TD3_1("MlpPolicy", "Pendulum-v1", seed=0, policy_kwargs=tiny())
    assert isinstance(model.action_noise, NormalActionNoise)
    np.testing.assert_array_equal(model.action_noise._sigma, [0.1])
    noise = NormalActionNoise(np.zeros(1), np.ones(1) * 0.3)
    assert TD3_1("MlpPolicy", "Pendulum-v1", action_noise=noise).action_noise is noise
    assert TD3_1("MlpPolicy", "Pendulum-v1", exploration_noise_std=0.0).action_noise is None
    with pytest.raises(ValueError, match="exploration_noise_std"):
        TD3_1("MlpPolicy", "Pendulum-v1", exploration_noise_std=-0.1)


# --------------------------------------------------------------------------------------- latest transition only
class StepRecorder(BaseCallback):
    """Records what the env step produced, before SB3 stores it (``on_step`` runs before ``_store_transition``)."""

    def __init__(self) -> None:
        super().__init__()
        self.steps: list[dict[str, Any]] = []

    def _on_step(self) -> bool:
        done = bool(self.locals["dones"][0])
        info = self.locals["infos"][0]
        next_obs = info["terminal_observation"] if done else self.locals["new_obs"]
        self.steps.append(
            {
                "obs": copy.deepcopy(self.model._last_obs),
                "action": self.locals["buffer_actions"].copy(),
                "reward": float(self.locals["rewards"][0]),
                "next_obs": copy.deepcopy(next_obs),
                "terminated": done and not info.get("TimeLimit.truncated", False),
                "truncated": bool(info.get("TimeLimit.truncated", False)),
            }
        )
        return True


def _flat(obs: Any) -> np.ndarray:
    if isinstance(obs, dict):
        return np.concatenate([np.asarray(obs[k], np.float32).ravel() for k in sorted(obs)])
    return np.asarray(obs, np.float32).ravel()


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("dict_obs", [False, True])
def test_each_update_uses_exactly_the_latest_transition(algo: Any, dict_obs: bool) -> None:
    policy = "MultiInputPolicy" if dict_obs else "MlpPolicy"
    model = algo(policy, make_toy(dict_obs), seed=3, policy_kwargs=tiny())
    samples: list[Any] = []
    original_sample = model.replay_buffer.sample

    def spy(batch_size: int, env: Any = None) -> Any:
        data = original_sample(batch_size, env)
        samples.append(data)
        return data

    model.replay_buffer.sample = spy  # type: ignore[method-assign]
    recorder = StepRecorder()
    n_steps = 120
    model.learn(n_steps, callback=recorder)

    assert len(samples) == len(recorder.steps) == n_steps == model._n_updates
    n_terminated = sum(step["terminated"] for step in recorder.steps)
    n_truncated = sum(step["truncated"] for step in recorder.steps)
    assert n_terminated >= 5 and n_truncated >= 5  # both kinds of episode end are covered
    for step, data in zip(recorder.steps, samples):
        obs = data.observations
        next_obs = data.next_observations
        if dict_obs:
            obs = {k: v.numpy() for k, v in obs.items()}
            next_obs = {k: v.numpy() for k, v in next_obs.items()}
        else:
            obs, next_obs = obs.numpy(), next_obs.numpy()
        np.testing.assert_array_equal(_flat(obs), _flat(step["obs"]))
        np.testing.assert_array_equal(_flat(next_obs), _flat(step["next_obs"]))
        np.testing.assert_array_equal(data.actions.numpy().ravel(), step["action"].ravel())
        assert float(data.rewards) == pytest.approx(step["reward"], rel=1e-6)
        # only a true termination masks the bootstrap; a time-out does not
        assert float(data.dones) == float(step["terminated"])


# ------------------------------------------------------------------------------------------------ short runs
@pytest.mark.parametrize("algo", ALGOS)
def test_pendulum_short_run(algo: Any) -> None:
    model = algo("MlpPolicy", "Pendulum-v1", seed=0, policy_kwargs=tiny())
    before = params_of(model)
    model.learn(250)
    assert model.num_timesteps == 250 and model._n_updates == 250
    after = params_of(model)
    assert all(th.isfinite(v).all() for v in after.values())
    assert any(not th.equal(before[k], after[k]) for k in before)
    assert len(model.ep_info_buffer) == 1  # one complete 200-step episode


@pytest.mark.parametrize("algo, gnn_policy", [(SAC1, SAC1GNNPolicy), (TD3_1, TD3_1GNNPolicy)])
def test_crowd_env_gnn_policy(algo: Any, gnn_policy: Any) -> None:
    from sb3_irrl.policies import GATv2Extractor

    model = algo(
        "GNNPolicy",
        make_crowd(),
        seed=0,
        policy_kwargs={"net_arch": [32, 32], "features_extractor_kwargs": {"hidden_dim": 16}},
    )
    assert isinstance(model.policy, gnn_policy)
    assert isinstance(model.actor.features_extractor, GATv2Extractor)
    assert model.actor.features_extractor.include_base_action
    assert model.actor.features_extractor.features_dim == 16 + 2
    obs = model.env.reset()
    residual, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(residual, np.zeros((1, 2)))  # starts at the base controller
    model.learn(60)
    assert model._n_updates == 60
    assert all(th.isfinite(p).all() for p in model.policy.parameters())
    residual, _ = model.predict(model.env.reset(), deterministic=True)
    assert np.abs(residual).max() > 0  # gradients reach the zeroed mean layer (learning: the Pendulum tests)


# --------------------------------------------------------------------------------------- save / load / seeds
@pytest.mark.parametrize("algo", ALGOS)
def test_save_load_predictions_and_continued_learning(algo: Any, tmp_path: Path) -> None:
    model = algo("MlpPolicy", "Pendulum-v1", seed=1, policy_kwargs=tiny())
    model.learn(130)  # mid-episode
    path = tmp_path / "model.zip"
    model.save(path)
    env_copy = copy.deepcopy(model.env)
    rng_state = (th.get_rng_state(), np.random.get_state())

    loaded = algo.load(path, env=env_copy, force_reset=False)
    assert type(loaded) is algo
    assert_same_params(params_of(model), params_of(loaded))
    obs = np.random.default_rng(0).uniform(-1, 1, (20, 3)).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    for name in ("actor.optimizer", "critic.optimizer"):
        first, second = model, loaded
        for part in name.split("."):
            first, second = getattr(first, part), getattr(second, part)
        for a, b in zip(first.state_dict()["state"].values(), second.state_dict()["state"].values()):
            assert all(th.equal(a[k], b[k]) for k in a)
    if algo is SAC1:
        assert loaded.ent_coef_optimizer.param_groups[0]["betas"] == (0.5, 0.999)
        assert float(loaded.ent_coef_optimizer.state_dict()["state"][0]["step"]) == 130

    th.set_rng_state(rng_state[0])
    np.random.set_state(rng_state[1])
    model.learn(100, reset_num_timesteps=False)
    th.set_rng_state(rng_state[0])
    np.random.set_state(rng_state[1])
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded.num_timesteps == model.num_timesteps == 230
    assert_same_params(params_of(model), params_of(loaded))


# -------------------------------------------------------------------------------------------------- logging
class Capture(KVWriter):
    def __init__(self) -> None:
        self.dumps: list[tuple[dict[str, Any], dict[str, Any]]] = []

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0) -> None:
        self.dumps.append((dict(key_values), dict(key_excluded)))


@pytest.mark.parametrize("algo, base", [(SAC1, SAC), (TD3_1, TD3)])
def test_logged_losses_are_means_over_updates(algo: Any, base: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    per_update: list[dict[str, float]] = []
    original_train = base.train

    def recording_train(self: Any, gradient_steps: int, batch_size: int = 1) -> None:
        original_train(self, gradient_steps, batch_size)
        keys = ("train/actor_loss", "train/critic_loss", "train/ent_coef")
        per_update.append({k: float(self.logger.name_to_value[k]) for k in keys if k in self.logger.name_to_value})

    monkeypatch.setattr(base, "train", recording_train)
    model = algo("MlpPolicy", make_toy(max_steps=10), seed=0, policy_kwargs=tiny())
    capture = Capture()
    model.set_logger(Logger(folder=None, output_formats=[capture]))
    model.learn(200, log_interval=2)
    assert len(capture.dumps) >= 3
    expected_keys = {"train/actor_loss", "train/critic_loss", "train/n_updates"} | (
        {"train/ent_coef"} if algo is SAC1 else set()
    )
    values, excluded = capture.dumps[-1]
    assert expected_keys <= values.keys()
    assert "tensorboard" in (excluded["train/n_updates"] or ())  # as SB3 and IRRL
    # the dumped critic loss is the mean of the updates since the previous dump
    n_previous = int(capture.dumps[-2][0]["train/n_updates"])
    n_last = int(values["train/n_updates"])
    losses = [u["train/critic_loss"] for u in per_update[n_previous:n_last]]
    assert values["train/critic_loss"] == pytest.approx(np.mean(losses), rel=1e-9)
    assert np.std(losses) > 0  # a last-value log would differ from the mean


# --------------------------------------------------------------------------------------------------- errors
@pytest.mark.parametrize("algo", ALGOS)
def test_clear_errors(algo: Any) -> None:
    with pytest.raises(ValueError, match="Box"):
        algo("MlpPolicy", "CartPole-v1")
    with pytest.raises(ValueError, match="exactly one environment"):
        algo("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=2))
    model = algo("MlpPolicy", "Pendulum-v1", policy_kwargs=tiny())
    with pytest.raises((ValueError, AssertionError)):
        model.set_env(make_vec_env("Pendulum-v1", n_envs=2))
    with pytest.raises(ValueError, match="Policy GNN unknown"):
        algo("GNN", "Pendulum-v1")
    with pytest.raises(ValueError, match="Dict"):
        algo("GNNPolicy", "Pendulum-v1")
