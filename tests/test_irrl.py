"""IRRL: the update against the paper's equations, termination vs truncation, save/load, determinism, API."""

import copy
import math
import os
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import torch.nn.functional as F
from conftest import assert_same_state, learner_state
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

from sb3_irrl import IRRL
from sb3_irrl.algorithms.irrl.actor_critic import QCritic, SquashedGaussianActor, clip_norm_torch, squashed_gaussian_log_prob

th.set_num_threads(1)

GAMMA = 0.9
SGD_RATES = {"learning_rate": 0.5, "actor_learning_rate": 0.25, "ent_coef_learning_rate": 0.125}


class ToyEnv(gym.Env):
    """Small continuous task with scheduled or random terminations (truncations come from TimeLimit)."""

    def __init__(
        self,
        terminate_after: int | list[int | None] | None = None,
        terminate_prob: float = 0.0,
    ):
        self.observation_space = gym.spaces.Box(-10.0, 10.0, (3,), np.float32)
        self.action_space = gym.spaces.Box(np.array([-2.0, -0.5], np.float32), np.array([2.0, 0.5], np.float32))
        self.terminate_after = terminate_after
        self.terminate_prob = terminate_prob
        self.state = np.zeros(3)
        self.t = 0
        self.total_steps = 0
        self.episodes = -1

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.state = self.np_random.uniform(-1.0, 1.0, 3)
        self.t = 0
        self.episodes += 1
        return self.state.astype(np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        action = np.asarray(action, dtype=np.float64)
        self.state = np.clip(0.8 * self.state + 0.3 * np.array([action[0], action[1], action[0] - action[1]]), -10, 10)
        self.t += 1
        self.total_steps += 1
        reward = float(-np.sum(self.state**2) + 0.1 * action[0])
        limit = self.terminate_after
        if isinstance(limit, list):
            limit = limit[self.episodes] if self.episodes < len(limit) else None
        terminated = (limit is not None and self.t >= limit) or bool(self.np_random.random() < self.terminate_prob)
        return self.state.astype(np.float32), reward, terminated, False, {}


def toy(max_steps: int = 12, **kwargs: Any) -> gym.Env:
    return TimeLimit(ToyEnv(**kwargs), max_episode_steps=max_steps)


class Recorder(BaseCallback):
    def __init__(self) -> None:
        super().__init__()
        self.rewards: list[float] = []
        self.dones: list[bool] = []
        self.timeouts: list[bool] = []

    def _on_step(self) -> bool:
        self.rewards.append(float(self.locals["rewards"][0]))
        self.dones.append(bool(self.locals["dones"][0]))
        self.timeouts.append(bool(self.locals["infos"][0].get("TimeLimit.truncated", False)))
        return True


# ------------------------------------------------------------------------------------- independent reference
def _linear(x: th.Tensor, params: dict[str, th.Tensor], name: str) -> th.Tensor:
    return x @ params[f"{name}.weight"].T + params[f"{name}.bias"]


def ref_actor(params: dict[str, th.Tensor], obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    h = F.leaky_relu(_linear(obs, params, "latent_pi.0"), 0.01)
    h = F.leaky_relu(_linear(h, params, "latent_pi.2"), 0.01)
    h = h / th.sqrt((h**2).sum())
    return _linear(h, params, "mu"), th.clamp(_linear(h, params, "log_std"), -20.0, 2.0)


def ref_log_prob(mean: th.Tensor, log_std: th.Tensor, pre_tanh: th.Tensor) -> th.Tensor:
    gauss = th.distributions.Normal(mean, log_std.exp()).log_prob(pre_tanh).sum()
    return gauss - th.log(1.0 - th.tanh(pre_tanh) ** 2).sum()


def ref_critic(params: dict[str, th.Tensor], obs: th.Tensor, action: th.Tensor) -> th.Tensor:
    h = F.leaky_relu(_linear(th.cat((obs, action), -1), params, "latent_q.0"), 0.01)
    h = F.leaky_relu(_linear(h, params, "latent_q.2"), 0.01)
    h = h / th.sqrt((h**2).sum())
    return _linear(h, params, "q").sum()


def ref_sigma(rewards: list[float], dones: list[bool], timeouts: list[bool]) -> float:
    """sigma_delta of the paper from all rewards seen so far (closed form, population variances)."""
    discounts, returns, episode_return = [], [], 0.0
    for reward, done, timeout in zip(rewards, dones, timeouts, strict=True):
        episode_return += reward
        terminated = done and not timeout
        discounts.append(0.0 if terminated else GAMMA)
        if terminated:
            returns.append(episode_return)
        if done:
            episode_return = 0.0
    if len(returns) <= 1:
        return 1.0
    return math.sqrt(np.var(rewards) + np.mean(np.square(returns)) * np.var(discounts))


def reference_gradients(
    actor_p: dict[str, th.Tensor],
    critic_p: dict[str, th.Tensor],
    log_alpha: float,
    obs: np.ndarray,
    next_obs: np.ndarray,
    noise: th.Tensor,
    next_noise: th.Tensor,
    reward: float,
    terminated: bool,
    sigma: float,
    target_entropy: float,
    residual_penalty: float = 0.0,
    residual_center: np.ndarray | None = None,
    action_gradient_coef: float = 1.0,
) -> tuple[dict[str, th.Tensor], dict[str, th.Tensor], float, np.ndarray]:
    """Algorithm 1 of the paper for one transition, in float64, written independently of the package."""
    actor_p = {k: v.detach().double().requires_grad_(True) for k, v in actor_p.items()}
    critic_p = {k: v.detach().double().requires_grad_(True) for k, v in critic_p.items()}
    s = th.as_tensor(obs, dtype=th.float64).reshape(1, -1)
    s2 = th.as_tensor(next_obs, dtype=th.float64).reshape(1, -1)
    alpha = math.exp(log_alpha)

    mean, log_std = ref_actor(actor_p, s)
    pre = mean + log_std.exp() * noise.double()
    action = th.tanh(pre)  # the executed (reparameterised) sample
    log_prob = ref_log_prob(mean, log_std, pre)
    with th.no_grad():
        mean2, log_std2 = ref_actor(actor_p, s2)
        pre2 = mean2 + log_std2.exp() * next_noise.double()
        bootstrap = ref_critic(critic_p, s2, th.tanh(pre2)) - alpha * ref_log_prob(mean2, log_std2, pre2)
    mask = 0.0 if terminated else 1.0
    delta = reward + GAMMA * mask * bootstrap - ref_critic(critic_p, s, action.detach())
    critic_loss = (delta / sigma) ** 2
    center = th.zeros(1, 2, dtype=th.float64) if residual_center is None else th.as_tensor(residual_center).double()
    q_term = action_gradient_coef * ref_critic(critic_p, s, action)
    actor_loss = alpha * log_prob - q_term + residual_penalty * ((action - center) ** 2).sum()
    critic_grads = th.autograd.grad(critic_loss, list(critic_p.values()))
    actor_grads = th.autograd.grad(actor_loss, list(actor_p.values()))
    # d/d(log alpha) of alpha * (-log pi - H) with the bracket detached
    alpha_grad = alpha * (-(float(log_prob.detach()) + target_entropy))
    return (
        dict(zip(actor_p, actor_grads, strict=True)),
        dict(zip(critic_p, critic_grads, strict=True)),
        alpha_grad,
        action.detach().numpy(),
    )


def _params(module: th.nn.Module) -> dict[str, th.Tensor]:
    return {k: v.detach().clone() for k, v in module.named_parameters()}


@pytest.mark.parametrize(
    "case, n_before, residual_penalty, mean_rate",
    [
        ("continuing", 0, 0.0, 0.0),
        ("terminated", 0, 0.0, 0.0),
        ("truncated", 0, 0.0, 0.0),
        ("continuing", 7, 0.0, 0.0),
        ("terminated", 8, 0.0, 0.0),
        ("truncated", 6, 0.0, 0.0),
        # the optional L2 pull of the residual toward the base (not in the paper): lambda * ||a||^2 in the actor loss
        ("continuing", 7, 0.7, 0.0),
        ("terminated", 0, 0.7, 0.0),
        # the pull toward the running mean m of the executed samples instead: lambda * ||a - m||^2
        ("continuing", 7, 0.7, 0.3),
        ("terminated", 8, 0.7, 0.3),
    ],
)
def test_one_update_matches_the_paper_equations(case: str, n_before: int, residual_penalty: float, mean_rate: float) -> None:
    # episodes of 3 steps ending by termination, or by truncation (time limit), or neither (long episodes)
    env = {
        "continuing": lambda: toy(max_steps=100, terminate_after=3 if n_before else None),
        "terminated": lambda: toy(max_steps=100, terminate_after=3 if n_before else 1),
        # two terminated episodes of 2 steps (sigma != 1), then a third one truncated at its third step (step 7)
        "truncated": lambda: toy(max_steps=3, terminate_after=[2, 2]) if n_before else toy(max_steps=1),
    }[case]()
    model = IRRL(
        "MlpPolicy",
        env,
        gamma=GAMMA,
        ent_coef="auto_0.3",
        seed=4,
        residual_penalty=residual_penalty,
        residual_penalty_mean_rate=mean_rate,
        policy_kwargs={"net_arch": [8, 6], "optimizer_class": th.optim.SGD, "log_std_init": -0.5},
        **SGD_RATES,  # type: ignore[arg-type]
    )
    recorder = Recorder()
    if n_before:
        model.learn(n_before, callback=recorder)
    actor_before, critic_before = _params(model.actor), _params(model.critic)
    assert model.log_ent_coef is not None
    log_alpha_before = float(model.log_ent_coef.item())
    center = None if model.residual_mean is None else model.residual_mean.detach().numpy().copy()
    if mean_rate and n_before:  # m is the running mean of the samples executed so far
        assert center is not None and np.abs(center).max() > 1e-3
    rng_state = th.get_rng_state()
    model.learn(1, callback=recorder, reset_num_timesteps=n_before == 0)
    th.set_rng_state(rng_state)
    noise, next_noise = th.randn(1, 2), th.randn(1, 2)  # the acting sample, then the bootstrap sample

    buffer = model.replay_buffer
    assert buffer is not None
    done, timeout = recorder.dones[-1], recorder.timeouts[-1]
    assert done == (case != "continuing") and timeout == (case == "truncated")
    assert bool(buffer.dones[0, 0]) == done and bool(buffer.timeouts[0, 0]) == timeout
    sigma = ref_sigma(recorder.rewards, recorder.dones, recorder.timeouts)
    if n_before:
        assert sigma != 1.0
    assert model.td_scaler.sigma == pytest.approx(sigma, rel=1e-12)

    actor_g, critic_g, alpha_g, action = reference_gradients(
        actor_before,
        critic_before,
        log_alpha_before,
        buffer.observations[0, 0],
        buffer.next_observations[0, 0],
        noise,
        next_noise,
        float(buffer.rewards[0, 0]),
        terminated=case == "terminated",
        sigma=sigma,
        target_entropy=-2.0,
        residual_penalty=residual_penalty,
        residual_center=center,
    )
    np.testing.assert_allclose(buffer.actions[0, 0], action[0], rtol=1e-5, atol=1e-6)  # the executed sample
    if mean_rate:  # m <- m + beta (a - m) after the update
        expected = (1.0 - mean_rate) * (np.zeros((1, 2)) if center is None else center) + mean_rate * action
        assert model.residual_mean is not None
        np.testing.assert_allclose(model.residual_mean.numpy(), expected, rtol=1e-5, atol=1e-7)
    else:
        assert model.residual_mean is None
    if residual_penalty:  # the penalty's share of the actor step is far above the tolerance below
        without, *_ = reference_gradients(
            actor_before, critic_before, log_alpha_before, buffer.observations[0, 0], buffer.next_observations[0, 0],
            noise, next_noise, float(buffer.rewards[0, 0]), terminated=case == "terminated", sigma=sigma,
            target_entropy=-2.0,
        )  # fmt: skip
        assert (actor_g["mu.weight"] - without["mu.weight"]).abs().max().item() > 1e-3
    for name, grad in actor_g.items():
        step = (actor_before[name] - dict(model.actor.named_parameters())[name].detach()) / SGD_RATES["actor_learning_rate"]
        np.testing.assert_allclose(step.numpy(), grad.numpy(), rtol=2e-4, atol=2e-5, err_msg=f"actor {name}")
    for name, grad in critic_g.items():
        step = (critic_before[name] - dict(model.critic.named_parameters())[name].detach()) / SGD_RATES["learning_rate"]
        np.testing.assert_allclose(step.numpy(), grad.numpy(), rtol=2e-4, atol=2e-5, err_msg=f"critic {name}")
    alpha_step = (log_alpha_before - float(model.log_ent_coef.item())) / SGD_RATES["ent_coef_learning_rate"]
    assert alpha_step == pytest.approx(alpha_g, rel=1e-4, abs=1e-5)
    # the mean head starts at zero, so it only moves through its own gradient
    assert th.count_nonzero(critic_g["q.weight"]).item() > 0


@pytest.mark.parametrize(
    "n_before, first_of_episode, action_gradient_coef, centering",
    [
        (0, True, 1.0, 0.0),
        (4, False, 1.0, 0.0),
        (6, True, 1.0, 0.0),
        (7, False, 1.0, 0.0),
        (4, False, 0.0, 0.0),
        (7, False, 0.3, 0.0),
        (0, True, 0.0, 0.0),
        (0, True, 1.0, 0.2),
        (7, False, 0.0, 0.2),
        (6, True, 1.0, 0.5),
    ],
)
def test_likelihood_ratio_term_matches_by_hand(
    n_before: int, first_of_episode: bool, action_gradient_coef: float, centering: float
) -> None:
    # the actor's step is the paper's gradient plus -c A z: A = r + gamma Q(s', tanh mu(s')) - Q(s, tanh mu(s))
    # and z <- gamma lambda z + d log N(u; mu, sigma) / d theta at the executed pre-tanh sample u (sigma held),
    # restarted at every episode; episodes of 3 steps ending by termination. With action_gradient_coef k the
    # paper's gradient is that of alpha log pi - k Q(s, a) (k = 0: the entropy term and the likelihood-ratio term).
    # With centering beta the term uses A - m, m the running mean of the earlier advantages (m <- m + beta (A - m))
    coef, trace_lambda = 0.7, 0.6
    model = IRRL(
        "MlpPolicy",
        toy(max_steps=100, terminate_after=3),
        gamma=GAMMA,
        ent_coef="auto_0.3",
        seed=4,
        likelihood_ratio_coef=coef,
        likelihood_ratio_lambda=trace_lambda,
        action_gradient_coef=action_gradient_coef,
        advantage_centering=centering,
        policy_kwargs={"net_arch": [8, 6], "optimizer_class": th.optim.SGD, "log_std_init": -0.5},
        **SGD_RATES,  # type: ignore[arg-type]
    )
    if n_before:
        model.learn(n_before)
    assert model.trace_restart == first_of_episode
    actor_before, critic_before = _params(model.actor), _params(model.critic)
    assert model.log_ent_coef is not None
    log_alpha_before = float(model.log_ent_coef.item())
    mean_before = 0.0 if model.advantage_mean is None else float(model.advantage_mean.item())
    assert (model.advantage_mean is None) == (centering == 0.0 or n_before == 0)
    if centering and n_before:
        assert abs(mean_before) > 1e-3
    previous = {name: th.zeros_like(p, dtype=th.float64) for name, p in actor_before.items()}
    if model.actor_trace is not None:
        previous = {name: z.detach().double().clone() for name, z in zip(actor_before, model.actor_trace, strict=True)}
        assert max(float(z.abs().max()) for z in previous.values()) > 1e-3
    rng_state = th.get_rng_state()
    model.learn(1, reset_num_timesteps=n_before == 0)
    th.set_rng_state(rng_state)
    noise, next_noise = th.randn(1, 2).double(), th.randn(1, 2).double()
    buffer = model.replay_buffer
    assert buffer is not None
    obs, next_obs = buffer.observations[0, 0], buffer.next_observations[0, 0]
    reward, terminated = float(buffer.rewards[0, 0]), bool(buffer.dones[0, 0])
    actor_g, *_ = reference_gradients(
        actor_before, critic_before, log_alpha_before, obs, next_obs, noise, next_noise, reward,
        terminated=terminated, sigma=model.td_scaler.sigma, target_entropy=-2.0,
        action_gradient_coef=action_gradient_coef,
    )  # fmt: skip
    if action_gradient_coef != 1.0:  # the critic's share differs from the paper's by far more than the tolerance
        paper_g, *_ = reference_gradients(
            actor_before, critic_before, log_alpha_before, obs, next_obs, noise, next_noise, reward,
            terminated=terminated, sigma=model.td_scaler.sigma, target_entropy=-2.0,
        )  # fmt: skip
        assert max(float((paper_g[k] - actor_g[k]).abs().max()) for k in actor_g) > 1e-3
    # the advantage and the score, in float64, from the parameters before the update
    actor_p = {k: v.double().requires_grad_(True) for k, v in actor_before.items()}
    critic_p = {k: v.double() for k, v in critic_before.items()}
    s = th.as_tensor(obs, dtype=th.float64).reshape(1, -1)
    s2 = th.as_tensor(next_obs, dtype=th.float64).reshape(1, -1)
    mean, log_std = ref_actor(actor_p, s)
    executed = (mean + log_std.exp() * noise).detach()
    score = th.distributions.Normal(mean, log_std.exp().detach()).log_prob(executed).sum()
    grads = th.autograd.grad(score, list(actor_p.values()), allow_unused=True)  # the log-std head: no gradient
    score_g = {name: th.zeros_like(p) if g is None else g for (name, p), g in zip(actor_p.items(), grads, strict=True)}
    with th.no_grad():
        mean2, _ = ref_actor(actor_p, s2)
        next_value = float(ref_critic(critic_p, s2, th.tanh(mean2)))
        advantage = reward + (0.0 if terminated else GAMMA) * next_value - float(ref_critic(critic_p, s, th.tanh(mean)))
    if centering:
        assert model.advantage_mean is not None
        expected_mean = mean_before + centering * (advantage - mean_before)
        assert float(model.advantage_mean.item()) == pytest.approx(expected_mean, rel=1e-5)
        advantage -= mean_before
    decay = 0.0 if first_of_episode else GAMMA * trace_lambda
    assert model.actor_trace is not None and model.trace_restart == terminated
    after = dict(model.actor.named_parameters())
    for (name, grad), trace in zip(actor_g.items(), model.actor_trace, strict=True):
        expected_trace = decay * previous[name] + score_g[name]
        np.testing.assert_allclose(trace.numpy(), expected_trace.numpy(), rtol=2e-4, atol=2e-5, err_msg=name)
        step = (actor_before[name] - after[name].detach()) / SGD_RATES["actor_learning_rate"]
        expected_step = grad - coef * advantage * expected_trace
        np.testing.assert_allclose(step.numpy(), expected_step.numpy(), rtol=2e-4, atol=2e-5, err_msg=name)
    # the term's share of the step is far above the tolerance (and the trace's share, within an episode)
    assert abs(advantage) * max(float(z.abs().max()) for z in score_g.values()) > 1e-2
    if not first_of_episode:
        assert abs(advantage) * max(float((decay * z).abs().max()) for z in previous.values()) > 1e-3


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"likelihood_ratio_coef": -0.1}, "likelihood_ratio_coef"),
        ({"likelihood_ratio_coef": float("nan")}, "likelihood_ratio_coef"),
        ({"likelihood_ratio_lambda": 1.0}, "likelihood_ratio_lambda"),
        ({"likelihood_ratio_lambda": -0.5}, "likelihood_ratio_lambda"),
        ({"action_gradient_coef": -0.5}, "action_gradient_coef"),
        ({"action_gradient_coef": float("inf")}, "action_gradient_coef"),
        ({"action_gradient_coef": 0.0, "likelihood_ratio_coef": 0.0}, "both 0"),
        ({"advantage_centering": 1.5, "likelihood_ratio_coef": 1.0}, "advantage_centering"),
        ({"advantage_centering": -0.1, "likelihood_ratio_coef": 1.0}, "advantage_centering"),
        ({"advantage_centering": 0.01, "likelihood_ratio_coef": 0.0}, "needs likelihood_ratio_coef"),
    ],
)
def test_rejects_bad_likelihood_ratio_settings(kwargs: dict[str, float], name: str) -> None:
    with pytest.raises(ValueError, match=name):
        IRRL("MlpPolicy", toy(), **kwargs)  # type: ignore[arg-type]


def test_bootstrap_masking_changes_the_critic_update() -> None:
    """Same transition, terminated vs truncated: only the termination drops gamma * (Q(s', a') - alpha log pi)."""
    grads = {}
    for case in ("terminated", "truncated"):
        env = toy(max_steps=1) if case == "truncated" else toy(max_steps=100, terminate_after=1)
        model = IRRL(
            "MlpPolicy", env, gamma=GAMMA, seed=9, policy_kwargs={"net_arch": [8, 8], "optimizer_class": th.optim.SGD}
        )
        before = _params(model.critic)
        model.learn(1)
        grads[case] = {k: before[k] - v.detach() for k, v in model.critic.named_parameters()}
        # truncation is not a termination for the TD statistics: no return fed, discount gamma
        assert model.td_scaler.gamma.mean == (0.0 if case == "terminated" else GAMMA)
        assert model.td_scaler.return_sq.count == (1 if case == "terminated" else 0)
        assert model.episode_return == 0.0
    assert not th.allclose(grads["terminated"]["q.bias"], grads["truncated"]["q.bias"])


def test_first_adam_step_matches_beta1_zero_adam() -> None:
    """Default optimizer: fused Adam, betas (0, 0.999): the first step is lr * g / (|g| + eps)."""
    model = IRRL("MlpPolicy", toy(max_steps=100), gamma=GAMMA, ent_coef="auto_0.3", seed=5, policy_kwargs={"net_arch": [8, 6]})
    assert model.actor.optimizer.defaults["betas"] == (0.0, 0.999)
    assert model.actor.optimizer.defaults["fused"] is True
    actor_before, critic_before = _params(model.actor), _params(model.critic)
    log_alpha = float(model.log_ent_coef.item())  # type: ignore[union-attr]
    rng_state = th.get_rng_state()
    model.learn(1)
    th.set_rng_state(rng_state)
    noise, next_noise = th.randn(1, 2), th.randn(1, 2)
    buffer = model.replay_buffer
    assert buffer is not None
    actor_g, critic_g, _, _ = reference_gradients(
        actor_before,
        critic_before,
        log_alpha,
        buffer.observations[0, 0],
        buffer.next_observations[0, 0],
        noise,
        next_noise,
        float(buffer.rewards[0, 0]),
        terminated=False,
        sigma=1.0,
        target_entropy=-2.0,
    )
    for before, grads, module, lr in (
        (actor_before, actor_g, model.actor, 0.0063),
        (critic_before, critic_g, model.critic, 0.0087),
    ):
        for name, grad in grads.items():
            expected = before[name].double() - lr * grad / (grad.abs() + 1e-8)
            got = dict(module.named_parameters())[name].detach().double()
            # where |g| is tiny the float32 gradient's relative error shows; the step is still at most lr
            np.testing.assert_allclose(got.numpy(), expected.numpy(), atol=lr * 1e-3 + 1e-6, err_msg=name)


# ------------------------------------------------------------------------------------------------ pieces
def test_log_prob_matches_torch_distributions() -> None:
    gen = th.Generator().manual_seed(0)
    mean, log_std, noise = (th.randn(5, 3, generator=gen, dtype=th.float64) for _ in range(3))
    pre = mean + log_std.exp() * noise
    ours = squashed_gaussian_log_prob(pre, noise, log_std)
    dist = th.distributions.Normal(mean, log_std.exp())
    ref = dist.log_prob(pre).sum(-1) - th.log(1 - th.tanh(pre) ** 2).sum(-1)
    np.testing.assert_allclose(ours.numpy(), ref.numpy(), rtol=1e-10)


def test_clip_norm_torch() -> None:
    u = th.tensor([[0.3, 0.4], [3.0, 4.0], [0.0, 0.0]], requires_grad=True)
    out = clip_norm_torch(u, 1.0)
    np.testing.assert_allclose(out.detach().numpy(), [[0.3, 0.4], [0.6, 0.8], [0.0, 0.0]], rtol=1e-6)
    assert th.equal(out[0], u[0].detach())  # inside the ball: unchanged, bit for bit
    out.sum().backward()
    assert u.grad is not None and th.isfinite(u.grad).all()


def test_fresh_model_acts_zero_deterministically() -> None:
    env = TimeLimit(ToyEnv(), 12)
    env.action_space = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)
    model = IRRL("MlpPolicy", env, seed=0)
    obs = np.random.default_rng(0).uniform(-3, 3, (10, 3)).astype(np.float32)
    action, _ = model.predict(obs, deterministic=True)
    assert np.array_equal(action, np.zeros((10, 2), np.float32))
    stochastic, _ = model.predict(obs, deterministic=False)
    assert np.abs(stochastic).min() > 0.0
    assert isinstance(model.actor, SquashedGaussianActor) and isinstance(model.critic, QCritic)


# ------------------------------------------------------------------------------------------------ save/load
@pytest.mark.parametrize(
    "noise_correlation, likelihood_ratio, centering", [(0.0, 0.0, 0.0), (0.8, 0.0, 0.0), (0.8, 0.5, 0.0), (0.9, 0.5, 0.01)]
)
def test_save_load_continues_exactly(
    tmp_path: Path, noise_correlation: float, likelihood_ratio: float, centering: float
) -> None:
    def make() -> gym.Env:
        return toy(max_steps=12, terminate_prob=0.15)

    kwargs = {
        "seed": 3,
        "noise_correlation": noise_correlation,
        "likelihood_ratio_coef": likelihood_ratio,
        "likelihood_ratio_lambda": 0.8,
        "advantage_centering": centering,
        "action_gradient_coef": 0.5 if centering else 1.0,
        "policy_kwargs": {"net_arch": [16, 16]},
    }
    model = IRRL("MlpPolicy", make(), **kwargs)  # type: ignore[arg-type]
    model.learn(300)
    if centering:  # the running mean of the advantages is learner state
        assert model.advantage_mean is not None and abs(float(model.advantage_mean.item())) > 1e-4
    assert model.td_scaler.return_sq.count > 1 and model.td_scaler.sigma != 1.0
    model.save(tmp_path / "irrl.zip")
    loaded = IRRL.load(tmp_path / "irrl.zip", env=make())
    assert_same_state(learner_state(model), learner_state(loaded))
    for m in (model, loaded):
        m._last_obs = None  # type: ignore[assignment]  # both restart from a fresh, equally seeded episode
        m.set_random_seed(11)
        m.learn(200, reset_num_timesteps=False)
    after, after_loaded = learner_state(model), learner_state(loaded)
    assert_same_state(after, after_loaded)
    assert after["num_timesteps"] == 500 and after["_n_updates"] == 500
    # and the state did move: the continuation is not trivially equal
    fresh = IRRL("MlpPolicy", make(), **kwargs)  # type: ignore[arg-type]
    assert not th.equal(after["params.policy"]["actor.mu.weight"], learner_state(fresh)["params.policy"]["actor.mu.weight"])


class NoiseRecorder(BaseCallback):
    """Per step: the exploration noise, whether it reproduces the executed action, and episode ends."""

    def __init__(self) -> None:
        super().__init__()
        self.noises: list[np.ndarray] = []
        self.max_action_error = 0.0
        self.dones: list[bool] = []

    def _on_step(self) -> bool:
        model = self.model
        assert isinstance(model, IRRL) and model._pending is not None and model.exploration_noise is not None
        obs, actions = model._pending.obs, model._pending.actions  # the actor has not been updated yet: it chose the action
        with th.no_grad():
            mean, log_std = model.actor.dist_params(obs)
            rebuilt = th.tanh(mean + log_std.exp() * model.exploration_noise)
        self.max_action_error = max(self.max_action_error, float((rebuilt - actions.detach()).abs().max()))
        self.noises.append(model.exploration_noise.numpy().ravel().copy())
        self.dones.append(bool(self.locals["dones"][0]))
        return True


def test_correlated_exploration_noise_is_ar1_with_unit_variance_and_resets_at_episode_starts(tmp_path: Path) -> None:
    rho = 0.9
    model = IRRL("MlpPolicy", toy(max_steps=50), seed=2, noise_correlation=rho, policy_kwargs={"net_arch": [8, 8]})
    recorder = NoiseRecorder()
    model.learn(6000, callback=recorder)
    assert recorder.max_action_error < 1e-5  # the executed action is the sample with this noise
    noises, dones = np.array(recorder.noises), np.array(recorder.dones)
    within = ~dones[:-1]  # consecutive steps of one episode
    lag1 = np.mean(noises[1:][within] * noises[:-1][within]) / np.mean(noises**2)
    assert abs(lag1 - rho) < 0.03, lag1
    assert abs(noises.std() - 1.0) < 0.08  # marginal N(0, 1): the policy's distribution is unchanged
    # across an episode boundary the noise starts afresh (no correlation with the last episode's)
    across = np.mean(noises[1:][~within] * noises[:-1][~within]) / np.mean(noises**2)
    assert abs(across) < 0.25, across
    assert model.exploration_noise is None  # the last step ended an episode (6000 = 120 episodes of 50)
    # mid-episode noise is learner state: it survives save/load
    model.learn(7, reset_num_timesteps=False)
    assert model.exploration_noise is not None
    model.save(tmp_path / "m.zip")
    loaded = IRRL.load(tmp_path / "m.zip", env=toy(max_steps=50))
    assert loaded.noise_correlation == rho and th.equal(loaded.exploration_noise, model.exploration_noise)


def test_progress_bar_counts_every_step(monkeypatch: pytest.MonkeyPatch) -> None:
    import stable_baselines3.common.base_class as base_class
    from stable_baselines3.common.callbacks import ProgressBarCallback

    bars: list[ProgressBarCallback] = []

    class RecordedBar(ProgressBarCallback):
        def __init__(self) -> None:
            super().__init__()
            bars.append(self)

    monkeypatch.setattr(base_class, "ProgressBarCallback", RecordedBar)
    model = IRRL("MlpPolicy", toy(), seed=0, policy_kwargs={"net_arch": [8, 8]})
    model.learn(40, progress_bar=True)
    assert len(bars) == 1 and bars[0].pbar.n == 40 and model.num_timesteps == 40


@pytest.mark.parametrize("bad", [-0.1, 1.0, float("nan")])
def test_rejects_a_bad_noise_correlation(bad: float) -> None:
    with pytest.raises(ValueError, match="noise_correlation"):
        IRRL("MlpPolicy", toy(), noise_correlation=bad)


def test_load_restores_td_statistics_that_change_the_update(tmp_path: Path) -> None:
    model = IRRL("MlpPolicy", toy(terminate_prob=0.2), seed=1, policy_kwargs={"net_arch": [8, 8]})
    model.learn(200)
    model.save(tmp_path / "m.zip")
    loaded = IRRL.load(tmp_path / "m.zip", env=toy(terminate_prob=0.2))
    assert loaded.td_scaler.state_dict() == model.td_scaler.state_dict()
    assert loaded._n_updates == 200 and loaded.num_timesteps == 200
    assert float(loaded.log_ent_coef.item()) == float(model.log_ent_coef.item())  # type: ignore[union-attr]


def test_critic_burn_in_freezes_actor_and_temperature_only() -> None:
    model = IRRL("MlpPolicy", toy(terminate_prob=0.1), seed=3, critic_burn_in=40, policy_kwargs={"net_arch": [16, 16]})
    actor0 = {k: v.clone() for k, v in model.actor.state_dict().items()}
    critic0 = {k: v.clone() for k, v in model.critic.state_dict().items()}
    log_alpha0 = model.log_ent_coef.detach().clone()  # type: ignore[union-attr]
    model.learn(40)
    assert model._n_updates == 40
    assert all(th.equal(v, model.actor.state_dict()[k]) for k, v in actor0.items())
    assert th.equal(log_alpha0, model.log_ent_coef.detach())  # type: ignore[union-attr]
    assert max(float((v - model.critic.state_dict()[k]).abs().max()) for k, v in critic0.items()) > 1e-4
    model.learn(5, reset_num_timesteps=False)  # burn-in over: the actor and alpha move
    assert not th.equal(actor0["mu.weight"], model.actor.state_dict()["mu.weight"])
    assert not th.equal(log_alpha0, model.log_ent_coef.detach())  # type: ignore[union-attr]
    with pytest.raises(ValueError, match="critic_burn_in"):
        IRRL("MlpPolicy", toy(), critic_burn_in=-1)


# ------------------------------------------------------------------------------------------------ API
@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_rejects_a_bad_residual_penalty(bad: float) -> None:
    with pytest.raises(ValueError, match="residual_penalty"):
        IRRL("MlpPolicy", toy(), residual_penalty=bad)


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan")])
def test_rejects_a_bad_residual_penalty_mean_rate(bad: float) -> None:
    with pytest.raises(ValueError, match="residual_penalty_mean_rate"):
        IRRL("MlpPolicy", toy(), residual_penalty=0.1, residual_penalty_mean_rate=bad)


def test_rejects_several_envs() -> None:
    with pytest.raises(ValueError, match=r"multiple envs|single"):
        IRRL("MlpPolicy", make_vec_env(lambda: toy(), n_envs=2))


def test_learn_without_budget_until_callback_stops() -> None:
    class StopAt(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps < 150

    model = IRRL("MlpPolicy", toy(), seed=0, policy_kwargs={"net_arch": [8, 8]})
    model.learn(None, callback=StopAt())
    assert model.num_timesteps == 150
    assert model._n_updates == 149  # the step whose callback said stop is not learned from


@pytest.fixture
def default_sigint() -> Iterator[None]:
    """Python's default SIGINT handler for the test: IRRL defers Ctrl-C only under it (another library's handler
    is left alone), and a process started in the background by a non-interactive shell begins with SIGINT
    ignored."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.mark.timeout(120)
def test_keyboard_interrupt_leaves_a_consistent_saveable_model(tmp_path: Path, default_sigint: None) -> None:

    class CtrlC(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == 60:
                os.kill(os.getpid(), signal.SIGINT)
            return True

    model = IRRL("MlpPolicy", toy(terminate_prob=0.1), seed=0, policy_kwargs={"net_arch": [8, 8]})
    model.learn(None, callback=CtrlC())  # returns normally
    assert model.num_timesteps == 60 and model._n_updates == 60  # the interrupted step was completed
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    model.save(tmp_path / "interrupted.zip")
    loaded = IRRL.load(tmp_path / "interrupted.zip", env=toy(terminate_prob=0.1))
    loaded.learn(20, reset_num_timesteps=False)
    assert loaded._n_updates == 80


def test_tensorboard_keys(tmp_path: Path) -> None:
    model = IRRL("MlpPolicy", toy(max_steps=10), seed=0, policy_kwargs={"net_arch": [8, 8]})
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(80, log_interval=2)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for key in (
        "train/actor_loss",
        "train/critic_loss",
        "train/ent_coef",
        "train/ent_coef_loss",
        "train/td_scale",
        "train/mean_abs_residual",
        "rollout/ep_rew_mean",
    ):
        assert key in header, key
    rows = [line.split(",") for line in (tmp_path / "progress.csv").read_text().splitlines()[1:]]
    assert len(rows) == 4  # 8 episodes of 10 steps, a dump every 2 episodes
    residual = [float(row[header.index("train/mean_abs_residual")]) for row in rows]
    assert all(0.0 < r < 2.0 for r in residual)


def test_fixed_ent_coef_and_copy() -> None:
    model = IRRL("MlpPolicy", toy(), ent_coef=0.05, seed=0, policy_kwargs={"net_arch": [8, 8]})
    model.learn(30)
    assert model.ent_coef_optimizer is None and model._ent_coef_value() == pytest.approx(0.05)
    copy.deepcopy(model.td_scaler)
    with pytest.raises(ValueError, match="ent_coef"):
        IRRL("MlpPolicy", toy(), ent_coef="nope")


# ------------------------------------------------------------------------------------------------ residual GNN
def _crowd_env(seed_policy: str = "sfm") -> gym.Env:
    from sb3_irrl.wrappers import ResidualActionWrapper

    return ResidualActionWrapper(gym.make("sb3_irrl/CircleCrossing-v0", human_policy="orca"), base_policy=seed_policy)


def test_gnn_policy_inputs_and_learning_smoke(tmp_path: Path) -> None:
    env = _crowd_env()
    small = {"net_arch": [32, 32], "features_extractor_kwargs": {"hidden_dim": 16}, "clip_critic_action": True}
    model = IRRL("GNNPolicy", env, seed=0, policy_kwargs=small)
    actor, critic = model.actor, model.critic
    assert actor.base_action_key == "base_action" and critic.base_action_key == "base_action"
    assert critic.v_pref == float(env.observation_space["base_action"].high[0])  # type: ignore[index]
    assert actor.features_extractor is not critic.features_extractor
    # the critic sees the executed action u = clip_norm(base + residual_env_units, v_pref)
    obs = {k: th.as_tensor(v)[None] for k, v in env.observation_space.sample().items()}
    obs["base_action"] = th.tensor([[0.6, 0.6]])
    scaled = th.tensor([[0.5, -1.0]])
    u = critic.action_input(obs, scaled)
    residual = scaled * th.as_tensor(env.action_space.high)  # type: ignore[attr-defined]
    expected = (obs["base_action"] + residual) / max(1.0, float((obs["base_action"] + residual).norm()))
    np.testing.assert_allclose(u.numpy(), expected.numpy(), rtol=1e-6)
    model.learn(60)
    assert model._n_updates == 60
    model.save(tmp_path / "gnn.zip")
    loaded = IRRL.load(tmp_path / "gnn.zip", env=_crowd_env())
    obs_np = env.reset(seed=3)[0]
    for deterministic in (True, False):
        th.manual_seed(0)
        action, _ = model.predict(obs_np, deterministic=deterministic)
        th.manual_seed(0)
        loaded_action, _ = loaded.predict(obs_np, deterministic=deterministic)
        assert np.array_equal(action, loaded_action)


def test_critic_reads_the_residual_in_the_frame_of_the_wrapper(tmp_path: Path) -> None:
    from sb3_irrl.wrappers import ResidualActionWrapper

    def base_frame_env() -> gym.Env:
        crowd = gym.make("sb3_irrl/CircleCrossing-v0", human_policy="orca")
        return ResidualActionWrapper(crowd, base_policy="sfm", residual_frame="base")

    env = base_frame_env()
    small = {"net_arch": [32, 32], "features_extractor_kwargs": {"hidden_dim": 16}}
    model = IRRL("GNNPolicy", env, seed=0, policy_kwargs=small)
    assert model.critic.residual_frame == "base" and model.policy.residual_frame == "base"
    # the critic's executed action is the wrapper's, for the observations the wrapper produces
    obs_np, _ = env.reset(seed=1)
    frame_effect = 0.0
    for scaled in ([0.5, -1.0], [-1.0, 0.25], [1.0, 1.0]):
        residual = np.asarray(scaled, dtype=np.float32) * env.action_space.high  # type: ignore[attr-defined]
        expected = env.executed_action(residual)  # type: ignore[attr-defined]
        obs = {k: th.as_tensor(v)[None] for k, v in obs_np.items()}
        u = model.critic.action_input(obs, th.tensor([scaled]))
        np.testing.assert_allclose(u[0].detach().numpy(), expected, rtol=1e-5, atol=1e-6)
        world = obs_np["base_action"] + residual  # the world frame would be another action
        frame_effect = max(frame_effect, float(np.abs(world - expected).max()))
        obs_np, *_ = env.step(residual)
    assert frame_effect > 0.1
    model.learn(40)
    model.save(tmp_path / "base_frame.zip")
    loaded = IRRL.load(tmp_path / "base_frame.zip", env=base_frame_env())
    assert loaded.critic.residual_frame == "base"
    # a model whose critic reads another frame than the wrapper executes is refused, at creation and at load
    with pytest.raises(ValueError, match="'base' frame"):
        IRRL.load(tmp_path / "base_frame.zip", env=_crowd_env())
    with pytest.raises(ValueError, match="'world' frame"):
        IRRL("GNNPolicy", _crowd_env(), policy_kwargs={**small, "residual_frame": "base"})
    assert IRRL("GNNPolicy", _crowd_env(), policy_kwargs=small).critic.residual_frame == "world"


def test_fresh_gnn_model_reproduces_the_base_controller() -> None:
    """Deterministic actions of an untrained IRRL are exactly 0: the residual env replays the base episodes."""
    from sb3_irrl.controllers.social_force import SocialForcePolicy

    env = _crowd_env()
    model = IRRL(
        "GNNPolicy", env, seed=0, policy_kwargs={"net_arch": [32, 32], "features_extractor_kwargs": {"hidden_dim": 16}}
    )
    raw = gym.make("sb3_irrl/CircleCrossing-v0", human_policy="orca")
    base = SocialForcePolicy()
    for case in (0, 1):
        obs, _ = env.reset(options={"case": case})
        raw_obs, _ = raw.reset(options={"case": case})
        base.reset() if hasattr(base, "reset") else None
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            assert np.array_equal(action, np.zeros(2, np.float32))
            obs, reward, terminated, truncated, _info = env.step(action)
            raw_obs, raw_reward, raw_term, raw_trunc, _raw_info = raw.step(base(raw_obs))
            for key in ("robot", "humans", "mask"):
                assert np.array_equal(obs[key], raw_obs[key]), key
            assert (reward, terminated, truncated) == (raw_reward, raw_term, raw_trunc)
            done = terminated or truncated


# ------------------------------------------------------------------------------------------------ fast paths
@pytest.mark.parametrize("betas", [(0.0, 0.999), (0.9, 0.999)])
def test_fast_adam_step_is_bit_identical_to_fused_adam(betas: tuple[float, float]) -> None:
    """FastAdamStep calls the private torch._fused_adam_: pin it against Adam(fused=True).step()."""
    from sb3_irrl.algorithms.irrl.fast_adam import FastAdamStep

    gen = th.Generator().manual_seed(0)
    ref = [th.nn.Parameter(th.randn(5, 4, generator=gen)), th.nn.Parameter(th.randn(4, generator=gen))]
    fast = [th.nn.Parameter(p.detach().clone()) for p in ref]
    ref_opt = th.optim.Adam(ref, lr=0.01, betas=betas, weight_decay=0.01, fused=True)
    fast_opt = th.optim.Adam(fast, lr=0.01, betas=betas, weight_decay=0.01, fused=True)
    stepper = FastAdamStep(fast_opt)
    assert stepper.fast
    for i in range(6):
        grads = [th.randn(p.shape, generator=gen) for p in ref]
        for p, g in zip(ref, grads, strict=True):
            p.grad = g.clone()
        ref_opt.param_groups[0]["lr"] = fast_opt.param_groups[0]["lr"] = 0.01 / (i + 1)
        ref_opt.step()
        stepper.step(grads)
        for p, q in zip(ref, fast, strict=True):
            assert th.equal(p, q)
        if i == 2:  # a reloaded state (new tensors) must be picked up
            fast_opt.load_state_dict(copy.deepcopy(fast_opt.state_dict()))
    ref_state, fast_state = ref_opt.state_dict()["state"], fast_opt.state_dict()["state"]
    for key in ref_state:
        for name in ("step", "exp_avg", "exp_avg_sq"):
            assert th.equal(ref_state[key][name], fast_state[key][name])


def test_update_from_a_hand_written_transition_uses_the_executed_action() -> None:
    """Without the acting forward pass (transition written by hand), the sample is rebuilt from the stored action."""
    model = IRRL("MlpPolicy", toy(max_steps=100), seed=2, policy_kwargs={"net_arch": [8, 8], "optimizer_class": th.optim.SGD})
    model.learn(1)  # sets up the buffer and the logger
    buffer = model.replay_buffer
    assert buffer is not None
    obs = np.array([[0.1, -0.2, 0.3]], np.float32)
    action = np.array([[0.4, -0.7]], np.float32)
    buffer.add(obs, obs * 0.5, action, np.array([-0.5]), np.array([False]), [{}])
    before = _params(model.critic)
    model.train(1, 1)
    q_bias_step = before["q.bias"] - model.critic.q.bias.detach()
    assert th.isfinite(q_bias_step).all() and q_bias_step.abs().item() > 0
    rebuilt = model._executed_sample(th.as_tensor(obs), action).actions
    np.testing.assert_allclose(rebuilt.detach().numpy(), action, atol=1e-5)


# ------------------------------------------------------------------------------------------------ learning
@pytest.mark.slow
def test_learns_pendulum() -> None:
    """IRRL with MlpPolicy on Pendulum-v1 (observations and rewards normalised), 30k steps, fixed seed."""
    from stable_baselines3.common.vec_env import VecNormalize

    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0), norm_obs=True, norm_reward=True)
    model = IRRL("MlpPolicy", env, seed=0)
    model.learn(30_000)
    returns = env.venv.envs[0].get_episode_rewards()  # type: ignore[attr-defined]
    assert len(returns) == 150
    first, last = float(np.mean(returns[:10])), float(np.mean(returns[-10:]))
    # Measured (torch 2.13 CPU): seed 0 first 10 episodes -1166, last 10 -202 (seed 1: -1010, -354); random actions
    # score about -1200. The float path differs between CPUs and learning amplifies it: at 20k steps one machine
    # gave -381 and another -716 for seed 0, so the budget leaves room for the swing-up to finish.
    assert last > -600.0, (first, last)
    assert last > first + 300.0, (first, last)


def test_critic_lookahead_propagates_the_state_by_the_executed_action(tmp_path: Path) -> None:
    """critic_lookahead: Q encodes [g - u dt, angle, u] and pedestrians [p + w dt, w], w = v_rel + v_robot - u."""
    env = _crowd_env()
    kwargs = {"net_arch": [32, 32], "features_extractor_kwargs": {"hidden_dim": 16}, "critic_lookahead": 0.25}
    model = IRRL("GNNPolicy", env, seed=0, policy_kwargs=kwargs)
    critic = model.critic
    assert critic.lookahead_dt == 0.25 and model.actor.features_extractor is not critic.features_extractor
    obs = {k: th.as_tensor(v)[None] for k, v in env.observation_space.sample().items()}
    obs["robot"] = th.tensor([[3.0, 4.0, math.atan2(4.0, 3.0), 0.5, 0.0]])
    obs["humans"][0, 0] = th.tensor([1.0, 2.0, -0.5, 0.3])
    u = th.tensor([[0.2, -0.4]])
    moved = critic.propagate(obs, u)
    np.testing.assert_allclose(moved["robot"][0].numpy(), [2.95, 4.1, math.atan2(4.1, 2.95), 0.2, -0.4], rtol=1e-6)
    np.testing.assert_allclose(moved["humans"][0, 0].numpy(), [0.95, 2.175, -0.2, 0.7], rtol=1e-6)
    assert torch_equal(moved["mask"], obs["mask"]) and torch_equal(moved["base_action"], obs["base_action"])
    # dQ/da now also flows through every pedestrian's encoding: it differs from the plain critic's
    actions = th.tensor([[0.3, -0.2]], requires_grad=True)
    (grad,) = th.autograd.grad(critic(obs, actions).sum(), actions)
    plain = IRRL("GNNPolicy", env, seed=0, policy_kwargs={**kwargs, "critic_lookahead": None}).critic
    (plain_grad,) = th.autograd.grad(plain(obs, actions).sum(), actions)
    assert th.isfinite(grad).all() and not th.allclose(grad, plain_grad)
    model.learn(40)
    model.save(tmp_path / "lookahead.zip")
    loaded = IRRL.load(tmp_path / "lookahead.zip", env=_crowd_env())
    assert loaded.critic.lookahead_dt == 0.25
    assert th.equal(loaded.critic(obs, actions.detach()), model.critic(obs, actions.detach()))
    with pytest.raises(ValueError, match="lookahead_dt needs the residual framework"):
        IRRL("MultiInputPolicy", _crowd_env(), policy_kwargs={"critic_lookahead": 0.25})
    with pytest.raises(ValueError, match="must be > 0"):
        IRRL("GNNPolicy", _crowd_env(), policy_kwargs={"critic_lookahead": 0.0})


def torch_equal(a: th.Tensor, b: th.Tensor) -> bool:
    return bool(th.equal(a, b))
