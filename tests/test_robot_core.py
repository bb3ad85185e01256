"""The robot side without ROS: configuration, safety-gate logic, hybrid pedestrians, step judgement, DDS profile."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from typing import Literal

import numpy as np
import pytest

from sb3_irrl.controllers import LinearPolicy
from sb3_irrl.envs import CrowdNavEnv
from sb3_irrl.robot.config import RobotConfig, SafetyConfig, config_from_dict, default_config, load_config, save_config
from sb3_irrl.robot.dds import interfaces, loopback_environment, loopback_profile_xml
from sb3_irrl.robot.episode import judge_step
from sb3_irrl.robot.geometry import laser_to_map, quaternion_from_yaw, wrap_angle, yaw_from_quaternion
from sb3_irrl.robot.hybrid import DetectionTracker, ShuttleFrame, VirtualCrowd, merge_humans
from sb3_irrl.robot.launch import module_command
from sb3_irrl.robot.safety import SafetyGate
from sb3_irrl.robot.sim_robot import MecanumBase

SHIPPED_YAML = os.path.join(os.path.dirname(__file__), os.pardir, "sb3_irrl", "robot", "robot.yaml")


# ---------------------------------------------------------------------------------------------- config
def test_defaults_match_the_topic_table() -> None:
    cfg = default_config()
    t = cfg.topics
    assert (t.cmd_vel.name, t.cmd_vel.type, t.cmd_vel.reliability, t.cmd_vel.depth) == ("/cmd_vel", "Twist", "reliable", 10)
    assert (t.odom.name, t.odom.reliability) == ("/odom", "best_effort")
    assert (t.pose.name, t.detections.name, t.goal.name, t.markers.name) == (
        "/mcl_pose",
        "/dr_spaam_detections",
        "/goal_pose",
        "/virtual_pedestrians",
    )
    assert cfg.frames.map == "map"


def test_shipped_yaml_is_the_defaults() -> None:
    assert load_config(SHIPPED_YAML) == default_config()


def test_yaml_and_json_round_trip(tmp_path) -> None:
    cfg = load_config(None, overrides={"safety": {"max_speed": 0.5}, "topics": {"cmd_vel": {"type": "TwistStamped"}}})
    assert cfg.safety.max_speed == 0.5 and cfg.safety.rate_hz == 20.0  # partial override keeps the other defaults
    assert cfg.topics.cmd_vel.name == "/cmd_vel" and cfg.topics.cmd_vel.type == "TwistStamped"
    for name in ("robot.yaml", "robot.json"):
        save_config(cfg, tmp_path / name)
        assert load_config(tmp_path / name) == cfg
    assert config_from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


def test_partial_file(tmp_path) -> None:
    path = tmp_path / "lab.yaml"
    path.write_text("episode:\n  shuttle_points: [[1, 0], [1, 5]]\nsim_env: {n_humans: 2}\n")
    cfg = load_config(path)
    assert cfg.episode.shuttle_points == [[1, 0], [1, 5]] and cfg.sim_env == {"n_humans": 2}
    assert cfg.episode.reset_speed == 0.3


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"safety": {"max_sped": 1.0}}, "safety.max_sped"),
        ({"bogus": 1}, "bogus"),
        ({"safety": {"max_speed": "fast"}}, "safety.max_speed must be a number"),
        ({"safety": {"max_speed": -1.0}}, "safety.max_speed must be a positive"),
        ({"topics": {"cmd_vel": {"type": "Twist2"}}}, "topics.cmd_vel.type"),
        ({"topics": {"odom": {"reliability": "sometimes"}}}, "topics.odom.reliability must be one of"),
        ({"episode": {"shuttle_points": [[0, 0], [0, 0.5]]}}, "need at least 1 m"),
        ({"safety": {"required_inputs": ["lidar"]}}, "unknown input 'lidar'"),
        ({"safety": {"spawn_process": 1}}, "safety.spawn_process must be true or false"),
        ({"hybrid": {"roi": [1, 0, 0, 1]}}, "hybrid.roi"),
    ],
)
def test_bad_settings_name_the_key(overrides: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace(".", r"\.").replace("(", r"\(")):
        load_config(None, overrides=overrides)


# ---------------------------------------------------------------------------------------------- safety gate
def fresh_gate(**kwargs) -> SafetyGate:
    gate = SafetyGate(SafetyConfig(**kwargs))
    for name in ("pose", "odom", "detections"):
        gate.input_received(name, 0.0)
    return gate


def test_gate_passes_a_good_request_with_acceleration_limit() -> None:
    gate = fresh_gate(max_accel=4.0, rate_hz=20.0)
    gate.request(1.0, 0.0, 0.0, 0.0)
    speeds = []
    for k in range(6):
        t = 0.05 * (k + 1)
        for name in ("pose", "odom", "detections"):
            gate.input_received(name, t)
        gate.request(1.0, 0.0, 0.0, t)
        speeds.append(gate.output(t, True).vx)
    np.testing.assert_allclose(speeds, [0.2, 0.4, 0.6, 0.8, 1.0, 1.0], atol=1e-12)  # 4 m/s^2 * 0.05 s per loop


def test_gate_clips_speed_and_turn_rate() -> None:
    gate = fresh_gate(max_speed=0.5, max_accel=1e6, max_angular=0.3, max_angular_accel=1e6)
    gate.request(3.0, 4.0, 2.0, 0.0)
    out = gate.output(0.05, True)
    assert out.moving and math.isclose(math.hypot(out.vx, out.vy), 0.5) and math.isclose(out.vy / out.vx, 4 / 3)
    assert out.wz == pytest.approx(0.3)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_gate_zeroes_nan_requests(bad: float) -> None:
    gate = fresh_gate(max_accel=1e6)
    gate.request(0.5, 0.0, 0.0, 0.0)
    assert gate.output(0.01, True).vx == pytest.approx(0.5)
    gate.request(bad, 0.1, 0.0, 0.02)
    out = gate.output(0.03, True)
    assert (out.vx, out.vy, out.wz, out.moving) == (0.0, 0.0, 0.0, False) and "NaN" in out.reason
    assert gate.invalid_requests == 1


def test_gate_watchdog_and_stale_inputs_by_receipt_time() -> None:
    gate = fresh_gate(max_accel=1e6, command_timeout=0.35, input_timeouts={"pose": 0.4, "odom": 0.3, "detections": 0.4})
    gate.input_received("odom", 0.2)
    gate.request(0.5, 0.0, 0.0, 0.0)
    assert gate.output(0.30, True).moving  # inputs at 0.0 (pose, detections; 0.4 s timeout) and 0.2 (odom, 0.3 s)
    out = gate.output(0.36, True)
    assert not out.moving and out.reason.startswith("watchdog")
    gate.request(0.5, 0.0, 0.0, 0.38)
    out = gate.output(0.41, True)
    assert not out.moving and out.reason == "stale inputs: pose, detections"
    assert gate.stale_inputs(0.41) == ["pose", "detections"]


def test_gate_needs_every_input_and_a_subscriber_before_moving() -> None:
    gate = SafetyGate(SafetyConfig(max_accel=1e6))
    gate.request(0.5, 0.0, 0.0, 0.0)
    assert gate.output(0.01, True).reason == "stale inputs: pose, odom, detections"
    for name in ("pose", "odom", "detections"):
        gate.input_received(name, 0.02)
    assert gate.output(0.03, False).reason == "no subscriber on the command topic"
    assert gate.output(0.04, True).moving


def test_gate_stop_latches_and_proximity_stop() -> None:
    gate = fresh_gate(max_accel=1e6, proximity_stop=0.8)
    gate.request(0.5, 0.0, 0.0, 0.0)
    gate.nearest_person(0.5)
    assert gate.output(0.01, True).reason.startswith("person within")
    gate.nearest_person(2.0)
    assert gate.output(0.02, True).moving
    gate.stop("closed")
    gate.request(0.5, 0.0, 0.0, 0.03)
    assert gate.output(0.04, True).reason == "closed"


# ---------------------------------------------------------------------------------------------- geometry
def test_quaternion_yaw_round_trip_and_wrap() -> None:
    for yaw in np.linspace(-3.1, 3.1, 13):
        assert yaw_from_quaternion(*quaternion_from_yaw(float(yaw))) == pytest.approx(yaw)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


def test_laser_to_map() -> None:
    # robot at (1, 2) facing +y; laser 0.2 m ahead of the base, rotated by pi: a point 1 m in front of the laser
    points = laser_to_map(np.array([[-1.0, 0.0]]), (1.0, 2.0, math.pi / 2), (0.2, 0.0, math.pi))
    np.testing.assert_allclose(points, [[1.0, 3.2]], atol=1e-12)


def test_shuttle_frame_maps_start_and_goal() -> None:
    frame = ShuttleFrame((2.0, 1.0), (5.0, 5.0))
    assert frame.radius == pytest.approx(2.5)
    np.testing.assert_allclose(frame.points_to_map(np.array([[0.0, -2.5], [0.0, 2.5]])), [[2.0, 1.0], [5.0, 5.0]], atol=1e-12)
    pts = np.array([[0.3, -1.0], [2.0, 0.5]])
    np.testing.assert_allclose(frame.points_to_local(frame.points_to_map(pts)), pts, atol=1e-12)


# ---------------------------------------------------------------------------------------------- virtual crowd
@pytest.mark.parametrize("policy", ["sfm", "orca"])
def test_virtual_crowd_is_the_simulators_crowd(policy: Literal["sfm", "orca"]) -> None:
    """In the simulator's own frame the virtual crowd samples and moves exactly as CrowdNavEnv's pedestrians."""
    sim = CrowdNavEnv(human_policy=policy, n_humans=5, robot_visible=True)
    crowd = VirtualCrowd(5, policy, cooperative=True)
    sim.reset(options={"case": 7})
    crowd.reset(ShuttleFrame((0.0, -4.0), (0.0, 4.0)), case=7)
    np.testing.assert_allclose(crowd.positions, sim.human_positions, atol=1e-12)
    np.testing.assert_allclose(crowd.goals, sim.human_goals, atol=1e-12)
    action = np.array([0.3, 0.1], dtype=np.float32)  # body frame; heading pi/2 -> world (-0.1, 0.3)
    for _ in range(30):
        crowd.choose_velocities(sim.robot_position, sim.robot_velocity)
        crowd.advance()
        sim.step(action)
        np.testing.assert_allclose(crowd.positions, sim.human_positions, atol=1e-9)


def test_virtual_crowd_in_a_rotated_frame_moves_like_the_simulator() -> None:
    """SFM is rotation invariant: a crowd in a shifted, rotated map frame is the simulator's crowd moved there."""
    sim = CrowdNavEnv(human_policy="sfm", n_humans=4, robot_visible=False)
    sim.reset(options={"case": 3})
    frame = ShuttleFrame((3.0, 1.0), (3.0 + 8 * math.cos(0.7), 1.0 + 8 * math.sin(0.7)))  # 8 m apart, as the simulator
    crowd = VirtualCrowd(4, "sfm", cooperative=False)
    crowd.reset(frame, case=3)
    for _ in range(40):
        crowd.choose_velocities(np.zeros(2), np.zeros(2))
        crowd.advance()
        sim.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_allclose(frame.points_to_local(crowd.positions), sim.human_positions, atol=1e-9)


def test_virtual_crowd_seeded_and_empty() -> None:
    frame = ShuttleFrame((0.0, -3.0), (0.0, 3.0))
    a, b = VirtualCrowd(3), VirtualCrowd(3)
    a.reset(frame, seed=11)
    b.reset(frame, seed=11)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert np.all(np.abs(np.hypot(*a.positions.T) - 3.0) < 1.0)  # on the 3 m circle, within CrowdNav's noise
    empty = VirtualCrowd(0)
    empty.reset(frame)
    assert empty.count == 0 and empty.choose_velocities(np.zeros(2), np.zeros(2)).shape == (0, 2)
    a.clear()
    assert a.count == 0


# ---------------------------------------------------------------------------------------------- tracking, merging
def test_tracker_estimates_velocities_and_keeps_ids() -> None:
    tracker = DetectionTracker(gate=1.0, timeout=0.5, smoothing=0.5)
    v = np.array([[0.8, 0.0], [0.0, -0.5]])
    p0 = np.array([[0.0, 0.0], [3.0, 3.0]])
    for k in range(25):
        t = 0.1 * k
        order = [1, 0] if k % 2 else [0, 1]  # detections come in any order
        tracker.update((p0 + v * t)[order], t)
    ids, _, velocities = tracker.current(2.4)
    assert sorted(ids) == [0, 1]
    by_id = dict(zip(ids, velocities))
    np.testing.assert_allclose(by_id[0], v[0], atol=1e-5)
    np.testing.assert_allclose(by_id[1], v[1], atol=1e-5)
    tracker.update(np.zeros((0, 2)), 2.5)  # a missed frame: the tracks survive until their timeout
    assert len(tracker.current(2.5)[0]) == 2
    assert len(tracker.current(3.0)[0]) == 0
    tracker.update(np.array([[10.0, 10.0]]), 3.0)
    assert tracker.current(3.0)[0] == [2]  # a new id, zero velocity
    np.testing.assert_array_equal(tracker.current(3.0)[2], [[0.0, 0.0]])


def test_merge_keeps_the_nearest_in_the_body_frame() -> None:
    robot, yaw, vel = np.array([1.0, 1.0]), math.pi / 2, np.array([0.0, 0.5])
    positions = np.array([[1.0, 4.0], [1.0, 2.0], [5.0, 1.0], [0.5, 1.0]])
    velocities = np.array([[0.0, 0.0], [1.0, 0.5], [0.0, 0.0], [0.0, 0.0]])
    humans, mask, kept = merge_humans(robot, yaw, vel, positions, velocities, max_humans=3)
    assert kept.tolist() == [3, 1, 0] and mask.tolist() == [1.0, 1.0, 1.0]
    # facing +y: map +y is body +x (ahead), map -x is body +y (left)
    np.testing.assert_allclose(humans[0], [0.0, 0.5, -0.5, 0.0], atol=1e-6)  # 0.5 m to the left, robot passing it
    np.testing.assert_allclose(humans[1], [1.0, 0.0, 0.0, -1.0], atol=1e-6)  # 1 m ahead, moving to the right
    h2, m2, k2 = merge_humans(robot, yaw, vel, np.zeros((0, 2)), np.zeros((0, 2)), 3)
    assert not m2.any() and not h2.any() and len(k2) == 0


# ---------------------------------------------------------------------------------------------- judgement
def _toward_nearest_pedestrian(env: CrowdNavEnv) -> np.ndarray:
    """Almost full speed at the nearest pedestrian (robot frame): a collision course (inside the speed limit, so
    the simulator executes the action unclipped)."""
    rel = env.human_positions - env.robot_position
    direction = rel[np.argmin(np.linalg.norm(rel, axis=1))]
    direction = 0.99 * direction / np.linalg.norm(direction)
    c, s = math.cos(env.robot_heading), math.sin(env.robot_heading)
    return np.array([c * direction[0] + s * direction[1], -s * direction[0] + c * direction[1]], dtype=np.float32)


def _judge_episode(env: CrowdNavEnv, case: int, controller: str) -> tuple[str, int]:
    """Play one episode, judging every step with judge_step and comparing with the simulator's own result.

    :return: the simulator's outcome and the number of discomfort steps (a negative reward before the end)
    """
    obs, _ = env.reset(options={"case": case})
    linear = LinearPolicy()
    c, s = math.cos(env.robot_heading), math.sin(env.robot_heading)
    discomfort_steps = 0
    while True:
        if controller == "linear":
            action = linear(obs)
        elif controller == "toward_pedestrian":
            action = _toward_nearest_pedestrian(env)
        else:
            action = np.zeros(2, dtype=np.float32)
        world = np.array([c * action[0] - s * action[1], s * action[0] + c * action[1]], dtype=np.float64)
        rel_start = env.human_positions - env.robot_position
        rel_end = rel_start + (env.human_velocities - world) * env.time_step
        robot_end = env.robot_position + world * env.time_step
        judged = judge_step(env, env.global_time, rel_start, rel_end, env.human_radii, robot_end, env.robot_goal)
        obs, reward, terminated, truncated, info = env.step(action)
        assert judged.reward == pytest.approx(reward, abs=1e-12)
        assert (judged.terminated, judged.truncated) == (terminated, truncated)
        assert judged.outcome == info.get("outcome")  # None while the episode goes on
        assert (judged.collided_with is not None) == info["collision"]
        if not info["collision"]:
            assert judged.min_dist == pytest.approx(info["min_dist"], abs=1e-12)
        if judged.outcome is None and reward < 0:
            discomfort_steps += 1
        if terminated or truncated:
            return info["outcome"], discomfort_steps


@pytest.mark.parametrize(
    "controller, robot_visible, outcome",
    [
        ("linear", True, "success"),  # straight to the goal, avoided by ORCA pedestrians that see it
        ("toward_pedestrian", False, "collision"),  # pedestrians that ignore the robot, which drives at them
        ("still", True, "timeout"),  # a robot that stays put, avoided as well
    ],
)
@pytest.mark.parametrize("case", range(6))
def test_judge_step_reproduces_the_simulator(case: int, controller: str, robot_visible: bool, outcome: str) -> None:
    """Fed the simulator's relative motion, judge_step gives the simulator's reward, outcome, end and min_dist at
    every step of successes, collisions and time-outs."""
    env = CrowdNavEnv(human_policy="orca", n_humans=5, robot_visible=robot_visible)
    assert _judge_episode(env, case, controller)[0] == outcome


def test_judge_step_discomfort_penalty_matches_the_simulator() -> None:
    """Steps closer than the discomfort distance before the end: judge_step's penalty is the simulator's, each one."""
    env = CrowdNavEnv(human_policy="orca", n_humans=5, robot_visible=False)
    # _judge_episode compares every step's reward; the collision courses come within the discomfort distance
    discomfort = [_judge_episode(env, case, "toward_pedestrian")[1] for case in range(6)]
    assert min(discomfort) >= 1 and sum(discomfort) >= 10


def test_judge_step_rejects_mismatched_arrays() -> None:
    env = CrowdNavEnv(human_policy="orca")
    with pytest.raises(ValueError, match="equal lengths"):
        judge_step(env, 0.0, np.zeros((2, 2)), np.zeros((3, 2)), np.zeros(2), np.zeros(2), np.ones(2))


# ---------------------------------------------------------------------------------------------- base kinematics
def test_mecanum_base_kinematics() -> None:
    base = MecanumBase(0.0, 0.0, math.pi / 2, max_accel=2.0, max_angular_accel=1.0)
    for _ in range(100):  # 1 s at 100 Hz toward 1 m/s forward: 0.5 s ramp, then cruise
        base.step((1.0, 0.0, 0.0), 0.01)
    assert base.vx == pytest.approx(1.0) and base.x == pytest.approx(0.0, abs=1e-12)
    assert base.y == pytest.approx(0.75, abs=0.01)  # 0.25 m during the ramp + 0.5 m cruise
    base.step((0.0, 1.0, 0.0), 0.01)  # sideways (left = -x when facing +y), acceleration-limited
    assert math.hypot(base.vx - 1.0, base.vy) == pytest.approx(0.02)
    turner = MecanumBase(0.0, 0.0, 0.0, 10.0, 10.0)
    for _ in range(100):
        turner.step((0.0, 0.0, math.pi / 2), 0.01)
    ramp_loss = 0.5 * (math.pi / 2) ** 2 / 10.0  # the turn rate ramps up at 10 rad/s^2
    assert turner.yaw == pytest.approx(math.pi / 2 - ramp_loss, abs=0.01) and math.hypot(turner.x, turner.y) < 1e-12


# ---------------------------------------------------------------------------------------------- DDS profile
def test_loopback_profile_has_no_multicast_and_only_loopback() -> None:
    xml = loopback_profile_xml(domain_id=42)
    root = ET.fromstring(xml)
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    text = xml.lower()
    assert "multicast" not in text
    builtin = root.find(".//f:useBuiltinTransports", ns)
    assert builtin is not None and builtin.text == "false"  # no shared memory, no UDP on all interfaces
    addresses = {a.text for a in root.iter(f"{{{ns['f']}}}address")}
    assert addresses == {"127.0.0.1"}
    ports = [int(p.text or "") for p in root.iter(f"{{{ns['f']}}}port")]
    assert ports[0] == 7400 + 250 * 42 + 10 and len(set(ports)) == len(ports) == 32
    with pytest.raises(ValueError, match="domain_id"):
        loopback_profile_xml(300)


def test_loopback_environment(tmp_path) -> None:
    env = loopback_environment(str(tmp_path), domain_id=77)
    assert env["ROS_DOMAIN_ID"] == "77" and env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == env["FASTDDS_DEFAULT_PROFILES_FILE"]
    with open(env["FASTRTPS_DEFAULT_PROFILES_FILE"]) as handle:
        assert handle.read() == loopback_profile_xml(77)
    assert "lo" in interfaces()


def test_light_module_command_runs_without_the_learning_stack() -> None:
    check = "import sys; import sb3_irrl.robot.config; print('torch' in sys.modules)"
    out = subprocess.run(
        [*module_command("sb3_irrl.robot.dds", ["profile", "--domain", "5"])], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0 and "<port>8660</port>" in out.stdout
    # the same bootstrap (the stub parent package), then a check: torch stays unloaded
    bootstrap = module_command("sb3_irrl.robot.config")[2].split("sys.argv")[0]
    out = subprocess.run([sys.executable, "-c", bootstrap + check], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stderr


def test_robot_config_type() -> None:
    assert isinstance(load_config(None), RobotConfig)


# ------------------------------------------------------------------------------------------------------- bags
_CRASHING_WRITER = """
import os, signal, sys
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore

store = get_typestore(Stores.ROS2_HUMBLE)
String = store.types["std_msgs/msg/String"]
writer = Writer(sys.argv[1], version=8)
writer.open()
connection = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
for i in range(150):
    writer.write(connection, 1000 + i, store.serialize_cdr(String(data=f"m{i}"), "std_msgs/msg/String"))
    if i == 99:
        writer.storage.conn.commit()
os.kill(os.getpid(), signal.SIGKILL)  # 50 messages uncommitted
"""


def test_a_bag_cut_off_by_sigkill_is_reindexed_and_kept(tmp_path) -> None:
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import Reader

    from sb3_irrl.robot.recorder import keep_existing_bag, reindex_bag

    bag = tmp_path / "learn_003"
    run = subprocess.run([sys.executable, "-c", _CRASHING_WRITER, str(bag)], capture_output=True, timeout=120)
    assert run.returncode == -9, run.stderr
    # no metadata.yaml, and the journal of the transaction the kill cut short
    assert sorted(p.name for p in bag.iterdir()) == ["learn_003.db3", "learn_003.db3-journal"]
    assert keep_existing_bag(tmp_path / "nothing_here") is None
    kept = keep_existing_bag(bag)
    assert kept == tmp_path / "learn_003.1" and not bag.exists()
    assert {"learn_003.db3", "metadata.yaml"} <= {p.name for p in kept.iterdir()}
    with Reader(kept) as reader:  # a bag directory again
        assert reader.message_count == 100 and reader.start_time == 1000 and reader.end_time == 1100
        assert [(c.topic, c.msgtype, c.msgcount) for c in reader.connections] == [("/chatter", "std_msgs/msg/String", 100)]
        assert [t for _, t, _ in reader.messages()] == list(range(1000, 1100))
    assert reindex_bag(kept) == 100  # a second time: the metadata stays
    bag.mkdir()
    assert keep_existing_bag(bag) == tmp_path / "learn_003.2"  # the next free number; an empty leftover kept too
    with pytest.raises(ValueError, match=r"exactly one \.db3 file.*found 0"):
        reindex_bag(tmp_path / "learn_003.2")
