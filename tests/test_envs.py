"""Behaviour of CrowdNavEnv: rewards, collisions, episode ends, frames, determinism, bad input, rendering."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

import sb3_irrl  # noqa: F401  (registers the ids)
from sb3_irrl.controllers import LinearPolicy, ORCAPolicy
from sb3_irrl.envs import CrowdNavEnv, SocialForceCrowd
from sb3_irrl.envs.crowd_models import _social_force_kernel
from sb3_irrl.envs.task import CrowdNavTask

STILL = np.zeros(2, dtype=np.float32)
FORWARD = np.array([1.0, 0.0], dtype=np.float32)  # body frame: straight toward the goal


def static_human_env(x: float, y: float, **kwargs) -> CrowdNavEnv:
    """One pedestrian standing on its own goal at (x, y), ignoring the robot: it never moves."""
    env = CrowdNavEnv(**{"human_policy": "orca", "n_humans": 1, "robot_visible": False, **kwargs})
    env.reset(options={"humans": [[x, y, x, y]]})
    return env


@pytest.mark.parametrize("human_policy", ["orca", "sfm"])
def test_static_human_stays_put(human_policy: str) -> None:
    env = static_human_env(1.0, 0.0, human_policy=human_policy)
    for _ in range(5):
        env.step(STILL)
    np.testing.assert_allclose(env.human_positions, [[1.0, 0.0]], atol=1e-12)


class TestRewardTable:
    """Eq. 1 of the paper (CrowdNav's values), one row at a time, and the priority of the rows."""

    def test_nothing(self) -> None:
        env = static_human_env(3.0, 0.0)
        _, reward, terminated, truncated, info = env.step(STILL)
        assert reward == 0.0 and not terminated and not truncated
        assert info["min_dist"] == pytest.approx(math.hypot(3.0, 4.0) - 0.6)

    def test_discomfort(self) -> None:
        env = static_human_env(0.7, -4.0)  # gap 0.7 - 0.6 = 0.1 < 0.2
        _, reward, terminated, _, info = env.step(STILL)
        assert info["min_dist"] == pytest.approx(0.1)
        assert reward == pytest.approx((0.1 - 0.2) * 0.125)
        assert not terminated

    def test_collision(self) -> None:
        env = static_human_env(0.0, -3.2)  # gap 0.2 m ahead; the robot drives 0.25 m into it
        _, reward, terminated, truncated, info = env.step(FORWARD)
        assert reward == -0.25 and terminated and not truncated
        assert info["collision"] and not info["is_success"] and info["outcome"] == "collision"

    def test_goal(self) -> None:
        env = CrowdNavEnv(human_policy="orca", n_humans=0)
        env.reset(seed=0)
        rewards = []
        terminated = False
        while not terminated:
            _, reward, terminated, truncated, info = env.step(FORWARD)
            rewards.append(reward)
            assert not truncated
        # 8 m at 1 m/s in 0.25 s steps; CrowdNav's goal test is |end - goal| < radius: 31 steps
        assert len(rewards) == 31 and rewards[-1] == 1.0 and sum(rewards[:-1]) == 0.0
        assert info["is_success"] and info["nav_time"] == pytest.approx(7.75)

    def test_collision_beats_goal(self) -> None:
        env = static_human_env(0.0, 4.5)
        env.robot_position = np.array([0.0, 3.8])  # one step from the goal, the human just behind it
        _, reward, terminated, _, info = env.step(FORWARD)
        assert reward == -0.25 and info["collision"] and terminated

    def test_timeout_truncates_with_zero_reward(self) -> None:
        env = static_human_env(0.7, -4.0)  # in discomfort the whole time
        for step in range(1, 98):
            _, reward, terminated, truncated, info = env.step(STILL)
            assert not terminated
            if step < 97:
                assert not truncated and reward < 0
        # CrowdNav ends at global_time >= time_limit - 1: the 97th step, checked before anything else
        assert truncated and reward == 0.0 and info["timeout"] and info["nav_time"] == pytest.approx(24.25)
        with pytest.raises(RuntimeError, match="reset"):
            env.step(STILL)

    def test_timeout_terminates_on_request(self) -> None:
        """timeout_terminates=True: CrowdNav's done at the same step, reward 0, terminated instead of truncated."""
        env = static_human_env(0.7, -4.0, timeout_terminates=True)
        flags = [env.step(STILL)[2:4] for _ in range(97)]
        assert flags[:-1] == [(False, False)] * 96 and flags[-1] == (True, False)


def test_collision_between_steps_is_detected() -> None:
    """A pedestrian crossing the robot within one step collides although both end points are clear."""
    env = static_human_env(-1.0, -4.0)
    env._hv = [[8.0, 0.0]]  # its previous velocity carries it from x=-1 to x=+1 through the robot
    rel_start, rel_end = -1.0, -1.0 + 8.0 * env.time_step
    assert abs(rel_start) - 0.6 > 0 and abs(rel_end) - 0.6 > 0
    _, reward, terminated, _, info = env.step(STILL)
    assert info["collision"] and terminated and reward == -0.25


def test_executed_action_is_clipped_to_v_pref() -> None:
    env = CrowdNavEnv(human_policy="orca", n_humans=0)
    env.reset(seed=0)
    obs, *_ = env.step(np.array([3.0, 4.0], dtype=np.float32))
    np.testing.assert_allclose(obs["robot"][3:], [0.6, 0.8], atol=1e-6)
    np.testing.assert_allclose(env.robot_position, [-0.8 * 0.25, -4.0 + 0.6 * 0.25], atol=1e-12)


def test_observation_frames() -> None:
    """Body frame: x along the robot's heading (world +y). A pedestrian straight ahead appears at +x."""
    env = CrowdNavEnv(human_policy="orca", n_humans=2, max_humans=4, robot_visible=False)
    obs, _ = env.reset(options={"humans": [[0.0, -2.0, 0.0, -2.0], [1.0, -4.0, 1.0, -4.0]]})
    np.testing.assert_allclose(obs["robot"], [8.0, 0.0, 0.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(obs["humans"][0], [2.0, 0.0, 0.0, 0.0], atol=1e-6)  # ahead -> +x
    np.testing.assert_allclose(obs["humans"][1], [0.0, -1.0, 0.0, 0.0], atol=1e-6)  # world +x is the robot's right
    np.testing.assert_array_equal(obs["mask"], [1, 1, 0, 0])
    np.testing.assert_array_equal(obs["humans"][2:], 0.0)
    # moving left in the body frame (= world -x): relative velocity of still humans is the opposite
    obs, *_ = env.step(np.array([0.0, 0.5], dtype=np.float32))
    np.testing.assert_allclose(obs["robot"][3:], [0.0, 0.5], atol=1e-6)
    np.testing.assert_allclose(obs["humans"][0, 2:], [0.0, -0.5], atol=1e-6)
    np.testing.assert_allclose(env.robot_position, [-0.125, -4.0], atol=1e-12)
    assert obs["robot"][2] == pytest.approx(math.atan2(obs["robot"][1], obs["robot"][0]))
    for key, space in env.observation_space.spaces.items():
        assert obs[key].dtype == np.float32 and obs[key].shape == space.shape


@pytest.mark.parametrize("human_policy", ["orca", "sfm"])
@pytest.mark.parametrize("n_humans", [0, 1, 3, 6])
def test_zero_to_max_humans(human_policy: str, n_humans: int) -> None:
    env = CrowdNavEnv(human_policy=human_policy, n_humans=n_humans, max_humans=6)
    obs, _ = env.reset(seed=1)
    assert obs["mask"].sum() == n_humans
    assert np.all(obs["humans"][n_humans:] == 0.0)
    policy = ORCAPolicy()
    for _ in range(200):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        assert all(np.all(np.isfinite(v)) for v in obs.values())
        if terminated or truncated:
            break
    assert info["outcome"] in ("success", "collision", "timeout")
    # fewer humans than the padding, chosen per episode
    obs, _ = env.reset(seed=1, options={"n_humans": min(n_humans, 2)})
    assert obs["mask"].sum() == min(n_humans, 2)


@pytest.mark.parametrize("human_policy", ["orca", "sfm"])
@pytest.mark.parametrize("scenario", ["circle_crossing", "square_crossing"])
def test_determinism_under_seed(human_policy: str, scenario: str) -> None:
    def rollout() -> list[np.ndarray]:
        env = CrowdNavEnv(human_policy=human_policy, scenario=scenario, randomize_attributes=True)
        env.action_space.seed(7)
        obs, _ = env.reset(seed=42)
        frames = [obs["humans"].copy()]
        for _ in range(3):  # several episodes: the env's own generator must carry on identically
            for _ in range(100):
                obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
                frames.append(np.append(obs["humans"].ravel(), reward))
                if terminated or truncated:
                    obs, _ = env.reset()
                    break
        return frames

    first, second = rollout(), rollout()
    assert len(first) == len(second)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)


def test_seeds_differ_and_cases_repeat() -> None:
    env = CrowdNavEnv(human_policy="orca")
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    assert not np.array_equal(a["humans"], b["humans"])
    c, _ = env.reset(options={"case": 10})
    d, _ = env.reset(seed=99, options={"case": 10})
    np.testing.assert_array_equal(c["humans"], d["humans"])
    e, _ = env.reset(options={"case": 10, "phase": "val"})
    assert not np.array_equal(c["humans"], e["humans"])


def test_human_sampling_respects_clearance() -> None:
    env = CrowdNavEnv(human_policy="orca", n_humans=5, randomize_attributes=True)
    for case in range(50):
        env.reset(options={"case": case})
        starts = np.vstack([env.robot_position, env.human_positions])
        goals = np.vstack([env.robot_goal, env.human_goals])
        radii = np.concatenate([[0.3], env.human_radii])
        for i in range(1, 6):
            for j in range(i):
                clearance = radii[i] + radii[j] + 0.2
                assert np.linalg.norm(starts[i] - starts[j]) >= clearance
                assert np.linalg.norm(starts[i] - goals[j]) >= clearance
        assert np.all((env.human_radii >= 0.3) & (env.human_radii <= 0.5))
        assert np.all((env.human_v_prefs >= 0.5) & (env.human_v_prefs <= 1.5))


class TestBadInput:
    def test_nan_action(self) -> None:
        env = CrowdNavEnv(human_policy="orca")
        env.reset(seed=0)
        with pytest.raises(ValueError, match="NaN or inf"):
            env.step(np.array([np.nan, 0.0], dtype=np.float32))
        with pytest.raises(ValueError, match="NaN or inf"):
            env.step(np.array([0.0, np.inf], dtype=np.float32))

    def test_wrong_action_shape(self) -> None:
        env = CrowdNavEnv(human_policy="orca")
        env.reset(seed=0)
        with pytest.raises(ValueError, match=r"shape \(2,\)"):
            env.step(np.zeros(3, dtype=np.float32))

    def test_too_many_humans(self) -> None:
        with pytest.raises(ValueError, match="max_humans"):
            CrowdNavEnv(human_policy="orca", n_humans=6, max_humans=5)
        env = CrowdNavEnv(human_policy="orca", n_humans=2, max_humans=3)
        with pytest.raises(ValueError, match="max_humans=3"):
            env.reset(options={"humans": np.zeros((4, 4))})
        with pytest.raises(ValueError, match="max_humans=3"):
            env.reset(options={"n_humans": 4})

    def test_overlapping_starts(self) -> None:
        env = CrowdNavEnv(human_policy="orca", n_humans=2)
        with pytest.raises(ValueError, match="human 0 and human 1 overlap"):
            env.reset(options={"humans": [[1.0, 1.0, 2.0, 2.0], [1.3, 1.0, 2.0, 2.0]]})
        with pytest.raises(ValueError, match="the robot"):
            env.reset(options={"humans": [[0.2, -4.0, 2.0, 2.0]]})

    def test_bad_options(self) -> None:
        env = CrowdNavEnv(human_policy="orca")
        with pytest.raises(ValueError, match="unknown reset options"):
            env.reset(options={"cases": 1})
        with pytest.raises(ValueError, match=r"shape \(n, 4\)"):
            env.reset(options={"humans": np.zeros((2, 3))})
        with pytest.raises(ValueError, match="NaN"):
            env.reset(options={"humans": [[np.nan, 0.0, 1.0, 1.0]]})
        with pytest.raises(ValueError, match="phase"):
            env.reset(options={"case": 1, "phase": "bogus"})
        with pytest.raises(ValueError, match="human_policy"):
            CrowdNavEnv(human_policy="random")  # type: ignore[arg-type]

    def test_crowd_that_cannot_fit(self) -> None:
        env = CrowdNavEnv(human_policy="orca", n_humans=40)
        with pytest.raises(ValueError, match="too small for 40 humans"):
            env.reset(seed=0)


@pytest.mark.parametrize("env_id", ["sb3_irrl/CircleCrossing-v0", "sb3_irrl/SquareCrossing-v0"])
def test_registered_and_check_env(env_id: str) -> None:
    env = gym.make(env_id, human_policy="sfm")
    assert isinstance(env.unwrapped, CrowdNavEnv)
    check_env(env.unwrapped, skip_render_check=True)


def test_social_force_kernel_matches_numpy_reference() -> None:
    rng = np.random.default_rng(3)
    model = SocialForceCrowd()
    for n in (1, 2, 5, 12):
        positions = rng.uniform(-4, 4, size=(n + 1, 2))
        velocities = rng.uniform(-1, 1, size=(n + 1, 2))
        goals = rng.uniform(-4, 4, size=(n, 2))
        v_prefs = rng.uniform(0.5, 1.5, size=n)
        model.reset(np.full(n, 0.3), v_prefs, 0.3, robot_visible=True)
        fast = np.array(
            model.velocities(
                positions[:n].tolist(), velocities[:n].tolist(), goals.tolist(), positions[n].tolist(), velocities[n].tolist()
            )
        )
        step = velocities[:n] + model.time_step * model.forces_numpy(positions, velocities, goals, v_prefs)
        speed = np.linalg.norm(step, axis=1, keepdims=True)
        reference = step * np.minimum(1.0, 1.3 * v_prefs[:, None] / speed)
        np.testing.assert_allclose(fast, reference, rtol=1e-12, atol=1e-12)
        plain = _social_force_kernel(
            positions, velocities, goals, v_prefs, 1.3 * v_prefs, 0.25, 0.5, 10.0, 0.3, model.cos_fov, 0.5
        )
        np.testing.assert_allclose(fast, plain, rtol=1e-12, atol=1e-12)


def test_social_force_repels_and_attracts() -> None:
    """Alone, a pedestrian accelerates toward its goal; a neighbour ahead pushes it away."""
    model = SocialForceCrowd()
    model.reset(np.full(2, 0.3), np.ones(2), 0.3, robot_visible=False)
    alone = model.forces_numpy(
        np.array([[0.0, 0.0], [50.0, 50.0]]), np.zeros((2, 2)), np.array([[5.0, 0.0], [50, 51]]), np.ones(2)
    )
    np.testing.assert_allclose(alone[0], [1.0 / 0.5, 0.0], atol=1e-9)  # (v_pref e - v) / tau
    near = model.forces_numpy(
        np.array([[0.0, 0.0], [0.5, 0.0]]), np.zeros((2, 2)), np.array([[5.0, 0.0], [0.5, 0]]), np.ones(2)
    )
    assert near[0, 0] < alone[0, 0] - 1.0  # pushed back by the neighbour ahead
    # HM potential with a standing neighbour: b = |r|, force = V0/sigma exp(-|r|/sigma) along r
    expected = 2.0 - 10.0 / 0.3 * math.exp(-0.5 / 0.3)
    assert near[0, 0] == pytest.approx(expected, rel=1e-9)


def test_sfm_pedestrians_avoid_the_visible_robot() -> None:
    """Cooperative (visible robot) SFM pedestrians keep further from a robot that ignores them."""
    gaps = {}
    for visible in (True, False):
        env = CrowdNavEnv(human_policy="sfm", robot_visible=visible)
        policy = LinearPolicy()
        closest = []
        for case in range(40):
            obs, _ = env.reset(options={"case": case})
            done, dmin = False, math.inf
            while not done:
                obs, _, terminated, truncated, info = env.step(policy(obs))
                dmin = min(dmin, info["min_dist"])
                done = terminated or truncated
            closest.append(dmin)
        gaps[visible] = float(np.mean(closest))
    assert gaps[True] > gaps[False] + 0.05


def test_rendering(tmp_path) -> None:
    env = CrowdNavEnv(human_policy="sfm", render_mode="rgb_array")
    obs, _ = env.reset(options={"case": 0})
    policy = LinearPolicy()
    for _ in range(6):
        obs, *_ = env.step(policy(obs))
    frame = env.render()
    assert frame is not None and frame.shape == (480, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # something is drawn
    png = tmp_path / "traj.png"
    env.plot_trajectory(str(png))
    assert png.stat().st_size > 10_000
    gif = tmp_path / "anim.gif"
    env.save_animation(str(gif))
    assert gif.stat().st_size > 10_000
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        env.save_animation(str(tmp_path / "anim.avi"))


# ------------------------------------------------------------------------------------------ impossible settings
@pytest.mark.parametrize(
    "settings, message",
    [
        ({"time_step": 0.0}, r"time_step must be a finite number of seconds > 0, got 0.0"),
        ({"time_step": -0.25}, r"time_step must be .* > 0, got -0.25"),
        ({"time_step": math.nan}, r"time_step must be .* > 0, got nan"),
        ({"time_step": math.inf}, r"time_step must be a finite number"),
        ({"time_limit": math.nan}, r"time_limit must be a finite number of seconds > 1 .*got nan"),
        ({"time_limit": math.inf}, r"time_limit must be a finite number .*got inf"),
        ({"time_limit": 1.0}, r"time_limit must be .* > 1 \(an episode times out at time_limit - 1\), got 1.0"),
        ({"time_limit": -5.0}, r"time_limit .* got -5.0"),
        ({"n_humans": 2.5}, r"n_humans must be an integer >= 0, got 2.5"),
        ({"n_humans": True}, r"n_humans must be an integer >= 0, got True"),
        ({"n_humans": -1}, r"n_humans must be an integer >= 0, got -1"),
        ({"n_humans": 2, "max_humans": 4.0}, r"max_humans must be an integer >= 0, got 4.0"),
    ],
)
def test_impossible_settings_are_refused_naming_the_argument_and_its_range(settings: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        CrowdNavEnv(**settings)
    with pytest.raises(ValueError, match=message):  # the task itself, shared with the robot environment
        CrowdNavTask(**settings)


def test_settings_at_the_edge_of_their_range_are_accepted_and_episodes_end() -> None:
    env = CrowdNavEnv(n_humans=np.int64(2), time_step=0.5, time_limit=1.5)
    assert env.task.n_humans == 2 and type(env.task.n_humans) is int
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(STILL)  # global_time 0 >= 1.5 - 1 is False
    assert not (terminated or truncated)
    _, reward, terminated, truncated, info = env.step(STILL)  # 0.5 >= 0.5: the time-out
    assert truncated and not terminated and info["outcome"] == "timeout" and reward == 0.0


@pytest.mark.parametrize(
    "options, message",
    [
        ({"case": 1000}, r"options\['case'\] must be an integer in \[0, 999\] for phase 'test', got 1000"),
        ({"case": 1000, "phase": "val"}, r"in \[0, 999\] for phase 'val', got 1000"),
        ({"case": -1}, r"in \[0, 999\] .*got -1"),
        ({"case": 2.7}, r"must be an integer .*got 2.7"),
        ({"case": 3.0}, r"must be an integer .*got 3.0"),
        ({"case": "4"}, r"must be an integer .*got '4'"),
        ({"case": True}, r"must be an integer .*got True"),
        ({"case": 1, "phase": "testing"}, r"options\['phase'\] must be one of \['test', 'train', 'val'\]"),
        ({"n_humans": 2.5}, r"options\['n_humans'\] must be an integer >= 0, got 2.5"),
        ({"humans": [[1e6, 0.0, 0.0, 0.0]]}, r"options\[.humans.\]: every start and goal coordinate must lie in \[-15, 15\]"),
        ({"humans": [[0.0, 2.0, 0.0, -16.0]]}, r"\[-15, 15\] m .*got row 0: \[0.0, 2.0, 0.0, -16.0\]"),
    ],
)
def test_bad_reset_options_are_refused_naming_the_option_and_its_range(options: dict, message: str) -> None:
    env = CrowdNavEnv(n_humans=1)
    with pytest.raises(ValueError, match=message):
        env.reset(options=options)


def test_cases_of_one_phase_never_replay_another_phase() -> None:
    env = CrowdNavEnv(n_humans=3)
    last_val = env.reset(options={"case": 999, "phase": "val"})[0]["humans"]
    first_test = env.reset(options={"case": 0, "phase": "test"})[0]["humans"]
    again = env.reset(options={"case": np.int64(0)})[0]["humans"]  # numpy integers are integers
    np.testing.assert_array_equal(first_test, again)
    assert not np.array_equal(last_val, first_test)
    env.reset(options={"case": 10**6, "phase": "train"})  # the training phase has room for many cases
    humans = [[0.0, 2.0, 0.0, -15.0]]  # a goal exactly at the limit is inside
    obs, _ = env.reset(options={"humans": humans})
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["evaluate", "--method", "sfm", "--first-case", "1000", "--episodes", "1"], "--first-case must be in [0, 999]"),
        (["evaluate", "--method", "sfm", "--first-case", "990", "--episodes", "20"], "--first-case must be in [0, 980]"),
        (["evaluate", "--method", "sfm", "--phase", "val", "--first-case", "-1"], "(the val cases are 0 to 999)"),
        (["baselines", "--first-case", "600"], "--first-case must be in [0, 500] for 500 episodes"),
    ],
)
def test_cli_first_case_out_of_range_is_a_one_line_error(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from sb3_irrl.cli import main

    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"sb3-irrl {argv[0]}: error: ") and message in err
