"""The robot side's input checks, stall latch and drive conversion, without ROS (tests/robot_ros_cases.py has the
ROS 2 side of each)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from sb3_irrl.robot.config import SafetyConfig, load_config
from sb3_irrl.robot.drive import base_command
from sb3_irrl.robot.geometry import rotation
from sb3_irrl.robot.hybrid import DetectionTracker
from sb3_irrl.robot.inputs import Detected, LaserToMap, read_input, received_at, tracks_from_cloud
from sb3_irrl.robot.ros_params import parameter_items
from sb3_irrl.robot.safety import SafetyGate
from sb3_irrl.robot.sim_robot import DifferentialBase
from sb3_irrl.robot.validation import InputLimits, check_detections, check_pose, check_twist


def test_limits_default_to_the_shuttle_points_grown_by_the_margin() -> None:
    limits = InputLimits.from_config(load_config(None, overrides={"episode": {"shuttle_points": [[1.0, -2.0], [3.0, 4.0]]}}))
    assert limits.arena == (-19.0, 23.0, -22.0, 24.0)
    explicit = InputLimits.from_config(load_config(None, overrides={"safety": {"arena": [-1.0, 1.0, -5.0, 5.0]}}))
    assert explicit.arena == (-1.0, 1.0, -5.0, 5.0)
    assert (explicit.max_speed, explicit.max_angular, explicit.max_range) == (3.0, 6.0, 50.0)


@pytest.mark.parametrize(
    ("pose", "message"),
    [
        ((math.nan, 0.0, 0.0), "non-finite pose"),
        ((0.0, 0.0, math.inf), "non-finite pose"),
        ((0.0, 24.5, 0.0), "outside the arena"),
        ((-20.5, 0.0, 0.0), "outside the arena"),
    ],
)
def test_bad_poses_are_named(pose: tuple[float, float, float], message: str) -> None:
    limits = InputLimits.from_config(load_config(None))  # shuttle (0, -4)-(0, 4), margin 20: x in [-20, 20], y in [-24, 24]
    reason = check_pose(pose, limits)
    assert reason is not None and message in reason
    assert check_pose((19.9, -23.9, 3.0), limits) is None


def test_bad_twists_are_named() -> None:
    limits = InputLimits.from_config(load_config(None))
    assert check_twist((2.9, 0.0, -5.9), limits) is None
    assert "non-finite" in str(check_twist((0.0, math.nan, 0.0), limits))
    assert "3.16 m/s" in str(check_twist((3.0, 1.0, 0.0), limits))  # hypot(3, 1) = 3.162
    assert "yaw rate -6.50" in str(check_twist((0.0, 0.0, -6.5), limits))


def test_one_bad_detection_row_rejects_the_frame() -> None:
    limits = InputLimits.from_config(load_config(None))
    good = np.array([[1.0, 2.0], [-3.0, 0.5]])
    assert check_detections(good, limits, in_map=False) is None
    assert check_detections(np.zeros((0, 2)), limits, in_map=False) is None
    with_nan = np.vstack([good, [math.nan, math.nan]])
    assert check_detections(with_nan, limits, in_map=False) == "1 of 3 detection rows non-finite"
    assert "farther than 50.0 m" in str(check_detections(np.vstack([good, [40.0, 40.0]]), limits, in_map=False))
    # in the map frame the arena bounds them instead: (40, 40) lies outside [-20, 20] x [-24, 24]
    assert "outside the arena" in str(check_detections(np.array([[40.0, 0.0]]), limits, in_map=True))
    assert check_detections(np.array([[19.0, 0.0]]), limits, in_map=True) is None


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"arena": [1.0, 0.0, -1.0, 1.0]}, "safety.arena must be"),
        ({"arena": [0.0, 1.0, -1.0]}, "safety.arena must be"),
        ({"max_measured_speed": 0.0}, "safety.max_measured_speed must be a positive"),
        ({"arena_margin": math.inf}, "safety.arena_margin must be a positive"),
    ],
)
def test_bad_limits_name_the_setting(overrides: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        load_config(None, overrides={"safety": overrides})


# ---------------------------------------------------------------------------------------------- stalls
def _gate_with_inputs_until(t_end: float, **kwargs: float) -> SafetyGate:
    gate = SafetyGate(SafetyConfig(max_accel=1e6, **kwargs))  # type: ignore[arg-type]
    for k in range(int(t_end / 0.05) + 1):
        for name in ("pose", "odom", "detections"):
            gate.input_received(name, 0.05 * k)
    return gate


def test_the_watchdog_stop_latches_until_zero_is_held() -> None:
    gate = _gate_with_inputs_until(3.0, command_timeout=0.35, rearm_hold=0.5)
    gate.request(0.5, 0.0, 0.0, 0.0)
    assert gate.output(0.30, True).moving
    assert gate.output(0.40, True).reason == "watchdog: no request for 0.40 s"
    # the learner wakes up and asks to drive on: refused, for as long as it asks
    for k in range(10):
        gate.request(0.5, 0.0, 0.0, 0.5 + 0.05 * k)
        out = gate.output(0.5 + 0.05 * k, True)
        assert (out.vx, out.moving) == (0.0, False) and out.reason.startswith("watchdog latched")
    # a reset holds zero: re-armed after 0.5 s of zero requests, not before
    for k in range(11):
        t = 1.0 + 0.05 * k
        gate.request(0.0, 0.0, 0.0, t)
        assert gate.output(t, True).moving == (k == 10), k
    gate.request(0.5, 0.0, 0.0, 1.55)
    assert gate.output(1.55, True).vx == pytest.approx(0.5)


def test_a_motion_request_restarts_the_rearm_hold() -> None:
    gate = _gate_with_inputs_until(3.0, command_timeout=0.35, rearm_hold=0.5)
    gate.request(0.5, 0.0, 0.0, 0.0)
    assert not gate.output(0.40, True).moving
    reasons = {}
    for k in range(20):  # zero from 0.45 s, one motion request at 0.80 s, zero again from 0.85 s
        t = round(0.45 + 0.05 * k, 2)
        gate.request(0.3 if t == 0.80 else 0.0, 0.0, 0.0, t)
        reasons[t] = gate.output(t, True).reason
    assert reasons[1.30].startswith("watchdog latched")  # 0.45 s of zero since 0.85
    assert reasons[1.35] == "ok" and all(r == "ok" for t, r in reasons.items() if t >= 1.35)


# ---------------------------------------------------------------------------------------------- differential drive
def test_the_look_ahead_point_conversion_by_hand() -> None:
    # v = vx, omega = vy / b: b = 0.2 m, (0.5, 0.1) -> v = 0.5 m/s, omega = 0.1 / 0.2 = 0.5 rad/s
    assert base_command(0.5, 0.1, 0.0, "differential", 0.2, 1.0) == pytest.approx((0.5, 0.0, 0.5))
    # omega = 0.4 / 0.2 = 2.0 > 1.0: v and omega halved together (the point keeps its direction)
    assert base_command(0.4, 0.4, 0.0, "differential", 0.2, 1.0) == pytest.approx((0.2, 0.0, 1.0))
    # backwards and to the right: v = -0.3, omega = -0.15 / 0.3 = -0.5
    assert base_command(-0.3, -0.15, 0.0, "differential", 0.3, 1.0) == pytest.approx((-0.3, 0.0, -0.5))
    # a turn in place (the reset's) passes through; the holonomic mode changes nothing
    assert base_command(0.0, 0.0, 0.7, "differential", 0.3, 1.0) == pytest.approx((0.0, 0.0, 0.7))
    assert base_command(0.5, 0.1, 0.2, "holonomic", 0.3, 1.0) == (0.5, 0.1, 0.2)
    assert all(math.isnan(v) for v in base_command(math.nan, 0.0, 0.0, "differential", 0.3, 1.0))
    with pytest.raises(ValueError, match="lookahead must be > 0"):
        base_command(0.5, 0.1, 0.0, "differential", 0.0, 1.0)


def test_the_look_ahead_point_moves_as_asked_on_a_unicycle() -> None:
    """On a differential base the point b ahead of the axle follows the requested holonomic velocity."""
    b, dt = 0.3, 0.001
    base = DifferentialBase(0.0, 0.0, 0.0, max_accel=1e9, max_angular_accel=1e9)
    request = (0.4, 0.2)  # body frame, constant: the point moves on a circle, at 0.447 m/s
    points = []
    for _ in range(1000):
        heading = rotation(base.yaw)
        target = heading @ np.array(request)  # the request in the map frame now
        points.append(np.array([base.x, base.y]) + heading @ np.array([b, 0.0]))
        base.step(base_command(*request, 0.0, "differential", b, 10.0), dt)
        velocity = (np.array([base.x, base.y]) + rotation(base.yaw) @ np.array([b, 0.0]) - points[-1]) / dt
        np.testing.assert_allclose(velocity, target, atol=2e-3)
    assert base.vy == 0.0 and base.wz == pytest.approx(0.2 / 0.3)


@pytest.mark.parametrize(("kinematics", "mode"), [("differential", "holonomic"), ("omnidirectional", "differential")])
def test_drive_mode_must_suit_the_declared_kinematics(kinematics: str, mode: str) -> None:
    with pytest.raises(ValueError, match=f"drive.mode '{mode}' does not suit the robot's declared drive.kinematics"):
        load_config(None, overrides={"drive": {"kinematics": kinematics, "mode": mode}})
    assert (
        load_config(None, overrides={"drive": {"kinematics": "differential", "mode": "differential"}}).drive.lookahead == 0.3
    )


# ---------------------------------------------------------------------------------------------- frames and stamps
def _header(frame_id: str, sec: int = 0, nanosec: int = 0) -> SimpleNamespace:
    return SimpleNamespace(frame_id=frame_id, stamp=SimpleNamespace(sec=sec, nanosec=nanosec))


def _point(x: float, y: float) -> SimpleNamespace:
    return SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=0.0), orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0))


def test_frames_are_checked_against_the_settings() -> None:
    cfg = load_config(None)
    limits = InputLimits.from_config(cfg)
    pose = SimpleNamespace(header=_header("odom"), pose=SimpleNamespace(pose=_point(1.0, 2.0)))
    assert read_input("pose", pose, cfg, limits) == (None, "pose message in frame 'odom', expected 'map' (frames.map): "
                                                     "fix the publisher or the frames settings")  # fmt: skip
    pose.header.frame_id = "map"
    assert read_input("pose", pose, cfg, limits) == ((1.0, 2.0, 0.0), None)
    twist = SimpleNamespace(linear=SimpleNamespace(x=0.2, y=0.0), angular=SimpleNamespace(z=0.1))
    odom = SimpleNamespace(header=_header("odom"), child_frame_id="base_footprint", twist=SimpleNamespace(twist=twist))
    assert read_input("odom", odom, cfg, limits)[1] == (
        "odom message with child_frame_id 'base_footprint', expected 'base_link' (frames.base)"
    )
    odom.child_frame_id = "base_link"
    assert read_input("odom", odom, cfg, limits) == ((0.2, 0.0, 0.1), None)
    people = SimpleNamespace(header=_header("base_scan"), poses=[_point(1.0, 0.5)])
    assert "expected 'laser' (frames.laser) or 'map' (frames.map)" in str(read_input("detections", people, cfg, limits)[1])
    people.header.frame_id = "laser"
    value, reason = read_input("detections", people, cfg, limits)
    assert reason is None and value.points.tolist() == [[1.0, 0.5]] and value.ids is None and value.velocities is None
    with pytest.raises(ValueError, match="unknown input 'scan'"):
        read_input("scan", people, cfg, limits)


def test_a_message_counts_from_its_stamp_when_that_is_older() -> None:
    clock_ns = 100 * 1_000_000_000
    node = SimpleNamespace(get_clock=lambda: SimpleNamespace(now=lambda: SimpleNamespace(nanoseconds=clock_ns)))
    old = SimpleNamespace(header=_header("map", 99, 250_000_000))  # 0.75 s old
    future = SimpleNamespace(header=_header("map", 100, 200_000_000))  # 0.2 s ahead (a fast clock)
    unset = SimpleNamespace(header=_header("map"))
    assert received_at(node, old, 50.0, True) == pytest.approx((49.25, 0.75))
    assert received_at(node, old, 50.0, False) == pytest.approx((50.0, 0.75))
    assert received_at(node, future, 50.0, True) == pytest.approx((50.0, -0.2))
    assert received_at(node, unset, 50.0, True) == (50.0, None)


def test_laser_to_map_without_tf_uses_the_offset() -> None:
    cfg = load_config(None, overrides={"frames": {"laser_offset": [0.5, 0.0, math.pi / 2]}})
    to_map = LaserToMap(cfg)
    assert not to_map.uses_tf
    msg = SimpleNamespace(header=_header("laser"))
    # laser (1, 0) -> base (0.5, 1) (laser turned 90 degrees, 0.5 m ahead) -> map: robot at (2, 3) facing +y;
    # a velocity (1, 0) along the laser's x axis is (-1, 0) in the map (laser x = base y = map -x)
    people = Detected(np.array([[1.0, 0.0]]), np.array([[1.0, 0.0]]), [4])
    moved = to_map(people, msg, (2.0, 3.0, math.pi / 2))
    assert moved is not None and moved.ids == [4]
    np.testing.assert_allclose(moved.points, [[1.0, 3.5]], atol=1e-12)
    np.testing.assert_allclose(moved.velocities, [[-1.0, 0.0]], atol=1e-12)
    assert to_map(people, msg, None) is None
    msg.header.frame_id = "map"
    np.testing.assert_allclose(to_map(people, msg, None).points, [[1.0, 0.0]])


# ---------------------------------------------------------------------------------------------- tracks
def _cloud(fields: list[tuple[str, int]], rows: list[tuple[float, ...]]) -> SimpleNamespace:
    """A PointCloud2 look-alike: ``fields`` as (name, datatype) packed in order, one row per tuple."""
    codes = {5: "i4", 6: "u4", 7: "f4", 8: "f8"}
    dtype = np.dtype([(name, "<" + codes[kind]) for name, kind in fields])
    data = np.array(rows, dtype=dtype).tobytes()
    offsets = [dtype.fields[name][1] for name, _ in fields]
    point_fields = [SimpleNamespace(name=n, datatype=k, offset=o) for (n, k), o in zip(fields, offsets)]
    return SimpleNamespace(
        header=_header("map"), fields=point_fields, width=len(rows), height=1, point_step=dtype.itemsize,
        row_step=dtype.itemsize * len(rows), is_bigendian=False, data=data,
    )  # fmt: skip


def test_tracks_from_a_point_cloud() -> None:
    full = _cloud([("x", 7), ("y", 7), ("vx", 7), ("vy", 7), ("id", 6)], [(1.0, 2.0, 0.5, -0.25, 7), (3.0, -1.0, 0.0, 0.0, 9)])
    people, reason = tracks_from_cloud(full)
    assert reason is None and people is not None and people.ids == [7, 9]
    np.testing.assert_allclose(people.points, [[1.0, 2.0], [3.0, -1.0]])
    np.testing.assert_allclose(people.velocities, [[0.5, -0.25], [0.0, 0.0]])
    positions_only, _ = tracks_from_cloud(_cloud([("x", 8), ("y", 8)], [(1.5, 0.5)]))
    assert positions_only is not None and positions_only.ids is None and positions_only.velocities is None
    assert "need fields x, y" in str(tracks_from_cloud(_cloud([("x", 7), ("y", 7), ("vx", 7)], [(1.0, 2.0, 0.5)]))[1])
    cfg = load_config(None)
    fast = _cloud([("x", 7), ("y", 7), ("vx", 7), ("vy", 7), ("id", 5)], [(1.0, 2.0, 4.0, 0.0, 1)])
    assert read_input("detections", fast, cfg, InputLimits.from_config(cfg))[1] == "1 of 1 tracks faster than 3.0 m/s"


def test_given_track_ids_and_velocities_are_kept() -> None:
    tracker = DetectionTracker(gate=1.0, timeout=0.5, smoothing=1.0)
    tracker.update_tracks([7, 9], np.array([[0.0, 0.0], [5.0, 0.0]]), np.array([[0.4, 0.0], [0.0, 0.0]]), 0.0)
    # 9 is not in the next frame (kept until its timeout); 7 jumps 2 m, beyond the gate: still 7, as given
    tracker.update_tracks([7], np.array([[2.0, 0.0]]), np.array([[0.5, 0.1]]), 0.1)
    ids, positions, velocities = tracker.current(0.1)
    assert ids == [7, 9]
    np.testing.assert_allclose(positions, [[2.0, 0.0], [5.0, 0.0]])
    np.testing.assert_allclose(velocities, [[0.5, 0.1], [0.0, 0.0]])
    assert tracker.current(0.61)[0] == []
    # ids without velocities: differences of each id's positions (smoothing 1: the raw difference)
    tracker.update_tracks([3], np.array([[0.0, 0.0]]), None, 1.0)
    tracker.update_tracks([3], np.array([[0.1, 0.2]]), None, 1.2)
    np.testing.assert_allclose(tracker.current(1.2)[2], [[0.5, 1.0]])


# ---------------------------------------------------------------------------------------------- ROS parameters
def test_a_ros_parameters_file_is_a_configuration(tmp_path) -> None:
    path = tmp_path / "params.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    safety: {max_speed: 0.5, input_timeouts: {pose: 0.25, odom: 0.3, detections: 0.5}}\n"
        "irrl_safety:\n  ros__parameters:\n    safety: {rate_hz: 40.0}\n    topics: {cmd_vel: {name: base/cmd_vel}}\n"
    )
    cfg = load_config(path)
    assert (cfg.safety.max_speed, cfg.safety.rate_hz, cfg.topics.cmd_vel.name) == (0.5, 40.0, "base/cmd_vel")
    assert cfg.safety.input_timeouts == {"pose": 0.25, "odom": 0.3, "detections": 0.5}
    path.write_text("/**:\n  ros__parameters:\n    safety: {max_speed: 0.5}\nsafety: {rate_hz: 40.0}\n")
    with pytest.raises(ValueError, match="a ROS 2 parameters file holds only"):
        load_config(path)


def test_settings_with_a_ros_type_are_parameters() -> None:
    items = parameter_items(load_config(None))
    assert items["topics.cmd_vel.name"] == "/cmd_vel" and items["safety.rate_hz"] == 20.0
    assert items["safety.input_timeouts.pose"] == 0.3 and items["safety.required_inputs"] == ["pose", "odom", "detections"]
    assert items["frames.laser_offset"] == [0.0, 0.0, 0.0] and items["drive.mode"] == "holonomic"
    # no ROS type: a list of lists, free-form keyword arguments, unset values; the node name is fixed
    assert not {"episode.shuttle_points", "sim_env", "hybrid.roi", "safety.arena", "node_name"} & set(items)
