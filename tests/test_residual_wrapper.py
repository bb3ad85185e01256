"""ResidualActionWrapper: executed = clip(base + residual), exact zero-residual replay, SB3 compatibility."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.env_checker import check_env

from sb3_irrl.controllers import LinearPolicy, ORCAPolicy, SocialForcePolicy
from sb3_irrl.envs import CrowdNavEnv
from sb3_irrl.wrappers import ResidualActionWrapper, clip_norm, make_base_policy

torch.set_num_threads(1)


class StandInEnv(gym.Env):
    """Tiny env with the contract's Dict layout: a point that moves with the executed action."""

    def __init__(self, v_pref=1.0, max_humans=3, horizon=20):
        self.v_pref = v_pref
        self.horizon = horizon
        self.observation_space = spaces.Dict(
            {
                "robot": spaces.Box(-100, 100, (5,), np.float32),
                "humans": spaces.Box(-100, 100, (max_humans, 4), np.float32),
                "mask": spaces.Box(0, 1, (max_humans,), np.float32),
            }
        )
        self.action_space = spaces.Box(-v_pref, v_pref, (2,), np.float32)
        self.received = []

    def _obs(self):
        goal = self.goal - self.pos
        robot = np.array([goal[0], goal[1], np.arctan2(goal[1], goal[0]), *self.vel], dtype=np.float32)
        humans = np.zeros((3, 4), dtype=np.float32)
        humans[0, :2] = np.array([1.0, 1.0]) - self.pos
        mask = np.array([1, 0, 0], dtype=np.float32)
        return {"robot": robot, "humans": humans, "mask": mask}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = np.zeros(2)
        self.vel = np.zeros(2)
        self.goal = np.array([3.0, 0.5])
        self.t = 0
        self.received = []
        return self._obs(), {}

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        self.received.append(action.copy())
        self.vel = action
        self.pos = self.pos + 0.25 * action
        self.t += 1
        done = bool(np.linalg.norm(self.goal - self.pos) < 0.3)
        return self._obs(), float(done), done, self.t >= self.horizon and not done, {"is_success": done}


class ConstantPolicy:
    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)
        self.resets = 0

    def __call__(self, obs):
        return self.action

    def reset(self):
        self.resets += 1


def test_spaces_and_default_residual_scale():
    env = ResidualActionWrapper(StandInEnv(v_pref=0.7), ConstantPolicy([0.1, 0.2]))
    assert env.action_space == spaces.Box(-0.21, 0.21, (2,), np.float32)  # 0.3 v_pref
    assert env.observation_space["base_action"] == spaces.Box(-0.7, 0.7, (2,), np.float32)
    assert env.observation_space["base_action"].high[0] == pytest.approx(0.7)
    assert set(env.observation_space.spaces) == {"robot", "humans", "mask", "base_action"}
    env = ResidualActionWrapper(StandInEnv(), ConstantPolicy([0.1, 0.2]), residual_scale=0.3)
    assert env.action_space.high.tolist() == pytest.approx([0.3, 0.3])


def test_executed_action_is_clipped_sum():
    base = ConstantPolicy([0.6, 0.0])
    inner = StandInEnv(v_pref=1.0)
    env = ResidualActionWrapper(inner, base, residual_scale=1.0)
    obs, info = env.reset()
    assert base.resets == 1
    np.testing.assert_allclose(obs["base_action"], [0.6, 0.0], rtol=1e-6)
    np.testing.assert_allclose(info["base_action"], [0.6, 0.0], rtol=1e-6)
    # inside the disc: plain sum
    _, _, _, _, info = env.step(np.array([0.3, 0.2], dtype=np.float32))
    np.testing.assert_allclose(info["executed_action"], [0.9, 0.2], rtol=1e-6)
    np.testing.assert_allclose(inner.received[-1], [0.9, 0.2], rtol=1e-6)
    np.testing.assert_allclose(info["base_action"], [0.6, 0.0], rtol=1e-6)
    np.testing.assert_allclose(info["residual_action"], [0.3, 0.2], rtol=1e-6)
    # outside the disc: scaled back onto |u| = v_pref, same direction
    _, _, _, _, info = env.step(np.array([0.8, 0.5], dtype=np.float32))
    expected = np.array([1.4, 0.5]) / np.hypot(1.4, 0.5)
    np.testing.assert_allclose(info["executed_action"], expected, rtol=1e-6)
    assert np.linalg.norm(inner.received[-1]) <= 1.0
    # residual outside its box is clipped to residual_scale first
    _, _, _, _, info = env.step(np.array([-3.0, 0.0], dtype=np.float32))
    np.testing.assert_allclose(info["residual_action"], [-1.0, 0.0])
    np.testing.assert_allclose(info["executed_action"], [-0.4, 0.0], rtol=1e-6)


def test_base_frame_residual_runs_along_and_across_the_base_action():
    # base (0, 0.5): heading +y; e = base / sqrt(0.25 + 0.05^2), e_perp = e rotated +90 degrees = (-|e|, 0)
    inner = StandInEnv(v_pref=1.0)
    env = ResidualActionWrapper(inner, ConstantPolicy([0.0, 0.5]), residual_scale=0.3, residual_frame="base")
    env.reset()
    shrink = 0.5 / np.sqrt(0.25 + 0.05**2)
    _, _, _, _, info = env.step(np.array([-0.1, 0.2], dtype=np.float32))  # 0.1 slower, 0.2 to the left
    np.testing.assert_allclose(info["executed_action"], [-0.2 * shrink, 0.5 - 0.1 * shrink], rtol=1e-6)
    np.testing.assert_allclose(info["residual_action"], [-0.1, 0.2], rtol=1e-6)  # as the agent gave it
    # the components are clipped to residual_scale before the rotation
    _, _, _, _, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))
    np.testing.assert_allclose(info["executed_action"], [0.0, 0.5 - 0.3 * shrink], rtol=1e-6, atol=1e-7)
    # the same residual is the same correction for another heading: base (0.5, 0) moves it to the x axis
    env = ResidualActionWrapper(StandInEnv(), ConstantPolicy([0.5, 0.0]), residual_scale=0.3, residual_frame="base")
    env.reset()
    _, _, _, _, info = env.step(np.array([-0.1, 0.2], dtype=np.float32))
    np.testing.assert_allclose(info["executed_action"], [0.5 - 0.1 * shrink, 0.2 * shrink], rtol=1e-6)
    # a base at rest: the frame shrinks to nothing and the residual with it
    env = ResidualActionWrapper(StandInEnv(), ConstantPolicy([0.0, 0.0]), residual_scale=0.3, residual_frame="base")
    env.reset()
    _, _, _, _, info = env.step(np.array([0.3, 0.3], dtype=np.float32))
    np.testing.assert_array_equal(info["executed_action"], [0.0, 0.0])
    with pytest.raises(ValueError, match="residual_frame"):
        ResidualActionWrapper(StandInEnv(), ConstantPolicy([0.5, 0.0]), residual_frame="robot")


def test_base_action_outside_disc_is_clipped():
    env = ResidualActionWrapper(StandInEnv(v_pref=1.0), ConstantPolicy([3.0, 4.0]))
    obs, _ = env.reset()
    np.testing.assert_allclose(obs["base_action"], [0.6, 0.8], rtol=1e-6)
    assert env.observation_space.contains(obs)


def test_clip_norm_stays_inside_disc():
    rng = np.random.default_rng(1)
    vectors = rng.normal(size=(2000, 2)) * 3
    out = clip_norm(vectors, 1.0)
    assert out.dtype == np.float32
    assert np.all(np.linalg.norm(out.astype(np.float64), axis=-1) <= 1.0)
    inside = np.array([0.3, -0.4], dtype=np.float32)
    np.testing.assert_array_equal(clip_norm(inside, 1.0), inside)


@pytest.mark.parametrize("human_policy", ["orca", "sfm"])
def test_zero_residual_reproduces_base_episode_exactly(human_policy):
    for case in range(3):
        base = SocialForcePolicy()
        plain = CrowdNavEnv(human_policy=human_policy)
        obs, _ = plain.reset(options={"case": case})
        plain_obs, plain_rewards, done = [obs], [], False
        while not done:
            obs, reward, terminated, truncated, info = plain.step(base(obs))
            plain_obs.append(obs)
            plain_rewards.append(reward)
            done = terminated or truncated
        plain_outcome = plain.outcome

        wrapped = ResidualActionWrapper(CrowdNavEnv(human_policy=human_policy), SocialForcePolicy())
        obs, _ = wrapped.reset(options={"case": case})
        wrapped_obs, wrapped_rewards, done = [obs], [], False
        while not done:
            obs, reward, terminated, truncated, info = wrapped.step(np.zeros(2, dtype=np.float32))
            np.testing.assert_array_equal(info["executed_action"], info["base_action"])
            wrapped_obs.append(obs)
            wrapped_rewards.append(reward)
            done = terminated or truncated
        assert wrapped.unwrapped.outcome == plain_outcome
        assert wrapped_rewards == plain_rewards
        assert len(wrapped_obs) == len(plain_obs)
        for a, b in zip(plain_obs, wrapped_obs, strict=True):
            for key in a:
                np.testing.assert_array_equal(a[key], b[key])
            np.testing.assert_array_equal(b["base_action"], base(a))


def test_base_policy_by_name():
    assert isinstance(make_base_policy("sfm"), SocialForcePolicy)
    assert isinstance(make_base_policy("orca", time_step=0.25), ORCAPolicy)
    assert isinstance(make_base_policy("linear"), LinearPolicy)
    assert isinstance(make_base_policy("sb3_irrl.controllers:SocialForcePolicy", tau=0.4), SocialForcePolicy)
    env = ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), "sfm", base_policy_kwargs={"repulsion_strength": 3.0})
    assert env.base_policy.repulsion_strength == 3.0
    with pytest.raises(ValueError, match="unknown base_policy"):
        make_base_policy("nonsense")


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="Dict observation"):
        ResidualActionWrapper(gym.make("Pendulum-v1"), ConstantPolicy([0.0, 0.0]))
    with pytest.raises(ValueError, match="residual_scale"):
        ResidualActionWrapper(StandInEnv(), ConstantPolicy([0.0, 0.0]), residual_scale=-1.0)
    with pytest.raises(ValueError, match="already"):
        ResidualActionWrapper(ResidualActionWrapper(StandInEnv(), ConstantPolicy([0.0, 0.0])), ConstantPolicy([0.0, 0.0]))
    env = ResidualActionWrapper(StandInEnv(), ConstantPolicy([0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        env.reset()


def test_check_env_on_wrapped_crowdnav():
    check_env(ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), SocialForcePolicy()), warn=True)
    check_env(ResidualActionWrapper(StandInEnv(), SocialForcePolicy()), warn=True)


@pytest.mark.parametrize("algo", [SAC, TD3, PPO])
def test_stock_sb3_algorithms_run_on_wrapped_env(algo):
    env = ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), SocialForcePolicy())
    kwargs = {"policy_kwargs": {"net_arch": [32, 32]}, "seed": 0}
    if algo is PPO:
        kwargs.update(n_steps=64, batch_size=32, n_epochs=1)
    else:
        kwargs.update(learning_starts=50, buffer_size=1000, batch_size=32)
    model = algo("MultiInputPolicy", env, **kwargs)
    model.learn(300)
    assert model.num_timesteps >= 300
    obs, _ = env.reset(options={"case": 0})
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
