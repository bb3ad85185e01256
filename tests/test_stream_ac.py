"""StreamAC and ObGD: the optimizer against its formula, the update and the stream against the reference's
definitions, save/load with traces and statistics, determinism, logging, errors, short runs."""

import copy
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import KVWriter, Logger
from torch import nn
from torch.distributions import Normal

from sb3_irrl.algorithms.stream_ac import GNNPolicy, MlpPolicy, MultiInputPolicy, StreamAC
from sb3_irrl.algorithms.stream_ac.normalization import ObservationNormalizer, RewardScaler
from sb3_irrl.algorithms.stream_ac.policies import sparse_init_
from sb3_irrl.common.obgd import ObGD

th.set_num_threads(1)


def tiny(**kwargs: Any) -> dict[str, Any]:
    return dict(net_arch=[16, 16], **kwargs)


class ToyEnv(gym.Env):
    """Random walk that terminates at random times; truncations come from a TimeLimit."""

    def __init__(self, dict_obs: bool = False, terminate_prob: float = 0.15) -> None:
        box = gym.spaces.Box(-10.0, 10.0, (3,), np.float32)
        self.dict_obs = dict_obs
        self.observation_space: gym.spaces.Space = (
            gym.spaces.Dict({"a": box, "mask": gym.spaces.Box(0.0, 1.0, (2,), np.float32)}) if dict_obs else box
        )
        self.action_space = gym.spaces.Box(np.array([-2.0, -0.5], np.float32), np.array([2.0, 0.5], np.float32))
        self.terminate_prob = terminate_prob
        self.state = np.zeros(3)

    def _obs(self) -> Any:
        obs = self.state.astype(np.float32)
        if self.dict_obs:
            return {"a": obs, "mask": np.array([1.0, 0.0], np.float32)}
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        self.state = self.np_random.uniform(-1.0, 1.0, 3) * np.array([1.0, 5.0, 0.1]) + np.array([0.0, 3.0, 0.0])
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


def full_state(model: StreamAC) -> dict[str, th.Tensor]:
    """Every tensor the learner depends on: parameters, normaliser buffers, traces, reward statistics."""
    state = {f"policy.{k}": v.clone() for k, v in model.policy.state_dict().items()}
    state["reward_scaler"] = model.reward_scaler.state_dict()["statistics"].clone()
    for name in ("actor_optimizer", "critic_optimizer"):
        for index, param_state in getattr(model, name).state_dict()["state"].items():
            state[f"{name}.{index}"] = param_state["eligibility_trace"].clone()
    return state


def assert_same_state(first: dict[str, th.Tensor], second: dict[str, th.Tensor]) -> None:
    assert first.keys() == second.keys()
    for key in first:
        assert th.equal(first[key], second[key]), key


# ------------------------------------------------------------------------------------------------------ ObGD
def test_obgd_one_step_by_hand_without_and_with_the_bound() -> None:
    w1 = nn.Parameter(th.tensor([1.0, -2.0]))
    w2 = nn.Parameter(th.tensor([[0.5]]))
    optimizer = ObGD([w1, w2], lr=1.0, gamma=0.9, trace_lambda=0.5, kappa=2.0)

    # step 1: z = g, M = max(|0.5|, 1) * 1 * 2 * ||z||_1 = 2 * 0.35 = 0.7 <= 1 -> step size = lr = 1
    w1.grad, w2.grad = th.tensor([0.1, -0.2]), th.tensor([[0.05]])
    step = optimizer.step(0.5)
    assert step == 1.0
    th.testing.assert_close(w1.detach(), th.tensor([1.0 - 0.5 * 0.1, -2.0 + 0.5 * 0.2]))
    th.testing.assert_close(w2.detach(), th.tensor([[0.5 - 0.5 * 0.05]]))

    # step 2: z = 0.45 z + g = [1.045, 1.91, -2.9775], ||z||_1 = 5.9325, delta = -2
    # M = max(2, 1) * 1 * 2 * 5.9325 = 23.73 > 1 -> step size = 1 / 23.73
    w1.grad, w2.grad = th.tensor([1.0, 2.0]), th.tensor([[-3.0]])
    step = optimizer.step(-2.0)
    assert step == pytest.approx(1.0 / 23.73, rel=1e-6)
    z1, z2 = th.tensor([1.045, 1.91]), th.tensor([[-2.9775]])
    th.testing.assert_close(w1.detach(), th.tensor([0.95, -1.9]) + 2.0 / 23.73 * z1)
    th.testing.assert_close(w2.detach(), th.tensor([[0.475]]) + 2.0 / 23.73 * z2)
    th.testing.assert_close(optimizer.state[w1]["eligibility_trace"], z1)

    # reset at the end of an episode: the step uses the trace, then it is zeroed
    w1.grad, w2.grad = None, None  # no gradient: the trace only decays
    before = w1.detach().clone()
    optimizer.step(0.1, reset=True)
    # z = 0.45 z, M = max(0.1, 1) * 1 * 2 * (0.45 * 5.9325) = 5.339 > 1
    th.testing.assert_close(w1.detach(), before - 0.1 / (2 * 0.45 * 5.9325) * 0.45 * z1)
    assert all(float(s["eligibility_trace"].abs().sum()) == 0.0 for s in optimizer.state.values())


def test_obgd_bound_with_a_small_learning_rate() -> None:
    # M = max(|delta|, 1) * lr * kappa * ||z||_1; the step is lr / M when M > 1: 1 / (max(|delta|,1) kappa ||z||_1)
    w = nn.Parameter(th.zeros(3))
    optimizer = ObGD([w], lr=0.5, gamma=0.99, trace_lambda=0.8, kappa=3.0)
    w.grad = th.tensor([1.0, -1.0, 2.0])
    step = optimizer.step(0.25)
    m = 1.0 * 0.5 * 3.0 * 4.0
    assert step == pytest.approx(0.5 / m)
    th.testing.assert_close(w.detach(), -(0.5 / m) * 0.25 * th.tensor([1.0, -1.0, 2.0]))
    # bound inactive: M = 0.5 * 3 * 0.1 = 0.15
    w2 = nn.Parameter(th.zeros(1))
    optimizer2 = ObGD([w2], lr=0.5, kappa=3.0)
    w2.grad = th.tensor([0.1])
    assert optimizer2.step(-0.5) == 0.5
    th.testing.assert_close(w2.detach(), th.tensor([0.5 * 0.5 * 0.1]))


def test_obgd_parameter_groups_and_state_dict_carry_traces() -> None:
    a, b = nn.Parameter(th.ones(2)), nn.Parameter(th.ones(1))
    optimizer = ObGD([{"params": [a], "lr": 1.0}, {"params": [b], "lr": 0.1}], gamma=1.0, trace_lambda=1.0, kappa=1.0)
    a.grad, b.grad = th.tensor([1.0, 1.0]), th.tensor([10.0])
    optimizer.step(1.0)
    m = 1.0 * 2.0 + 0.1 * 10.0  # sum over groups of lr * kappa * ||z||_1 = 3 > 1
    th.testing.assert_close(a.detach(), th.ones(2) - (1.0 / m) * th.tensor([1.0, 1.0]))
    th.testing.assert_close(b.detach(), th.ones(1) - (0.1 / m) * th.tensor([10.0]))

    clone_a, clone_b = nn.Parameter(a.detach().clone()), nn.Parameter(b.detach().clone())
    clone = ObGD([{"params": [clone_a], "lr": 1.0}, {"params": [clone_b], "lr": 0.1}])
    clone.load_state_dict(copy.deepcopy(optimizer.state_dict()))
    th.testing.assert_close(clone.state[clone_a]["eligibility_trace"], th.tensor([1.0, 1.0]))
    for params, opt in (((a, b), optimizer), ((clone_a, clone_b), clone)):
        params[0].grad, params[1].grad = th.tensor([0.5, -0.5]), th.tensor([2.0])
        opt.step(-0.3)
    assert th.equal(a, clone_a) and th.equal(b, clone_b)


def test_obgd_rejects_bad_input() -> None:
    w = nn.Parameter(th.zeros(1))
    for kwargs in ({"lr": -1.0}, {"gamma": 1.5}, {"trace_lambda": -0.1}, {"kappa": 0.0}):
        with pytest.raises(ValueError, match="ObGD"):
            ObGD([w], **kwargs)
    w.grad = th.ones(1)
    with pytest.raises(ValueError, match="finite"):
        ObGD([w]).step(float("nan"))


# ------------------------------------------------------------------------------------ init, nets, statistics
def test_sparse_init_and_network_shape() -> None:
    th.manual_seed(0)
    layer = sparse_init_(nn.Linear(20, 7), 0.9)
    assert th.equal(layer.bias.detach(), th.zeros(7))
    zeros_per_row = (layer.weight == 0).sum(dim=1)
    assert (zeros_per_row == math.ceil(0.9 * 20)).all()  # 18, the reference's ceil
    assert float(layer.weight.detach().abs().max()) <= 1 / math.sqrt(20)

    model = StreamAC("MlpPolicy", "Pendulum-v1", seed=0)
    policy = model.policy
    assert isinstance(policy, MlpPolicy)
    linears = [m for m in policy.actor_net if isinstance(m, nn.Linear)]
    norms = [m for m in policy.actor_net if isinstance(m, nn.LayerNorm)]
    assert [m.out_features for m in linears] == [128, 128]
    assert len(norms) == 2 and not any(m.elementwise_affine for m in norms)
    assert all(
        isinstance(m, nn.LeakyReLU) and m.negative_slope == 0.01
        for m in policy.actor_net
        if not isinstance(m, (nn.Linear, nn.LayerNorm))
    )
    for layer in (*linears, policy.mu, policy.std_head, policy.value_head):
        assert int((layer.weight == 0).sum(dim=1).min()) == math.ceil(0.9 * layer.in_features)
    assert not (set(map(id, policy.actor_parameters())) & set(map(id, policy.critic_parameters())))
    assert model.actor_optimizer.defaults["kappa"] == 3.0 and model.critic_optimizer.defaults["kappa"] == 2.0
    for opt in (model.actor_optimizer, model.critic_optimizer):
        assert (opt.defaults["lr"], opt.defaults["gamma"], opt.defaults["trace_lambda"]) == (1.0, 0.99, 0.8)
    assert model.ent_coef == 0.01


def test_welford_normalizer_and_reward_scaler_match_their_definitions() -> None:
    rng = np.random.default_rng(0)
    samples = rng.normal(3.0, 2.0, (50, 4))
    normalizer = ObservationNormalizer(gym.spaces.Box(-np.inf, np.inf, (4,)), epsilon=1e-8)
    for i, sample in enumerate(samples):
        out = normalizer(th.as_tensor(sample[None], dtype=th.float32), update=True)
        seen = samples[: i + 1].astype(np.float32).astype(np.float64)
        var = seen.var(axis=0, ddof=1) if i > 0 else np.ones(4)
        expected = (seen[-1] - seen.mean(axis=0)) / np.sqrt(var + 1e-8)
        np.testing.assert_allclose(out.numpy()[0], expected, rtol=1e-5, atol=1e-6)

    # the learning loop's NumPy path (with update) and predict()'s torch path agree
    probe = rng.normal(size=(2, 4)).astype(np.float32)
    np.testing.assert_allclose(normalizer.normalize_numpy(probe), normalizer(th.as_tensor(probe)).numpy(), rtol=1e-6)
    twin = copy.deepcopy(normalizer)
    np.testing.assert_allclose(
        twin.normalize_numpy(probe[:1], update=True), normalizer(th.as_tensor(probe[:1]), update=True).numpy(), rtol=1e-6
    )

    scaler = RewardScaler(gamma=0.9)
    rewards, dones = rng.normal(size=40), rng.random(40) < 0.2
    trace, traces = 0.0, []
    for reward, done in zip(rewards, dones):
        trace = trace * 0.9 * (1 - done) + reward
        traces.append(trace)
        var = np.var(traces, ddof=1) if len(traces) > 1 else 1.0
        assert scaler(reward, bool(done)) == pytest.approx(reward / np.sqrt(var + 1e-8), rel=1e-9)

    space = gym.spaces.Dict({"x": gym.spaces.Box(-1, 1, (2,)), "mask": gym.spaces.Box(0, 1, (3,))})
    assert ObservationNormalizer(space).keys == ["x"]
    assert ObservationNormalizer(space, norm_obs_keys=["mask"]).keys == ["mask"]
    assert ObservationNormalizer(space, enabled=False).keys == []
    with pytest.raises(ValueError, match="not a key"):
        ObservationNormalizer(space, norm_obs_keys=["y"])
    with pytest.raises(ValueError, match="Dict"):
        ObservationNormalizer(gym.spaces.Box(-1, 1, (2,)), norm_obs_keys=["x"])


# ------------------------------------------------------------------------------- one update, by definition
def test_update_matches_the_stream_ac_equations() -> None:
    model = StreamAC("MlpPolicy", make_toy(), seed=0, policy_kwargs=tiny(), gamma=0.9, trace_lambda=0.7, ent_coef=0.05)
    policy = model.policy
    actor_params, critic_params = policy.actor_parameters(), policy.critic_parameters()
    gl = 0.9 * 0.7
    traces_actor = [th.zeros_like(p) for p in actor_params]
    traces_critic = [th.zeros_like(p) for p in critic_params]
    rng = np.random.default_rng(1)
    for step in range(3):
        s = th.as_tensor(rng.normal(size=(1, 3)), dtype=th.float32)
        s_next = th.as_tensor(rng.normal(size=(1, 3)), dtype=th.float32)
        reward, bootstrap, reset = float(rng.normal()), step != 1, step == 2
        # independent computation on a copy (torch.distributions, separate passes)
        twin = copy.deepcopy(policy)
        v_s = twin.value(s)[0, 0]
        v_next = twin.value(s_next)[0, 0].detach()
        delta = float(reward + (0.9 * v_next if bootstrap else 0.0) - v_s)
        mean, std = twin.action_dist_params(s)
        action = (mean + std * th.randn_like(mean)).detach()
        dist = Normal(mean, std)
        objective = dist.log_prob(action).sum() + 0.05 * np.sign(delta) * dist.entropy().sum()
        twin_actor, twin_critic = twin.actor_parameters(), twin.critic_parameters()
        grads_actor = th.autograd.grad(objective, twin_actor)
        grads_critic = th.autograd.grad(v_s, twin_critic, allow_unused=True)
        expected = []
        for params, traces, grads, kappa in (
            (actor_params, traces_actor, grads_actor, 3.0),
            (critic_params, traces_critic, grads_critic, 2.0),
        ):
            for i, grad in enumerate(grads):
                traces[i] = gl * traces[i] - (th.zeros_like(traces[i]) if grad is None else grad)  # loss gradient
            l1 = sum(float(z.abs().sum()) for z in traces)
            m = max(abs(delta), 1.0) * 1.0 * kappa * l1
            alpha = 1.0 / m if m > 1 else 1.0
            expected += [p.detach() - alpha * delta * z for p, z in zip(params, traces)]
            if reset:
                traces[:] = [th.zeros_like(z) for z in traces]

        mean, std = policy.action_dist_params(s)
        model._update(s, mean, std, action, reward, s_next, bootstrap, reset)
        for param, value in zip(actor_params + critic_params, expected):
            th.testing.assert_close(param.detach(), value, rtol=1e-5, atol=1e-6)
    assert model._n_updates == 3


# ------------------------------------------------------------------- the stream: normalisation, ends, clipping
class RefSampleMeanStd:
    """The reference's ``SampleMeanStd`` (numpy, float64)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.mean: Any = np.zeros(shape)
        self.var: Any = np.ones(shape)
        self.p: Any = np.ones(shape)
        self.count = 0

    def update(self, x: Any) -> None:
        if self.count == 0:
            self.mean, self.p = x, np.zeros_like(x)
        count = self.count + 1
        mean = self.mean + (x - self.mean) / count
        self.p = self.p + (x - self.mean) * (x - mean)
        self.var = 1 if count < 2 else self.p / (count - 1)
        self.mean, self.count = mean, count

    def normalize(self, x: np.ndarray) -> np.ndarray:
        self.update(x)
        return (x - self.mean) / np.sqrt(self.var + 1e-8)


class StreamRecorder(BaseCallback):
    def __init__(self) -> None:
        super().__init__()
        self.first_obs: Any = None
        self.steps: list[dict[str, Any]] = []

    def _on_training_start(self) -> None:
        self.first_obs = copy.deepcopy(self.model._last_obs)

    def _on_step(self) -> bool:
        info = self.locals["infos"][0]
        self.steps.append(
            {
                "env_action": self.locals["env_action"].copy(),
                "new_obs": copy.deepcopy(self.locals["new_obs"]),
                "reward": float(self.locals["rewards"][0]),
                "done": bool(self.locals["dones"][0]),
                "truncated": bool(info.get("TimeLimit.truncated", False)),
                "terminal": copy.deepcopy(info.get("terminal_observation")),
            }
        )
        return True


@pytest.mark.parametrize("bootstrap_on_truncation", [False, True])
def test_stream_matches_the_reference_wrappers(bootstrap_on_truncation: bool) -> None:
    model = StreamAC("MlpPolicy", make_toy(), seed=2, policy_kwargs=tiny(), bootstrap_on_truncation=bootstrap_on_truncation)
    calls: list[dict[str, Any]] = []
    original = model._update

    def spy(
        norm_obs: Any, mean: Any, std: Any, action: Any, reward: float, next_norm_obs: Any, bootstrap: bool, reset: bool
    ) -> None:
        calls.append(
            {
                "obs": norm_obs.clone(),
                "action": action.clone(),
                "reward": reward,
                "next_obs": next_norm_obs.clone(),
                "bootstrap": bootstrap,
                "reset": reset,
            }
        )
        original(norm_obs, mean, std, action, reward, next_norm_obs, bootstrap, reset)

    model._update = spy  # type: ignore[method-assign]
    recorder = StreamRecorder()
    model.learn(150, callback=recorder)
    assert len(calls) == len(recorder.steps) == 150

    obs_stats, reward_stats = RefSampleMeanStd((3,)), RefSampleMeanStd(())
    trace = 0.0
    current = obs_stats.normalize(recorder.first_obs[0].astype(np.float64))
    n_clipped = 0
    for step, call in zip(recorder.steps, calls):
        next_raw = step["terminal"] if step["done"] else step["new_obs"][0]
        expected_next = obs_stats.normalize(np.asarray(next_raw, np.float64))
        trace = trace * 0.99 * (1 - step["done"]) + step["reward"]
        reward_stats.update(np.float64(trace))
        np.testing.assert_allclose(call["obs"].numpy()[0], current, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(call["next_obs"].numpy()[0], expected_next, rtol=1e-5, atol=1e-5)
        assert call["reward"] == pytest.approx(step["reward"] / np.sqrt(reward_stats.var + 1e-8), rel=1e-9)
        assert call["reset"] == step["done"]
        assert call["bootstrap"] == (not step["done"] or (bootstrap_on_truncation and step["truncated"]))
        low, high = np.array([-2.0, -0.5]), np.array([2.0, 0.5])
        np.testing.assert_array_equal(step["env_action"][0], np.clip(call["action"].numpy()[0], low, high))
        n_clipped += int(not np.array_equal(step["env_action"][0], call["action"].numpy()[0]))
        current = obs_stats.normalize(step["new_obs"][0].astype(np.float64)) if step["done"] else expected_next
    assert sum(s["done"] and not s["truncated"] for s in recorder.steps) >= 5
    assert sum(s["truncated"] for s in recorder.steps) >= 5
    assert n_clipped > 0  # the update uses the unclipped action


def test_traces_are_zero_after_every_episode_end() -> None:
    model = StreamAC("MlpPolicy", make_toy(), seed=0, policy_kwargs=tiny())

    class Check(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.checked = 0
            self.pending = False

        def _on_step(self) -> bool:
            model_: Any = self.model
            if self.pending:  # the previous step ended an episode: its update left zero traces
                for opt in (model_.actor_optimizer, model_.critic_optimizer):
                    assert all(float(s["eligibility_trace"].abs().sum()) == 0.0 for s in opt.state.values())
                self.checked += 1
            self.pending = bool(self.locals["dones"][0])
            return True

    check = Check()
    model.learn(100, callback=check)
    assert check.checked >= 10


# -------------------------------------------------------------------------------------------- short runs
def test_pendulum_short_run_and_counters() -> None:
    model = StreamAC("MlpPolicy", "Pendulum-v1", seed=0, policy_kwargs=tiny())
    capture = Capture()
    model.set_logger(Logger(folder=None, output_formats=[capture]))
    model.learn(300, log_interval=1)
    assert model.num_timesteps == 300 and model._n_updates == 300 and model._episode_num == 1
    obs_stats: Any = model.policy.obs_normalizer.stats["obs"]
    assert float(obs_stats.count) == 1 + 300 + 1  # first, every s', reset after the end
    assert model.reward_scaler.count == 300
    assert all(th.isfinite(p).all() for p in model.policy.parameters())
    values, excluded = capture.dumps[-1]
    for key in ("train/actor_loss", "train/critic_loss", "train/ent_coef", "train/n_updates", "rollout/ep_rew_mean"):
        assert key in values
    assert values["train/n_updates"] == 200 and values["train/ent_coef"] == 0.01
    assert "tensorboard" in (excluded["train/n_updates"] or ())
    model.learn(20, reset_num_timesteps=False)
    assert model.num_timesteps == 320


class ContextualBandit(gym.Env):
    """One-step episodes: reward ``-(a - 2 x_0)^2``; the optimal action is ``2 x_0``."""

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = gym.spaces.Box(-3.0, 3.0, (1,), np.float32)
        self.x = np.zeros(2, np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-1.0, 1.0, 2).astype(np.float32)
        return self.x, {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        return self.x, float(-((action[0] - 2.0 * self.x[0]) ** 2)), True, False, {}


def test_learns_a_contextual_bandit() -> None:
    model = StreamAC("MlpPolicy", ContextualBandit(), seed=0, policy_kwargs={"net_arch": [32, 32]})
    contexts = np.array([[0.5, 0.1], [-0.5, 0.3], [0.0, -0.2]], np.float32)
    model.learn(3000)
    actions = model.predict(contexts, deterministic=True)[0].ravel()
    np.testing.assert_allclose(actions, 2.0 * contexts[:, 0], atol=0.3)  # the initial mean is 0 everywhere
    assert np.mean([info["r"] for info in model.ep_info_buffer or []]) > -0.1  # the initial policy N(0, 0.69^2): about -1.8


def test_crowd_env_gnn_policy() -> None:
    from sb3_irrl.policies import GATv2Extractor

    model = StreamAC(
        "GNNPolicy",
        make_crowd(),
        seed=0,
        policy_kwargs={"net_arch": [32, 32], "features_extractor_kwargs": {"hidden_dim": 16}},
    )
    policy = model.policy
    assert isinstance(policy, GNNPolicy)
    assert isinstance(policy.actor_features_extractor, GATv2Extractor)
    assert policy.actor_features_extractor is not policy.critic_features_extractor
    assert policy.actor_features_extractor.features_dim == 16 + 2  # crowd feature + base action
    assert policy.obs_normalizer.keys == ["base_action", "humans", "robot"]  # not the mask
    env: Any = model.env
    residual, _ = model.predict(env.reset(), deterministic=True)
    np.testing.assert_array_equal(residual, np.zeros((1, 2)))  # starts at the base controller
    model.learn(50)
    assert model._n_updates == 50
    assert all(th.isfinite(p).all() for p in policy.parameters())
    assert float(np.abs(model.predict(env.reset(), deterministic=True)[0]).max()) > 0


def test_dict_observations_and_shared_extractor() -> None:
    model = StreamAC("MultiInputPolicy", make_toy(dict_obs=True), seed=0, policy_kwargs=tiny(share_features_extractor=True))
    assert isinstance(model.policy, MultiInputPolicy)
    assert model.policy.obs_normalizer.keys == ["a"]
    model.learn(40)
    assert model._n_updates == 40


# ------------------------------------------------------------------------------------ save / load / seeds
@pytest.mark.parametrize("make_env, policy", [(lambda: "Pendulum-v1", "MlpPolicy"), (make_crowd, "GNNPolicy")])
def test_save_load_restores_everything_and_continues_identically(make_env: Any, policy: str, tmp_path: Path) -> None:
    kwargs = tiny(features_extractor_kwargs={"hidden_dim": 8}) if policy == "GNNPolicy" else tiny()
    model = StreamAC(policy, make_env(), seed=1, policy_kwargs=kwargs)
    model.learn(130)  # mid-episode: the traces are not zero
    assert any(float(s["eligibility_trace"].abs().sum()) > 0 for s in model.actor_optimizer.state.values())
    path = tmp_path / "stream_ac.zip"
    model.save(path)
    env_copy = copy.deepcopy(model.env)
    rng_state = th.get_rng_state()

    loaded = StreamAC.load(path, env=env_copy, force_reset=False)
    assert_same_state(full_state(model), full_state(loaded))
    env: Any = model.env
    obs: Any = env.reset() if policy == "GNNPolicy" else np.random.default_rng(0).uniform(-1, 1, (10, 3)).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    model.env = copy.deepcopy(env_copy)  # the reset above moved the original env

    th.set_rng_state(rng_state)
    model.learn(90, reset_num_timesteps=False)
    th.set_rng_state(rng_state)
    loaded.learn(90, reset_num_timesteps=False)
    assert loaded.num_timesteps == model.num_timesteps == 220 and loaded._n_updates == 220
    assert_same_state(full_state(model), full_state(loaded))


# ---------------------------------------------------------------------------------------- API and errors
class Capture(KVWriter):
    def __init__(self) -> None:
        self.dumps: list[tuple[dict[str, Any], dict[str, Any]]] = []

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0) -> None:
        self.dumps.append((dict(key_values), dict(key_excluded)))


def test_callback_can_stop_and_progress_bar() -> None:
    class StopAt(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps < 25

    model = StreamAC("MlpPolicy", make_toy(), seed=0, policy_kwargs=tiny())
    model.learn(100, callback=StopAt())
    assert model.num_timesteps == 25 and model._n_updates == 24
    model.learn(30, progress_bar=True)
    assert model.num_timesteps == 30


def test_clear_errors() -> None:
    with pytest.raises(ValueError, match="Box"):
        StreamAC("MlpPolicy", "CartPole-v1")
    with pytest.raises(ValueError, match="exactly one environment"):
        StreamAC("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=2))
    with pytest.raises(ValueError, match="not a key"):
        StreamAC("MultiInputPolicy", make_toy(dict_obs=True), policy_kwargs={"norm_obs_keys": ["nope"]})
    with pytest.raises(ValueError, match="Dict"):
        StreamAC("GNNPolicy", "Pendulum-v1")
    with pytest.raises(ValueError, match="kappa"):
        StreamAC("MlpPolicy", "Pendulum-v1", kappa_value=0.0)
    with pytest.raises(ValueError, match="Policy CnnPolicy unknown"):
        StreamAC("CnnPolicy", "Pendulum-v1")
