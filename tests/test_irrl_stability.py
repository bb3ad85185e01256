"""IRRL's stabilisers: the soft log-std bound, online input normalization, the averaged actor, the unclipped critic
action; each against an independent computation, saved with the model and continued exactly after ``load``."""

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conftest import assert_same_state, learner_state

from sb3_irrl import IRRL
from sb3_irrl.common.normalization import InputNormalizer, WelfordStatistics
from sb3_irrl.wrappers import ResidualActionWrapper

th.set_num_threads(1)

SOFT = {"log_std_init": -2.0, "log_std_min": -5.0, "log_std_max": -1.0, "log_std_bound": "tanh"}
SMALL_GNN = {"net_arch": [32, 32], "features_extractor_kwargs": {"hidden_dim": 16}}


class LinearTask(gym.Env):
    """A 2-D action task whose reward rewards matching a state-dependent target (something to learn)."""

    def __init__(self, max_steps: int = 20) -> None:
        self.observation_space = gym.spaces.Box(-5.0, 5.0, (3,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.max_steps = max_steps
        self.state = np.zeros(3)
        self.t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.state = self.np_random.normal(2.0, 1.5, 3)  # not centred: normalization has something to do
        self.t = 0
        return self.state.astype(np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        target = np.tanh(self.state[:2] - 2.0)
        reward = -float(np.square(np.asarray(action) - target).sum())
        self.state = self.np_random.normal(2.0, 1.5, 3)
        self.t += 1
        return self.state.astype(np.float32), reward, False, self.t >= self.max_steps, {}


class ObservationLog(gym.Wrapper):
    """Records every observation an agent acts on: reset observations and non-final step observations."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.acted_on: list[Any] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        self.acted_on.append(obs)
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if not (terminated or truncated):
            self.acted_on.append(obs)
        return obs, reward, terminated, truncated, info


def _crowd(n_humans: int = 5, max_humans: int = 5) -> gym.Env:
    return ResidualActionWrapper(
        gym.make("sb3_irrl/CircleCrossing-v0", human_policy="sfm", n_humans=n_humans, max_humans=max_humans),
        base_policy="sfm",
        residual_scale=0.3,
    )


# ------------------------------------------------------------------------------------------- soft log-std bound
def test_tanh_bound_starts_at_log_std_init_stays_in_bounds_and_passes_gradient() -> None:
    model = IRRL("MlpPolicy", LinearTask(), seed=0, policy_kwargs=dict(SOFT, net_arch=[16, 16]))
    actor = model.actor
    obs = th.randn(64, 3)
    with th.no_grad():
        _, log_std = actor.dist_params(obs)
    # the head's weights are orthogonal, the bias is atanh of log_std_init's place in the range: at a zero latent
    # the log-std is exactly log_std_init, and by hand everywhere
    raw = th.tensor([[-50.0, 50.0], [0.0, 0.3]], requires_grad=True)
    bounded = actor.bounded_log_std(raw)
    expected = -5.0 + 4.0 * (th.tanh(raw) + 1.0) / 2.0
    assert th.allclose(bounded, expected)
    assert float(bounded.detach().min()) >= -5.0 and float(bounded.detach().max()) <= -1.0
    bias_value = actor.bounded_log_std(actor.log_std.bias.detach())
    assert th.allclose(bias_value, th.full((2,), -2.0), atol=1e-6)
    assert float(log_std.min()) >= -5.0 and float(log_std.max()) <= -1.0
    # above the cap the hard clamp passes no gradient, the soft bound does
    high = th.full((1, 2), 1.5, requires_grad=True)
    actor.bounded_log_std(high).sum().backward()
    assert high.grad is not None and float(high.grad.abs().min()) > 1e-3
    clamped = IRRL("MlpPolicy", LinearTask(), seed=0, policy_kwargs={"log_std_max": -1.0, "net_arch": [16, 16]})
    high_clamped = th.full((1, 2), 1.5, requires_grad=True)
    clamped.actor.bounded_log_std(high_clamped).sum().backward()
    assert high_clamped.grad is not None and float(high_clamped.grad.abs().max()) == 0.0


def test_tanh_bound_rejects_an_initial_log_std_outside_the_range() -> None:
    with pytest.raises(ValueError, match="log_std_init"):
        IRRL("MlpPolicy", LinearTask(), policy_kwargs=dict(SOFT, log_std_init=-1.0))
    with pytest.raises(ValueError, match="log_std_bound"):
        IRRL("MlpPolicy", LinearTask(), policy_kwargs={"log_std_bound": "soft"})


class EntropyLog:
    def __init__(self, model: IRRL) -> None:
        self.entropy: list[float] = []
        self.alpha: list[float] = []
        original = model.train

        def train(gradient_steps: int, batch_size: int) -> None:
            pending = model._pending
            assert pending is not None
            self.entropy.append(-float(pending.log_prob.item()))
            self.alpha.append(model._ent_coef_value())
            original(gradient_steps, batch_size)

        model.train = train  # type: ignore[method-assign]


def test_temperature_follows_the_entropy_gap_in_both_directions_with_the_soft_bound() -> None:
    """alpha rises while the entropy is below the target and falls once it is above: the loop is closed."""
    kwargs: dict[str, Any] = {"log_std_init": -4.8, "log_std_min": -5.0, "log_std_max": -1.0, "log_std_bound": "tanh"}
    model = IRRL(
        "MlpPolicy",
        LinearTask(),
        seed=0,
        learning_rate=1e-3,
        actor_learning_rate=1e-3,
        ent_coef="auto_0.1",
        target_entropy=-2.0,
        policy_kwargs=dict(kwargs, net_arch=[32, 32]),
    )
    log = EntropyLog(model)
    model.learn(3000)
    entropy, alpha = np.array(log.entropy), np.array(log.alpha)
    assert entropy[:20].mean() < -2.0 - 3.0  # starts far below the target
    below = np.flatnonzero(entropy < -2.0)
    assert np.all(np.diff(alpha[: below[0] + 1]) >= 0) if below[0] > 0 else True
    first_above = int(np.flatnonzero(entropy > -2.0)[0])
    assert alpha[first_above] > alpha[0]  # alpha grew while the entropy was below the target
    assert entropy[-500:].mean() > -2.0  # the log-std moved up through the target (it was not frozen)
    assert alpha[-1] < alpha[first_above]  # and alpha falls while the entropy is above it


@pytest.mark.parametrize("bound", ["clamp", "tanh"])
def test_a_log_std_above_the_cap_is_frozen_by_the_clamp_only(bound: str) -> None:
    """The review's finding: with the hard clamp, a pre-clamp log-std above the cap gets no gradient at all, so the
    head never moves and log_std_init has no effect; the soft bound keeps it learning."""
    init = 1.0 if bound == "clamp" else -1.01  # clamp: the raw value sits 2 above the cap of -1
    kwargs: dict[str, Any] = {"log_std_init": init, "log_std_min": -5.0, "log_std_max": -1.0, "log_std_bound": bound}
    model = IRRL("MlpPolicy", LinearTask(), seed=0, policy_kwargs=dict(kwargs, net_arch=[16, 16]))
    with th.no_grad():
        model.actor.log_std.weight.mul_(0.01)  # every state's raw log-std close to the bias
    before = model.actor.log_std.bias.detach().clone()
    model.learn(300)
    moved = float((model.actor.log_std.bias.detach() - before).abs().max())
    if bound == "clamp":
        assert moved == 0.0
    else:
        assert moved > 1e-3


# ------------------------------------------------------------------------------------------ input normalization
def test_welford_batch_update_matches_numpy() -> None:
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, (57, 4))
    stats = WelfordStatistics((4,))
    for chunk in np.array_split(data, [1, 2, 10, 30, 30]):
        stats.update_batch(th.as_tensor(chunk))
    np.testing.assert_allclose(stats.mean.numpy(), data.mean(0), rtol=1e-12)
    np.testing.assert_allclose(stats.var.numpy(), data.var(0, ddof=1), rtol=1e-12)
    assert float(stats.count) == 57


def test_input_normalizer_learns_from_acted_on_observations_valid_rows_only() -> None:
    """Statistics: every observation acted on while learning (valid pedestrian rows only), nothing from predict
    or evaluation; robot and humans normalized, base_action and mask untouched, padded rows zero."""
    env = ObservationLog(_crowd(n_humans=3, max_humans=5))
    model = IRRL("GNNPolicy", env, seed=0, policy_kwargs=dict(SMALL_GNN, normalize_inputs=True))
    normalizer = model.policy.obs_normalizer
    assert isinstance(normalizer, InputNormalizer)
    assert model.actor.obs_normalizer is normalizer and model.critic.obs_normalizer is normalizer
    assert sorted(normalizer.keys) == ["humans", "robot"] and normalizer.row_keys == {"humans"}
    model.learn(150)
    acted = env.acted_on[:150]
    robots = np.stack([o["robot"] for o in acted]).astype(np.float64)
    rows = np.concatenate([o["humans"][o["mask"] > 0.5] for o in acted]).astype(np.float64)
    assert rows.shape[0] == 3 * 150  # the 2 padded rows of every observation are left out
    for key, data in (("robot", robots), ("humans", rows)):
        stats = normalizer.stats[key]
        assert float(stats.count) == data.shape[0]
        np.testing.assert_allclose(stats.mean.numpy(), data.mean(0), rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(stats.var.numpy(), data.var(0, ddof=1), rtol=1e-5, atol=1e-9)
    before = {k: v.clone() for k, v in normalizer.state_dict().items()}
    obs = env.reset(seed=5)[0]
    for _ in range(5):
        model.predict(obs, deterministic=True)
        model.predict(obs, deterministic=False)
    assert all(th.equal(before[k], v) for k, v in normalizer.state_dict().items())  # frozen outside learning
    # the transformation by hand
    batch = {k: th.as_tensor(v)[None] for k, v in obs.items()}
    out = normalizer(batch)
    for key in ("robot", "humans"):
        stats = normalizer.stats[key]
        std = np.sqrt(np.maximum(stats.var.numpy(), 1e-4))
        expected = np.clip((obs[key] - stats.mean.numpy()) / std, -10.0, 10.0)
        if key == "humans":
            expected = expected * obs["mask"][:, None]
        np.testing.assert_allclose(out[key][0].numpy(), expected, rtol=1e-5, atol=1e-5)
    assert np.all(out["humans"][0, 3:].numpy() == 0.0)
    assert out["base_action"] is batch["base_action"] and out["mask"] is batch["mask"]


def test_input_normalizer_on_a_box_observation_and_its_errors() -> None:
    env = ObservationLog(LinearTask())
    model = IRRL("MlpPolicy", env, seed=1, policy_kwargs={"normalize_inputs": True, "net_arch": [16, 16]})
    model.learn(100)
    data = np.stack(env.acted_on[:100]).astype(np.float64)
    stats = model.policy.obs_normalizer.stats["obs"]  # type: ignore[union-attr]
    np.testing.assert_allclose(stats.mean.numpy(), data.mean(0), rtol=1e-6)
    np.testing.assert_allclose(stats.var.numpy(), data.var(0, ddof=1), rtol=1e-5)
    space = _crowd().observation_space
    with pytest.raises(ValueError, match="mask"):
        InputNormalizer(space, keys=["mask"])
    with pytest.raises(ValueError, match="keys"):
        InputNormalizer(space)
    with pytest.raises(ValueError, match="min_variance"):
        InputNormalizer(env.observation_space, min_variance=0.0)


# ---------------------------------------------------------------------------------------------- averaged actor
def test_averaged_actor_is_the_moving_average_of_the_online_actor_and_deploys() -> None:
    tau = 0.05
    model = IRRL("MlpPolicy", LinearTask(), seed=2, actor_averaging=tau, policy_kwargs={"net_arch": [16, 16]})
    average = model.policy.actor_average
    assert average is not None and all(not p.requires_grad for p in average.parameters())
    assert not any(p is q for p in average.parameters() for q in model.actor.optimizer.param_groups[0]["params"])
    reference = [p.detach().double().clone() for p in model.actor.parameters()]
    original = model.train

    def train(gradient_steps: int, batch_size: int) -> None:
        original(gradient_steps, batch_size)
        for ref, p in zip(reference, model.actor.parameters(), strict=True):
            ref += tau * (p.detach().double() - ref)

    model.train = train  # type: ignore[method-assign]
    model.learn(300)
    for ref, p in zip(reference, average.parameters(), strict=True):
        np.testing.assert_allclose(p.detach().double().numpy(), ref.numpy(), rtol=1e-4, atol=1e-6)
    # deterministic predictions use the average, stochastic ones the learning actor's distribution
    obs = np.array([1.0, 2.5, 3.0], np.float32)
    with th.no_grad():
        expected = th.tanh(average.dist_params(th.as_tensor(obs)[None])[0])[0].numpy()
        online = th.tanh(model.actor.dist_params(th.as_tensor(obs)[None])[0])[0].numpy()
    action, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(action, expected, rtol=1e-6, atol=1e-7)
    assert np.abs(online - expected).max() > 1e-4  # the two differ after 300 updates


def test_averaged_actor_and_residual_mean_carry_no_autograd_graph() -> None:
    """The averaged weights follow the actor without gradient: an autograd chain would grow by a node every step."""
    model = IRRL(
        "MlpPolicy",
        LinearTask(),
        seed=0,
        actor_averaging=0.05,
        residual_penalty=0.1,
        residual_penalty_mean_rate=0.01,
        likelihood_ratio_coef=1.0,
        policy_kwargs={"net_arch": [16, 16]},
    )
    model.learn(60)
    graphs = [name for name, t in model.policy.state_dict(keep_vars=True).items() if t.grad_fn is not None]
    assert graphs == []
    assert all(p.grad_fn is None and not p.requires_grad for p in model._average_params)
    assert model.residual_mean is not None and model.residual_mean.grad_fn is None


def test_averaged_actor_rejects_a_bad_rate() -> None:
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="actor_averaging"):
            IRRL("MlpPolicy", LinearTask(), actor_averaging=bad)


# ------------------------------------------------------------------------------------------ annealed exploration
def test_log_std_cap_moves_linearly_with_progress_bounds_the_samples_and_is_restored(tmp_path: Path) -> None:
    kwargs: dict[str, Any] = {"seed": 1, "log_std_max_final": -3.0, "policy_kwargs": dict(SOFT, net_arch=[16, 16])}
    model = IRRL("MlpPolicy", LinearTask(), **kwargs)
    assert model.actor.log_std_max == -1.0  # progress 1: the policy's own bound
    model._current_progress_remaining = 0.25
    model._apply_exploration_schedule()
    assert model.actor.log_std_max == pytest.approx(-3.0 + 2.0 * 0.25)  # by hand: final + (start - final) p
    caps: list[float] = []
    original = model.train

    def train(gradient_steps: int, batch_size: int) -> None:
        caps.append(model.actor.log_std_max)
        original(gradient_steps, batch_size)

    model.train = train  # type: ignore[method-assign]
    model.learn(200)
    # SB3's progress after step t of 200 is 1 - t / 200: the cap falls by 2 / 200 per step, to -3 at the end
    np.testing.assert_allclose(caps, [-3.0 + 2.0 * (1.0 - t / 200) for t in range(1, 201)], atol=1e-12)
    with th.no_grad():
        _, log_std = model.actor.dist_params(th.randn(256, 3) * 3.0)
    assert float(log_std.max()) <= -3.0 + 1e-6
    model.save(tmp_path / "m.zip")
    loaded = IRRL.load(tmp_path / "m.zip")
    assert loaded.log_std_max_final == -3.0 and loaded.actor.log_std_max == pytest.approx(-3.0)
    assert loaded._log_std_max_start == -1.0  # a new learn() budget anneals from the policy's bound again
    loaded.set_env(LinearTask())
    loaded.learn(10)
    assert loaded.actor.log_std_max == pytest.approx(-3.0)  # progress 0 at the end of the new budget


def test_log_std_cap_schedule_rejects_a_final_bound_outside_the_range() -> None:
    for bad in (-0.5, -5.0, float("nan")):
        with pytest.raises(ValueError, match="log_std_max_final"):
            IRRL("MlpPolicy", LinearTask(), log_std_max_final=bad, policy_kwargs=dict(SOFT, net_arch=[16, 16]))


# ----------------------------------------------------------------------------------------- unclipped critic input
def test_unclipped_critic_action_is_the_literal_sum() -> None:
    env = _crowd()
    model = IRRL("GNNPolicy", env, seed=0, policy_kwargs=dict(SMALL_GNN, clip_critic_action=False))
    obs = {k: th.as_tensor(v)[None] for k, v in env.observation_space.sample().items()}
    obs["base_action"] = th.tensor([[0.9, 0.6]])  # |base| above v_pref = 1
    scaled = th.tensor([[0.5, -1.0]])
    expected = obs["base_action"] + scaled * 0.3
    assert th.allclose(model.critic.action_input(obs, scaled), expected)
    clipped = IRRL("GNNPolicy", env, seed=0, policy_kwargs=dict(SMALL_GNN, clip_critic_action=True))
    assert float(clipped.critic.action_input(obs, scaled).norm()) == pytest.approx(1.0, abs=1e-6)


def test_speed_excess_is_the_part_beyond_the_speed_limit_in_both_frames() -> None:
    env = _crowd()
    model = IRRL("GNNPolicy", env, seed=0, policy_kwargs=SMALL_GNN)
    obs = {k: th.as_tensor(v)[None] for k, v in env.observation_space.sample().items()}
    obs["base_action"] = th.tensor([[0.9, 0.0], [0.0, 0.5]])  # at 0.9 m/s along x; at 0.5 m/s along y
    obs = {k: v.expand(2, *v.shape[1:]) if k != "base_action" else v for k, v in obs.items()}
    actions = th.tensor([[1.0, 0.0], [0.0, 1.0]])  # +0.3 m/s along x (0.2 beyond v_pref = 1); +0.3 along y (inside)
    excess = model.critic.speed_excess(obs, actions)
    assert th.allclose(excess, th.tensor([[0.2, 0.0], [0.0, 0.0]]), atol=1e-6)
    # in the base's frame the first component is along the base: (1, 0) is +0.3 m/s along each base action (its
    # unit vector softened, sb3_irrl.common.residual_frame)
    base_env = ResidualActionWrapper(
        gym.make("sb3_irrl/CircleCrossing-v0", human_policy="sfm"),
        base_policy="sfm",
        residual_scale=0.3,
        residual_frame="base",
    )
    along = IRRL("GNNPolicy", base_env, seed=0, policy_kwargs=SMALL_GNN).critic.speed_excess(obs, th.tensor([[1.0, 0.0]] * 2))
    assert th.allclose(along, th.tensor([[0.2, 0.0], [0.0, 0.0]]), atol=1e-3)
    # |u| = |(0.9, 0.6) + (0.3, -0.3)| = |(1.2, 0.3)| = 1.2369; the excess is (|u| - 1) u / |u|
    obs["base_action"] = th.tensor([[0.9, 0.6], [0.9, 0.6]])
    u = th.tensor([1.2, 0.3])
    expected = (u.norm() - 1.0) * u / u.norm()
    assert th.allclose(model.critic.speed_excess(obs, th.tensor([[1.0, -1.0]] * 2))[0], expected, atol=1e-6)


def test_speed_excess_penalty_reads_the_executed_samples_excess_and_pulls_it_back_radially(tmp_path: Path) -> None:
    import sb3_irrl.algorithms.irrl.step as step_module

    env = _crowd()
    calls: list[tuple[Any, ...]] = []
    real = step_module.irrl_update

    def spy(*args: Any, **kwargs: Any) -> Any:
        calls.append(args)
        return real(*args, **kwargs)

    model = IRRL("GNNPolicy", env, seed=0, speed_excess_penalty=3.0, policy_kwargs=SMALL_GNN)
    step_module.irrl_update = spy  # type: ignore[assignment]
    try:
        model.learn(200)
    finally:
        step_module.irrl_update = real  # type: ignore[assignment]
    beyond = 0
    for args in calls:
        obs, actions, excess, kappa = args[3], args[4], args[-2], args[-1]
        assert kappa == 3.0 and excess is not None
        # by hand: excess = u - clip_norm(u, 1) with u = base + 0.3 a (v_pref = 1, residual scale 0.3)
        a = actions.detach().clone().requires_grad_(True)
        u = obs["base_action"] + 0.3 * a
        by_hand = u - u / u.norm(dim=-1, keepdim=True).clamp_min(1.0)
        assert th.allclose(excess.detach(), by_hand.detach(), atol=1e-6)
        norm = float(u.detach().norm())
        if norm > 1.0 + 1e-3:
            beyond += 1
            # the penalty's gradient in a: 2 kappa (|u| - 1) * 0.3 * u / |u|, back toward the speed limit
            (grad,) = th.autograd.grad(3.0 * (by_hand * by_hand).sum(), a)
            assert th.allclose(grad, 2.0 * 3.0 * (norm - 1.0) * 0.3 * u.detach() / norm, atol=1e-6)
    assert beyond >= 5  # exploration around a base at full speed crosses the limit (7 of these 200 steps)
    model.save(tmp_path / "m.zip")
    assert IRRL.load(tmp_path / "m.zip").speed_excess_penalty == 3.0


def test_speed_excess_penalty_needs_the_residual_framework_and_a_valid_value() -> None:
    with pytest.raises(ValueError, match="speed_excess_penalty"):
        IRRL("MlpPolicy", LinearTask(), speed_excess_penalty=1.0, policy_kwargs={"net_arch": [16, 16]})
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="speed_excess_penalty"):
            IRRL("GNNPolicy", _crowd(), speed_excess_penalty=bad, policy_kwargs=SMALL_GNN)


def test_residual_critic_input_reads_base_and_residual_side_by_side(tmp_path: Path) -> None:
    from sb3_irrl.policies.actor_critic import QCritic, penultimate_normalize

    env = _crowd()
    model = IRRL("GNNPolicy", env, seed=0, policy_kwargs=dict(SMALL_GNN, critic_residual_input=True))
    critic = model.critic
    obs = {k: th.as_tensor(v)[None] for k, v in env.observation_space.sample().items()}
    obs["base_action"] = th.tensor([[0.9, 0.6]])
    scaled = th.tensor([[0.5, -1.0]], requires_grad=True)
    # by hand: Q = w . normalize(MLP(features ++ base ++ a)) + b, the residual in [-1, 1] units, no clipping
    assert critic.obs_normalizer is not None  # the crowd defaults normalize the inputs, base action excepted
    features = critic.extract_features(critic.obs_normalizer(obs), critic.features_extractor)
    manual = critic.q(penultimate_normalize(critic.latent_q(th.cat((features, obs["base_action"], scaled), dim=1))))
    q = critic(obs, scaled)
    assert th.allclose(q, manual)
    # a residual whose sum with the base is beyond the speed limit still moves Q (no clip in the input)
    (dq_da,) = th.autograd.grad(q.sum(), scaled)
    assert float(dq_da.abs().min()) > 0.0
    model.save(tmp_path / "m.zip")
    assert IRRL.load(tmp_path / "m.zip").critic.residual_input
    with pytest.raises(ValueError, match="residual_input"):
        QCritic(
            gym.spaces.Box(-1.0, 1.0, (3,)),
            gym.spaces.Box(-1.0, 1.0, (2,)),
            [8],
            model.critic.features_extractor,
            8,
            residual_input=True,
        )


# -------------------------------------------------------------------------------------------------- save/load
def test_every_stabiliser_is_saved_and_continues_exactly(tmp_path: Path) -> None:
    kwargs: dict[str, Any] = {
        "seed": 4,
        "actor_averaging": 0.01,
        "noise_correlation": 0.5,
        "policy_kwargs": dict(SMALL_GNN, **SOFT, normalize_inputs=True, clip_critic_action=False),
    }
    model = IRRL("GNNPolicy", _crowd(), **kwargs)
    model.learn(120)
    model.save(tmp_path / "m.zip")
    loaded = IRRL.load(tmp_path / "m.zip", env=_crowd())
    assert loaded.policy.actor_average is not None and loaded.policy.obs_normalizer is not None
    assert loaded.actor.obs_normalizer is loaded.policy.obs_normalizer
    assert loaded.policy.actor_average.obs_normalizer is loaded.policy.obs_normalizer
    assert_same_state(learner_state(model), learner_state(loaded))
    for m in (model, loaded):
        m._last_obs = None  # type: ignore[assignment]  # both restart from an equally seeded episode
        m.set_random_seed(7)
        m.learn(80, reset_num_timesteps=False)
    assert_same_state(learner_state(model), learner_state(loaded))
    assert float(model.policy.obs_normalizer.stats["robot"].count) == 200  # type: ignore[union-attr]


# ---------------------------------------------------------------------------------------------------- defaults
def test_gnn_policy_defaults_are_the_crowd_settings_and_mlp_keeps_avg() -> None:
    from stable_baselines3.common.utils import LinearSchedule

    from sb3_irrl.algorithms.irrl.defaults import AVG_DEFAULTS, CROWD_DEFAULTS
    from sb3_irrl.controllers import SocialForcePolicy
    from sb3_irrl.envs import CrowdNavEnv

    env = ResidualActionWrapper(CrowdNavEnv(human_policy="sfm"), SocialForcePolicy())
    assert env.action_space.high.tolist() == pytest.approx([0.3, 0.3])  # the wrapper's default residual
    model = IRRL("GNNPolicy", env, policy_kwargs={"features_extractor_kwargs": {"hidden_dim": 16}})
    assert isinstance(model.actor_learning_rate, LinearSchedule)
    assert model.actor_lr_schedule(1.0) == pytest.approx(2e-4) and model.actor_lr_schedule(0.0) == 0.0
    assert model.learning_rate == CROWD_DEFAULTS["learning_rate"] and model.ent_coef == "auto_0.03"
    assert model.noise_correlation == 0.995 and model.actor_averaging == 1e-3 and model.residual_penalty == 0.01
    assert model.likelihood_ratio_coef == 5.0 and model.likelihood_ratio_lambda == 0.99 and model.gamma == 0.995
    assert model.action_gradient_coef == 1.0 and model.advantage_centering == 1e-3
    assert model.critic.residual_frame == "world"  # the wrapper's default frame
    # without the likelihood-ratio term there is nothing to center
    off = IRRL("GNNPolicy", env, likelihood_ratio_coef=0.0, policy_kwargs={"features_extractor_kwargs": {"hidden_dim": 16}})
    assert off.advantage_centering == 0.0 and off.gamma == 0.995
    assert model.policy.actor_average is not None and model.policy.obs_normalizer is not None
    assert model.actor.log_std_bound == "tanh" and model.critic.clip_action
    # the user's nested entries are merged over the defaults, not in place of them
    assert model.actor.features_extractor.robot_skip and model.actor.features_extractor.embed.embed_dim == 16
    mlp = IRRL("MlpPolicy", LinearTask())
    assert mlp.learning_rate == AVG_DEFAULTS["learning_rate"] and mlp.actor_learning_rate == 0.0063
    assert mlp.policy.actor_average is None and mlp.policy.obs_normalizer is None
    assert mlp.actor.log_std_bound == "clamp" and mlp.ent_coef == "auto_0.1" and mlp.residual_penalty == 0.0
    assert mlp.likelihood_ratio_coef == 0.0 and mlp.action_gradient_coef == 1.0 and mlp.gamma == 0.99


def test_a_model_saved_before_the_stabilisers_existed_loads_with_its_own_settings() -> None:
    """experiments/results/robot_pretrain/sfm_seed0_model.zip was written by the previous format."""
    path = Path(__file__).resolve().parents[1] / "experiments" / "results" / "robot_pretrain" / "sfm_seed0_model.zip"
    model = IRRL.load(path)
    assert model.actor_averaging == 0.0 and model.noise_correlation == 0.0 and model.residual_penalty == 0.0
    assert model.policy.actor_average is None and model.policy.obs_normalizer is None
    assert model.actor.log_std_bound == "clamp"
    env = _crowd(n_humans=2, max_humans=2)
    model.set_env(env)
    obs = env.reset(seed=0)[0]
    action, _ = model.predict(obs, deterministic=True)
    assert np.isfinite(action).all() and np.abs(action).max() > 0.0  # a trained residual, not the zero start


# ------------------------------------------------------------------------------------------ actor-only optimizer
def test_actor_optimizer_kwargs_apply_to_the_actor_only_and_are_saved(tmp_path: Path) -> None:
    kwargs = dict(SMALL_GNN, optimizer_kwargs={"betas": (0.9, 0.999)}, actor_optimizer_kwargs={"betas": (0.99, 0.999)})
    model = IRRL("GNNPolicy", _crowd(), seed=0, policy_kwargs=kwargs)
    assert model.actor.optimizer.param_groups[0]["betas"] == (0.99, 0.999)
    assert model.critic.optimizer.param_groups[0]["betas"] == (0.9, 0.999)
    model.learn(1)
    # after Adam's first step m = (1 - beta1) g and v = (1 - beta2) g^2, so m^2 / v = (1 - beta1)^2 / (1 - beta2):
    # 0.1 for the actor's beta1 = 0.99, 10 for the critic's 0.9
    for optimizer, ratio in ((model.actor.optimizer, 0.1), (model.critic.optimizer, 10.0)):
        for state in optimizer.state.values():
            moved = state["exp_avg_sq"] > 1e-20
            if bool(moved.any()):
                measured = state["exp_avg"][moved].square() / state["exp_avg_sq"][moved]
                assert th.allclose(measured, th.full_like(measured, ratio), rtol=1e-3)
    model.learn(60, reset_num_timesteps=False)
    model.save(tmp_path / "m.zip")
    loaded = IRRL.load(tmp_path / "m.zip", env=_crowd())
    assert loaded.actor.optimizer.param_groups[0]["betas"] == (0.99, 0.999)
    assert loaded.critic.optimizer.param_groups[0]["betas"] == (0.9, 0.999)
    assert_same_state(learner_state(model), learner_state(loaded))
