"""BatchedIRRL: K IRRL learners stacked on a seed axis reproduce K separate IRRL runs, and export as IRRL zips."""

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conftest import assert_same_state, learner_state

from sb3_irrl import IRRL
from sb3_irrl.algorithms.irrl import BatchedIRRL
from sb3_irrl.controllers import SocialForcePolicy
from sb3_irrl.envs import CrowdNavEnv
from sb3_irrl.wrappers import ResidualActionWrapper


def crowd_model(seed: int, **kwargs: Any) -> IRRL:
    """The design card's learner: IRRL("GNNPolicy", ResidualActionWrapper(CrowdNavEnv(...), SocialForcePolicy()))."""
    env = ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), SocialForcePolicy())
    return IRRL("GNNPolicy", env, seed=seed, **kwargs)


def pendulum_model(seed: int) -> IRRL:
    return IRRL("MlpPolicy", gym.make("Pendulum-v1"), seed=seed, policy_kwargs={"net_arch": [32, 32]})


def max_parameter_gap(a: IRRL, b: IRRL) -> float:
    return max(float((p - q).detach().abs().max()) for p, q in zip(a.policy.parameters(), b.policy.parameters(), strict=True))


def assert_same_learners(separate: IRRL, batched: IRRL, tol: float) -> None:
    assert max_parameter_gap(separate, batched) <= tol
    for opt_a, opt_b in (
        (separate.actor.optimizer, batched.actor.optimizer),
        (separate.critic.optimizer, batched.critic.optimizer),
        (separate.ent_coef_optimizer, batched.ent_coef_optimizer),
    ):
        assert opt_a is not None and opt_b is not None
        for state_a, state_b in zip(opt_a.state_dict()["state"].values(), opt_b.state_dict()["state"].values(), strict=True):
            for key in ("step", "exp_avg", "exp_avg_sq"):  # relative to the largest moment (1 at least)
                scale = max(1.0, float(state_a[key].abs().max()))
                assert float((state_a[key] - state_b[key]).abs().max()) <= tol * scale, key
    assert abs(float((separate.log_ent_coef - batched.log_ent_coef).detach())) <= tol  # type: ignore[operator]
    td_a, td_b = separate.td_scaler.state_dict(), batched.td_scaler.state_dict()
    assert td_a["reward"]["count"] == td_b["reward"]["count"] and td_a["return_sq"]["count"] == td_b["return_sq"]["count"]
    assert td_a["sigma"] == pytest.approx(td_b["sigma"], rel=0.0, abs=tol)
    assert (separate.num_timesteps, separate._n_updates, separate._episode_num) == (
        batched.num_timesteps,
        batched._n_updates,
        batched._episode_num,
    )
    noise_a, noise_b = separate.exploration_noise, batched.exploration_noise
    assert (noise_a is None) == (noise_b is None)
    if noise_a is not None and noise_b is not None:
        assert float((noise_a - noise_b).abs().max()) <= tol
    assert [info["r"] for info in separate.ep_info_buffer] == pytest.approx([info["r"] for info in batched.ep_info_buffer])


def test_batched_crowd_learners_match_separate_runs_in_float64(float64: None) -> None:
    seeds, steps = [0, 1, 2, 3], 500
    separate = [crowd_model(seed).learn(steps) for seed in seeds]
    batched = BatchedIRRL.from_seeds(crowd_model, seeds).learn(steps)
    assert batched.n_learners == 4
    gaps = [max_parameter_gap(a, b) for a, b in zip(separate, batched.learners, strict=True)]
    # The batched matmuls round differently (1e-16); the early wide exploration of 500 crowd updates grows that to
    # a few 1e-9 in one learner of four. A wrong term would move the weights by the rates' order (1e-4) in one update.
    assert max(gaps) <= 1e-8, gaps
    for a, b in zip(separate, batched.learners, strict=True):
        assert_same_learners(a, b, 1e-8)
        assert b.policy.actor.mu.weight.dtype == th.float64
    # the learners are different: their own seeds, environments and episodes
    assert max_parameter_gap(batched.learners[0], batched.learners[1]) > 1e-3
    assert sum(a._episode_num for a in separate) > 4


def test_batched_residual_mean_matches_separate_runs_and_is_saved(float64: None, tmp_path: Path) -> None:
    # the penalty toward the running mean of the residual: one more piece of learner state, stacked and exported
    def make(seed: int) -> IRRL:
        return crowd_model(seed, residual_penalty=0.05, residual_penalty_mean_rate=0.01)

    seeds, steps = [0, 1], 200
    separate = [make(seed).learn(steps) for seed in seeds]
    batched = BatchedIRRL.from_seeds(make, seeds).learn(steps)
    for a, b in zip(separate, batched.learners, strict=True):
        assert_same_learners(a, b, 1e-9)
        assert a.residual_mean is not None and b.residual_mean is not None
        assert float(a.residual_mean.abs().max()) > 1e-4
        assert float((a.residual_mean - b.residual_mean).abs().max()) <= 1e-12
    batched.save(1, str(tmp_path / "seed1.zip"))
    env = ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), SocialForcePolicy())
    loaded = IRRL.load(tmp_path / "seed1.zip", env=env)
    assert loaded.residual_penalty_mean_rate == 0.01
    assert_same_state(learner_state(batched.to_irrl(1)), learner_state(loaded))


def test_batched_likelihood_ratio_trace_matches_separate_runs_and_is_saved(float64: None, tmp_path: Path) -> None:
    # the trace of the actor's scores: one more piece of learner state, stacked, restarted per episode and exported
    def make(seed: int) -> IRRL:
        return crowd_model(
            seed, likelihood_ratio_coef=1.0, likelihood_ratio_lambda=0.8, advantage_centering=0.01, action_gradient_coef=0.5
        )

    seeds, steps = [0, 1], 200
    separate = [make(seed).learn(steps) for seed in seeds]
    batched = BatchedIRRL.from_seeds(make, seeds).learn(steps)
    for a, b in zip(separate, batched.learners, strict=True):
        assert_same_learners(a, b, 1e-9)
        assert a.actor_trace is not None and b.actor_trace is not None
        assert max(float(z.abs().max()) for z in a.actor_trace) > 1e-3
        assert max(float((za - zb).abs().max()) for za, zb in zip(a.actor_trace, b.actor_trace, strict=True)) <= 1e-9
        assert a.advantage_mean is not None and b.advantage_mean is not None
        assert abs(float(a.advantage_mean.item())) > 1e-4
        assert float((a.advantage_mean - b.advantage_mean).abs().max()) <= 1e-12
    without = crowd_model(0, likelihood_ratio_coef=0.0).learn(steps)
    assert max_parameter_gap(separate[0], without) > 1e-6  # the term changes the learning
    batched.save(1, str(tmp_path / "seed1.zip"))
    env = ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), SocialForcePolicy())
    loaded = IRRL.load(tmp_path / "seed1.zip", env=env)
    assert loaded.likelihood_ratio_coef == 1.0 and loaded.likelihood_ratio_lambda == 0.8
    assert loaded.advantage_centering == 0.01 and loaded.action_gradient_coef == 0.5
    assert_same_state(learner_state(batched.to_irrl(1)), learner_state(loaded))


def test_batched_stacks_carry_no_autograd_graph() -> None:
    batched = BatchedIRRL.from_seeds(lambda seed: crowd_model(seed, likelihood_ratio_coef=1.0), [0, 1])
    batched.learn(40)
    stacks = {"average": batched._average, "trace": batched._actor_trace or []}
    assert stacks["average"] and stacks["trace"]
    assert {name: [t.grad_fn is not None for t in tensors] for name, tensors in stacks.items()} == {
        name: [False] * len(tensors) for name, tensors in stacks.items()
    }
    batched.sync()
    assert all(p.grad_fn is None for learner in batched.learners for p in learner._average_params)


def test_batched_box_learners_match_separate_runs() -> None:
    # float32 (SB3 preprocesses Box observations to float32): equal up to float32 rounding, which the updates amplify
    seeds, steps = [5, 6], 30
    separate = [pendulum_model(seed).learn(steps) for seed in seeds]
    batched = BatchedIRRL.from_seeds(pendulum_model, seeds).learn(steps)
    for a, b in zip(separate, batched.learners, strict=True):
        assert_same_learners(a, b, 1e-3)


def test_exported_learner_loads_and_continues_as_the_batched_one(tmp_path: Path) -> None:
    batched = BatchedIRRL.from_seeds(crowd_model, [0, 1]).learn(120)
    for k in range(2):
        batched.save(k, str(tmp_path / f"seed{k}.zip"))
    exported = batched.to_irrl(1)
    env = ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), SocialForcePolicy())
    loaded = IRRL.load(tmp_path / "seed1.zip", env=env)
    assert_same_state(learner_state(exported), learner_state(loaded))
    assert not th.equal(batched.learners[0].actor.mu.weight, loaded.actor.mu.weight)
    exported.noise_generator = None  # both continue from torch's global generator
    for model in (exported, loaded):
        model._last_obs = None  # type: ignore[assignment]  # a fresh, equally seeded episode
        model.set_random_seed(11)
        model.learn(60, reset_num_timesteps=False)
    after, after_loaded = learner_state(exported), learner_state(loaded)
    assert_same_state(after, after_loaded)
    assert (after["num_timesteps"], after["_n_updates"]) == (180, 180)


def test_batched_learning_continues_and_stops_on_a_callback() -> None:
    from stable_baselines3.common.callbacks import StopTrainingOnMaxEpisodes

    batched = BatchedIRRL.from_seeds(pendulum_model, [0, 1, 2])
    batched.learn(50)
    batched.learn(30, reset_num_timesteps=False)
    assert [m.num_timesteps for m in batched.learners] == [80, 80, 80]
    assert [m._n_updates for m in batched.learners] == [80, 80, 80]
    assert all(np.isfinite(p.detach().numpy()).all() for m in batched.learners for p in m.policy.parameters())
    callbacks = [StopTrainingOnMaxEpisodes(max_episodes=1) for _ in range(3)]
    batched.learn(None, callbacks=callbacks)  # continual: until a callback stops it (Pendulum episodes: 200 steps)
    assert [m.num_timesteps for m in batched.learners] == [200, 200, 200]


def test_rejects_learners_with_different_shared_options() -> None:
    env = gym.make("Pendulum-v1")
    learners = [IRRL("MlpPolicy", env, seed=0), IRRL("MlpPolicy", gym.make("Pendulum-v1"), seed=1, residual_penalty=0.1)]
    with pytest.raises(ValueError, match="residual_penalty"):
        BatchedIRRL(learners)


@pytest.mark.parametrize("dtype", [th.float32, th.float64])
def test_per_learner_learning_rates_and_step_counts_step_each_learner_as_its_own_adam(dtype: th.dtype) -> None:
    from sb3_irrl.algorithms.irrl.fast_adam import FastAdamStep

    gen = th.Generator().manual_seed(0)
    shapes, n_learners = [(3, 4), (4,)], 3
    own = [[th.randn(shape, generator=gen, dtype=dtype).requires_grad_(True) for shape in shapes] for _ in range(n_learners)]
    # every learner's own fused Adam (the float32 kernel; float64 takes the plain one), learner k steps k times first
    optimizers = [th.optim.Adam(params, lr=1e-2, fused=True) for params in own]
    stacked = [th.stack([params[i].detach() for params in own]).requires_grad_(True) for i in range(len(shapes))]
    for k, params in enumerate(own):
        for _ in range(k):
            grads = [th.randn(p.shape, generator=gen, dtype=dtype) for p in params]
            FastAdamStep(optimizers[k]).step(grads)
    stacked_opt = th.optim.Adam(stacked, lr=1e-2, fused=True)
    for i, param in enumerate(stacked):
        states = [optimizers[k].state[own[k][i]] for k in range(n_learners)]
        stacked_opt.state[param] = {
            "step": th.tensor(0.0),
            "exp_avg": th.stack([s["exp_avg"] if s else th.zeros(shapes[i], dtype=dtype) for s in states]),
            "exp_avg_sq": th.stack([s["exp_avg_sq"] if s else th.zeros(shapes[i], dtype=dtype) for s in states]),
        }
        with th.no_grad():
            param.copy_(th.stack([p[i].detach() for p in own]))
    stepper = FastAdamStep(stacked_opt, learner_steps=[0.0, 1.0, 2.0])
    for step in range(4):
        rates = [1e-2 * (1.0 - 0.1 * (k + step)) for k in range(n_learners)]
        grads = [th.randn((n_learners, *shape), generator=gen, dtype=dtype) for shape in shapes]
        stepper.set_learning_rates(rates)
        stepper.step(grads)
        for k in range(n_learners):
            alone = FastAdamStep(optimizers[k])
            alone.set_learning_rates(rates[k])
            alone.step([g[k] for g in grads])
    for k in range(n_learners):
        assert stepper.learner_step(k) == 4.0 + k
        for i in range(len(shapes)):
            assert th.equal(stacked[i][k], own[k][i]), (k, i)  # bit for bit: the same kernel on learner k's slices
            assert th.equal(stacked_opt.state[stacked[i]]["exp_avg"][k], optimizers[k].state[own[k][i]]["exp_avg"])


def test_per_learner_learning_rates_must_match_the_number_of_learners() -> None:
    from sb3_irrl.algorithms.irrl.fast_adam import FastAdamStep

    stepper = FastAdamStep(th.optim.Adam([th.zeros(3, 2, requires_grad=True)], fused=True))
    with pytest.raises(ValueError, match="2 learning rates for 3 learners"):
        stepper.set_learning_rates([1e-3, 2e-3])


def test_batched_speed_excess_penalty_matches_separate_runs(float64: None) -> None:
    # the penalty on the part of base + residual beyond the speed limit, in the stacked update; both frames
    def make(seed: int, frame: str = "world") -> IRRL:
        env = ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), SocialForcePolicy(), residual_frame=frame)
        return IRRL("GNNPolicy", env, seed=seed, speed_excess_penalty=5.0)

    for frame in ("world", "base"):
        seeds, steps = [0, 1], 200
        separate = [make(seed, frame).learn(steps) for seed in seeds]
        batched = BatchedIRRL.from_seeds(lambda seed, frame=frame: make(seed, frame), seeds).learn(steps)  # type: ignore[misc]
        for a, b in zip(separate, batched.learners, strict=True):
            assert_same_learners(a, b, 1e-9)
        without = crowd_model(0).learn(steps) if frame == "world" else None
        if without is not None:
            assert max_parameter_gap(separate[0], without) > 1e-6  # the penalty changes the learning
