"""ROS 2 cases, run by tests/test_robot_ros.py inside a private network namespace with loopback-only DDS.

Not collected by a plain ``pytest`` run (the file name does not match ``test_*.py``): ``test_robot_ros.py``
runs ``unshare -n python -m sb3_irrl.robot.dds exec -- python -m pytest tests/robot_ros_cases.py`` and reports
each case. Every process here is a real rclpy participant: the simulated robot, the safety gate, the learner
(the environment) and this test process (a probe).

Run by hand: ``bash tests/ros_netns.sh python -m pytest tests/robot_ros_cases.py -q``.

Also the learner process of the safety cases: ``python tests/robot_ros_cases.py learner --config-json ...``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from sb3_irrl.robot import rclpy_available
from sb3_irrl.robot.config import RobotConfig, load_config
from sb3_irrl.robot.dds import interfaces
from sb3_irrl.robot.launch import module_command, script_command

HERE = os.path.abspath(__file__)
#: zero velocity must reach the robot within this long after a fault
STOP_BUDGET = 0.5
#: per-case fault -> zero latencies, written for the report
RESULTS: dict[str, float] = {}


def base_config(**sections: Any) -> RobotConfig:
    """A short shuttle (4 m), fast resets, no virtual pedestrians unless asked."""
    overrides: dict[str, Any] = {
        "episode": {"shuttle_points": [[0.0, -2.0], [0.0, 2.0]], "reset_timeout": 30.0},
        "hybrid": {"n_virtual": 0},
        "sim_robot": {"start": [0.0, -2.0, math.pi / 2]},
    }
    for key, value in sections.items():
        overrides[key] = {**overrides.get(key, {}), **value}
    return load_config(None, overrides=overrides)


# ---------------------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="session", autouse=True)
def private_network() -> None:
    """Refuse to start any DDS participant outside a private namespace with loopback-only DDS."""
    ok, why = rclpy_available()
    if not ok:
        pytest.skip(f"rclpy is not importable ({why}); install the robot extra")
    assert os.environ.get("SB3_IRRL_NETNS") == "1", "run through tests/test_robot_ros.py or tests/ros_netns.sh"
    assert interfaces() == ["lo"], f"not a private network namespace: {interfaces()}"
    profile = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE", "")
    assert os.path.isfile(profile)
    with open(profile) as handle:
        assert "127.0.0.1" in handle.read()
    assert os.environ.get("ROS_DOMAIN_ID", "0") != "0"


class Probe:
    """An rclpy node in this process: records /cmd_vel and publishes on demand."""

    def __init__(self, config: RobotConfig, watch: str | None = None) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import String

        from sb3_irrl.robot import ros_io

        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("probe", context=self.context, start_parameter_services=False)
        self.commands: list[tuple[float, float, float, float]] = []
        self.lock = threading.Lock()
        self.node.create_subscription(
            ros_io.command_message_type(config), config.topics.cmd_vel.name, self._on_cmd, ros_io.qos(config.topics.cmd_vel)
        )
        self.control = self.node.create_publisher(String, config.sim_robot.control_topic, 10)
        self._String = String
        # receipt times of the robot's pose: the stale-input fault starts at the last pose that arrived
        self.pose_times: list[float] = []
        from geometry_msgs import msg as geometry_msgs

        pose_type = getattr(geometry_msgs, config.topics.pose.type)
        self.node.create_subscription(
            pose_type, config.topics.pose.name, lambda _m: self.pose_times.append(time.time()), ros_io.qos(config.topics.pose)
        )
        #: receipt times of implausible messages on the watched input (``watch``: pose, odom or detections)
        self.bad_times: list[float] = []
        if watch is not None:
            self._watch(config, watch)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _watch(self, config: RobotConfig, name: str) -> None:
        from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
        from nav_msgs.msg import Odometry

        from sb3_irrl.robot import ros_io
        from sb3_irrl.robot.validation import InputLimits, check_detections, check_pose, check_twist

        limits = InputLimits.from_config(config)
        topic = getattr(config.topics, name)

        def bad(msg: Any) -> bool:
            if name == "pose":
                return check_pose(ros_io.pose2d_from_msg(msg.pose.pose), limits) is not None
            if name == "odom":
                return check_twist(ros_io.read_twist(msg.twist), limits) is not None
            return check_detections(ros_io.poses_from_pose_array(msg), limits, in_map=False) is not None

        def on_message(msg: Any) -> None:
            if bad(msg):
                self.bad_times.append(time.time())

        msg_type = {"pose": PoseWithCovarianceStamped, "odom": Odometry, "detections": PoseArray}[name]
        self.node.create_subscription(msg_type, topic.name, on_message, ros_io.qos(topic))

    def _on_cmd(self, msg: Any) -> None:
        from sb3_irrl.robot.ros_io import read_twist

        with self.lock:
            self.commands.append((time.time(), *read_twist(msg)))

    def driving(self, within: float = 0.4) -> bool:
        """Whether a non-zero velocity command arrived in the last ``within`` seconds (the robot is moving)."""
        now = time.time()
        with self.lock:
            recent = [c for c in self.commands[-50:] if now - c[0] < within]
        return any(abs(vx) + abs(vy) + abs(wz) > 1e-6 for _, vx, vy, wz in recent)

    def _spin(self) -> None:
        while not self._stop:
            self.executor.spin_once(timeout_sec=0.05)

    def send_control(self, command: dict[str, Any]) -> float:
        """Publish a sim-robot control message a few times (reliable enough); returns the wall time of the first."""
        # wait until DDS has matched the sim robot's control subscription: messages published before are lost
        deadline = time.time() + 10.0
        while self.control.get_subscription_count() == 0:
            if time.time() > deadline:
                raise AssertionError("the sim robot's control subscription was not discovered within 10 s")
            time.sleep(0.05)
        t = time.time()
        for _ in range(3):
            self.control.publish(self._String(data=json.dumps(command)))
            time.sleep(0.01)
        return t

    def close(self) -> None:
        import rclpy

        self._stop = True
        self.thread.join(timeout=2)
        self.executor.shutdown(timeout_sec=1)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class SimRobot:
    """The simulated robot as its own process, logging every command it receives."""

    def __init__(self, config: RobotConfig, log_path: str, env: dict[str, str] | None = None) -> None:
        self.log_path = log_path
        self.process = subprocess.Popen(
            module_command(
                "sb3_irrl.robot.sim_robot",
                ["--config-json", json.dumps(config.to_dict()), "--command-log", log_path, "--parent-death"],
            ),
            stdin=subprocess.DEVNULL,
            env=env,
        )

    def commands(self) -> list[tuple[float, float, float, float]]:
        """``(wall_time, vx, vy, wz)`` of every command received so far."""
        if not os.path.exists(self.log_path):
            return []
        rows = []
        with open(self.log_path) as handle:
            for line in handle:
                parts = line.split()
                if len(parts) == 4:
                    rows.append(tuple(float(v) for v in parts))
        return rows  # type: ignore[return-value]

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


@pytest.fixture
def sim_robot(tmp_path) -> Iterator[SimRobot]:
    robot = SimRobot(base_config(), str(tmp_path / "commands.log"))
    yield robot
    robot.close()


class Learner:
    """The learner (environment + a fixed policy) as its own process, so it can be killed."""

    def __init__(self, config: RobotConfig, *extra: str) -> None:
        self.process = subprocess.Popen(
            script_command(HERE, ["learner", "--config-json", json.dumps(config.to_dict()), *extra]),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            text=True,
        )
        self.lines: list[tuple[float, str]] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append((time.time(), line.strip()))

    def wait_for(self, prefix: str, timeout: float, since: float = -math.inf) -> str:
        deadline = time.time() + timeout
        while time.time() < deadline:
            for t, line in list(self.lines):
                if line.startswith(prefix) and t >= since:
                    return line
            if self.process.poll() is not None:
                break
            time.sleep(0.02)
        raise AssertionError(
            f"learner printed no {prefix!r} within {timeout} s; output: {[text for _, text in self.lines][-10:]}"
        )

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGCONT)
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def wait_moving(robot: SimRobot, timeout: float = 40.0) -> None:
    """Until the robot has received moving commands for a while."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        recent = [c for c in robot.commands() if c[0] > time.time() - 0.3]
        if len(recent) >= 3 and all(math.hypot(c[1], c[2]) > 0.05 for c in recent):
            return
        time.sleep(0.05)
    raise AssertionError(f"the robot never moved; last commands: {robot.commands()[-5:]}")


def zero_latency(robot: SimRobot, since: float, timeout: float = 3.0) -> float:
    """Seconds from ``since`` (wall time) to the first zero command the robot received after it."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        for t, vx, vy, wz in robot.commands():
            if t >= since and vx == 0.0 and vy == 0.0 and wz == 0.0:
                return t - since
        time.sleep(0.02)
    raise AssertionError(
        f"no zero command within {timeout} s; commands after the fault: {[c for c in robot.commands() if c[0] >= since][:10]}"
    )


def read_csv(path: Any) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def record(name: str, value: float) -> None:
    RESULTS[name] = value
    path = os.environ.get("SB3_IRRL_ROS_RESULTS")
    if path:
        with open(path, "a") as handle:
            handle.write(json.dumps({"case": name, "seconds": value}) + "\n")


# ---------------------------------------------------------------------------------------------- cases
def test_dds_stays_on_loopback(sim_robot: SimRobot) -> None:
    """Every UDP socket in the namespace (all of them ours) is bound to 127.0.0.1; the robot's topics flow."""
    probe = Probe(base_config())
    try:
        from nav_msgs.msg import Odometry

        from sb3_irrl.robot import ros_io

        received: list[float] = []
        cfg = base_config()
        probe.node.create_subscription(
            Odometry, cfg.topics.odom.name, lambda _m: received.append(time.time()), ros_io.qos(cfg.topics.odom)
        )
        deadline = time.time() + 20
        while len(received) < 20 and time.time() < deadline:
            time.sleep(0.05)
        assert len(received) >= 20, "no odometry from the simulated robot"
        with open("/proc/net/udp") as handle:
            rows = [line.split() for line in handle.readlines()[1:]]
        local = {row[1].split(":")[0] for row in rows}
        assert rows and local == {"0100007F"}, f"UDP sockets not on 127.0.0.1: {sorted(local)}"
        with open("/proc/net/igmp") as handle:
            groups = handle.read()
        assert "0100FFEF" not in groups.upper(), "a socket joined the DDS multicast group 239.255.0.1"
    finally:
        probe.close()


def test_episode_end_to_end_against_the_simulated_robot(sim_robot: SimRobot) -> None:
    """Spaces equal the simulator's; reset faces the goal; a policy drives to the goal; the next episode goes back."""
    from sb3_irrl.controllers import LinearPolicy
    from sb3_irrl.envs import CrowdNavEnv
    from sb3_irrl.robot.ros_env import RosCrowdNavEnv

    cfg = base_config(hybrid={"n_virtual": 2, "human_policy": "sfm", "cooperative": True})
    env = RosCrowdNavEnv(cfg)
    try:
        reference = CrowdNavEnv()
        assert env.observation_space == reference.observation_space and env.action_space == reference.action_space
        obs, info = env.reset(seed=3)
        assert env.observation_space.contains(obs)
        assert info["start"] == [0.0, -2.0] and info["goal"] == [0.0, 2.0] and info["n_virtual"] == 2
        assert obs["robot"][0] == pytest.approx(4.0, abs=0.3) and abs(obs["robot"][1]) < 0.3  # goal ahead
        assert obs["mask"].sum() == 2
        policy = LinearPolicy(v_pref=0.8)
        outcomes = []
        for episode in range(2):
            if episode:
                obs, info = env.reset(seed=4)
                assert info["start"] == [0.0, 2.0] and info["goal"] == [0.0, -2.0]
                assert obs["robot"][0] == pytest.approx(4.0, abs=0.3)  # turned around to face the goal
            total = 0.0
            for _ in range(200):
                obs, reward, terminated, truncated, info = env.step(policy(obs))
                assert env.observation_space.contains(obs)
                total += reward
                if terminated or truncated:
                    break
            assert info["outcome"] in ("success", "collision", "timeout")
            if info["outcome"] == "success":
                assert reward == 1.0 and info["nav_time"] < 8.0
            outcomes.append(info["outcome"])
        stats = env.latency_stats()
        assert stats["n"] >= 10
        record("env_step_latency_p99", stats["p99"])
    finally:
        env.close()
    # close() stops the robot: the last command it received is zero
    time.sleep(0.3)
    assert sim_robot.commands()[-1][1:] == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("fault", ["killed", "stalled", "nan_action", "stale_pose"])
def test_faults_stop_the_robot_within_half_a_second(sim_robot: SimRobot, fault: str) -> None:
    """The learner (its own process) drives; a fault; zero velocity reaches the robot node within 0.5 s."""
    cfg = base_config()
    probe = Probe(cfg) if fault == "stale_pose" else None
    extra = ["--nan-after", "3.0"] if fault == "nan_action" else []
    learner = Learner(cfg, *extra)
    try:
        learner.wait_for("SAFETY_PID", 60)
        wait_moving(sim_robot)
        if fault == "killed":
            t_fault = time.time()
            learner.process.kill()
        elif fault == "stalled":
            t_fault = time.time()
            learner.process.send_signal(signal.SIGSTOP)
        elif fault == "nan_action":
            line = learner.wait_for("NAN_AT", 30)
            t_fault = float(line.split()[1])
        else:
            assert probe is not None
            t_mute = probe.send_control({"mute": ["pose"]})
            # A control message can be lost while DDS is busy (seen once in CI): repeat the mute until the
            # poses stop, so the test measures the gate and not the test's own control channel.
            deadline = t_mute + 5.0
            while time.time() < deadline:
                time.sleep(0.25)
                if not probe.pose_times or time.time() - probe.pose_times[-1] > 0.5:
                    break
                probe.send_control({"mute": ["pose"]})
            last_pose = probe.pose_times[-1] if probe.pose_times else t_mute
            assert time.time() - last_pose > 0.5, "the sim robot kept publishing its pose after 5 s of mute commands"
            # the inputs go stale when the last pose arrives (the command may take a moment to reach the robot)
            t_fault = max(last_pose, t_mute)
            record("stale_pose_mute_delay", t_fault - t_mute)
        latency = zero_latency(sim_robot, t_fault)
        record(f"zero_after_{fault}", latency)
        assert latency < STOP_BUDGET, f"zero velocity reached the robot {latency:.3f} s after the fault ({fault})"
        if fault == "killed":
            pid = int(learner.wait_for("SAFETY_PID", 1).split()[1])
            deadline = time.time() + 5
            while time.time() < deadline and os.path.exists(f"/proc/{pid}") and "zombie" not in _state(pid):
                time.sleep(0.05)
            assert not os.path.exists(f"/proc/{pid}") or "zombie" in _state(pid), "the safety gate outlived the learner"
            time.sleep(0.3)
            tail = [c for c in sim_robot.commands() if c[0] > t_fault + latency]
            assert all(c[1:] == (0.0, 0.0, 0.0) for c in tail), "a non-zero command after the stop"
        if fault == "stalled":
            # the learner wakes up: the robot stays stopped, the episode ends, the next reset moves it again
            time.sleep(0.3)
            t_cont = time.time()
            learner.process.send_signal(signal.SIGCONT)
            line = learner.wait_for("END aborted", 10, since=t_cont)
            t_end = next(t for t, text in learner.lines if text == line)
            assert json.loads(line.split(" ", 2)[2])["aborted"].startswith("stalled: "), line
            time.sleep(0.6)
            moving = [c for c in sim_robot.commands() if t_fault + latency < c[0] < t_end + 0.4 and any(c[1:])]
            assert not moving, f"the robot drove on after the stall: {moving[:5]}"
            record("stall_end_after_resume", t_end - t_cont)
            wait_moving(sim_robot, timeout=40)
    finally:
        learner.close()
        if probe is not None:
            probe.close()


@pytest.mark.parametrize("bad_input", ["pose", "odom", "detections"])
def test_bad_sensor_data_is_rejected(sim_robot: SimRobot, bad_input: str) -> None:
    """NaN, inf and far-off values on one input in bursts of one message, 0.15 s and 1 s: every bad message is
    rejected and counted; the short bursts leave the episode running; the long one stops the robot within 0.5 s
    of its first bad message and aborts the episode; the learner goes on to the next episode and drives again."""
    cfg = base_config()
    probe = Probe(cfg, watch=bad_input)
    learner = Learner(cfg, "--speed", "0.3")
    try:
        learner.wait_for("SAFETY_PID", 60)
        wait_moving(sim_robot)
        t_first = probe.send_control({"corrupt": {"input": bad_input, "seconds": 0.0, "value": "nan"}})
        time.sleep(0.5)
        probe.send_control({"corrupt": {"input": bad_input, "seconds": 0.15, "value": "inf"}})
        time.sleep(0.6)
        short_bursts = len(probe.bad_times)
        assert short_bursts >= 2, f"the short bursts were not published ({short_bursts} bad messages seen)"
        t_long = probe.send_control({"corrupt": {"input": bad_input, "seconds": 1.0, "value": "far"}})
        # an episode ended by its input going stale alone would be the short bursts' doing (several inputs stale
        # at once is this process starved on a loaded machine, which the gate rightly stops for too)
        ended = [text for t, text in learner.lines if text.startswith("END") and t >= t_first]
        assert not [text for text in ended if f'"stale inputs: {bad_input}"' in text], f"a short burst aborted: {ended}"
        deadline = time.time() + 3.0
        while time.time() < deadline and not [t for t in probe.bad_times if t >= t_long]:
            time.sleep(0.01)
        first_bad = min(t for t in probe.bad_times if t >= t_long)
        latency = zero_latency(sim_robot, first_bad)
        record(f"zero_after_bad_{bad_input}", latency)
        assert latency < STOP_BUDGET, f"zero velocity {latency:.3f} s after the first bad {bad_input} message"
        line = learner.wait_for("END aborted", 10, since=t_long)
        t_end = next(t for t, text in learner.lines if text == line)
        counts = json.loads(line.split(" ", 2)[2])
        # the counts are those of the aborting step: compare with what the probe had seen 0.1 s before it printed
        seen = len([t for t in probe.bad_times if t <= t_end - 0.1])
        assert counts["rejected"][bad_input] >= max(0.8 * seen, 3), (counts, seen)
        assert counts["gate_rejected"][bad_input] >= 1, counts
        assert "stale inputs" in counts["aborted"] and bad_input in counts["aborted"], counts
        # the learner lives on: a new episode, the robot drives again
        t_end = time.time()
        deadline = time.time() + 40
        while time.time() < deadline and not [1 for t, text in learner.lines if text == "RESET" and t >= t_end]:
            assert learner.process.poll() is None, "the learner exited"
            time.sleep(0.05)
        wait_moving(sim_robot)
    finally:
        learner.close()
        probe.close()


def _state(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/status") as handle:
            return handle.read().lower()
    except OSError:
        return "gone"


def test_in_process_gate_and_twist_stamped(tmp_path) -> None:
    """The gate in the learner's process and TwistStamped commands: one episode reaches the goal."""
    from sb3_irrl.controllers import LinearPolicy
    from sb3_irrl.robot.ros_env import RosCrowdNavEnv

    cfg = base_config(safety={"spawn_process": False}, topics={"cmd_vel": {"name": "/cmd_vel", "type": "TwistStamped"}})
    robot = SimRobot(cfg, str(tmp_path / "commands.log"))
    env = RosCrowdNavEnv(cfg)
    try:
        obs, _ = env.reset(seed=0)
        policy = LinearPolicy()
        for _ in range(100):
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            if terminated or truncated:
                break
        assert info["outcome"] == "success" and reward == 1.0
    finally:
        env.close()
        time.sleep(0.3)
        commands = robot.commands()
        robot.close()
    assert commands and commands[-1][1:] == (0.0, 0.0, 0.0)
    assert max(math.hypot(c[1], c[2]) for c in commands) == pytest.approx(1.0, abs=1e-6)  # v_pref reached, not exceeded


def test_differential_drive_turns_the_holonomic_command_into_v_and_omega(tmp_path) -> None:
    """A differential base and ``drive.mode = differential``: the request (0.3, 0.2) reaches the base as
    v = 0.3 m/s, omega = 0.2 / 0.4 = 0.5 rad/s (look-ahead 0.4 m), never sideways; the robot turns at that rate."""
    from sb3_irrl.robot.ros_env import RosCrowdNavEnv

    cfg = base_config(drive={"kinematics": "differential", "mode": "differential", "lookahead": 0.4})
    robot = SimRobot(cfg, str(tmp_path / "commands.log"))
    env = RosCrowdNavEnv(cfg)
    try:
        env.reset(seed=0)
        yaw_start = env._robot_yaw
        t_start = time.time()
        for _ in range(8):  # 2 s
            _, _, terminated, truncated, info = env.step(np.array([0.3, 0.2]))
            assert not (terminated or truncated), info
        np.testing.assert_allclose(info["executed_action"], [0.3, 0.2], atol=1e-6)
        turned = wrap(env._robot_yaw - yaw_start)
    finally:
        env.close()
        time.sleep(0.3)
        commands = robot.commands()
        robot.close()
    during = [c for c in commands if t_start + 0.5 < c[0] < t_start + 1.9]
    assert len(during) > 10
    assert all(c[2] == 0.0 for c in commands), "a sideways command reached the differential base"
    np.testing.assert_allclose([c[1] for c in during], 0.3, atol=1e-6)
    np.testing.assert_allclose([c[3] for c in during], 0.5, atol=1e-6)
    # 2 s at 0.5 rad/s, less the ramp-up (4 rad/s^2: 0.03 rad) and the last observation's age
    assert 0.8 < turned < 1.05, turned


def test_wrong_frames_and_old_stamps_keep_the_robot_still(sim_robot: SimRobot) -> None:
    """Detections in a frame other than the configured laser frame are refused, and reset says why; poses whose
    header stamp is 1 s old are stale on arrival; with both right, the robot is ready."""
    from sb3_irrl.robot.ros_env import RosCrowdNavEnv

    probe = Probe(base_config())
    try:
        env = RosCrowdNavEnv(base_config(frames={"laser": "base_scan"}, episode={"reset_timeout": 3.0}))
        try:
            with pytest.raises(RuntimeError) as error:
                env.reset(seed=0)
            message = str(error.value)
            assert "stale inputs ['detections']" in message, message
            assert "detections message in frame 'laser', expected 'base_scan' (frames.laser) or 'map' (frames.map)" in message
            # at least one refused message counted (how many arrive within the timeout depends on the machine's load)
            assert env._snapshot(time.monotonic())["rejected"]["detections"] >= 1
        finally:
            env.close()
        probe.send_control({"stamp_offset": {"pose": -1.0}})
        env = RosCrowdNavEnv(base_config(episode={"reset_timeout": 3.0}))
        try:
            with pytest.raises(RuntimeError, match=r"stale inputs \['pose'\]"):
                env.reset(seed=0)
            assert env._snapshot(time.monotonic())["stamp_age"]["pose"] == pytest.approx(1.0, abs=0.1)
            probe.send_control({"stamp_offset": {"pose": 0.0}})
            _, info = env.reset(seed=0)
            assert info["start"] == [0.0, -2.0]
        finally:
            env.close()
    finally:
        probe.close()
    moving = [c for c in sim_robot.commands() if any(c[1:])]
    # only the reset's turn to face the goal may move the robot, never while an input was refused
    assert all(c[1] == 0.0 and c[2] == 0.0 for c in moving), moving[:5]


def test_tracks_with_ids_and_velocities_are_used_as_given(sim_robot: SimRobot) -> None:
    """A tracker's PointCloud2 (x, y, vx, vy, id) in the map frame: the person reaches the observation with the
    tracker's velocity and id; the same cloud without velocities and ids is tracked here (positions only)."""
    from sb3_irrl.robot import ros_io
    from sb3_irrl.robot.ros_env import RosCrowdNavEnv

    cfg = base_config(topics={"detections": {"name": "/people_tracks", "type": "PointCloud2"}})
    probe = Probe(cfg)
    publisher = probe.node.create_publisher(
        ros_io.detections_message_type(cfg), cfg.topics.detections.name, ros_io.qos(cfg.topics.detections)
    )
    full = [True]
    stop = threading.Event()

    def publish() -> None:
        while not stop.is_set():
            stamp = probe.node.get_clock().now().to_msg()
            if full[0]:
                msg = ros_io.make_track_cloud(stamp, "map", np.array([[1.0, -1.0]]), np.array([[0.5, 0.0]]), [42])
            else:
                msg = ros_io.make_track_cloud(stamp, "map", np.array([[1.0, -1.0]]))
            publisher.publish(msg)
            stop.wait(0.1)

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    env = RosCrowdNavEnv(cfg)
    try:
        obs, info = env.reset(seed=0)
        assert info["n_detected"] == 1
        snap = env._snapshot(time.monotonic())
        assert snap["track_ids"] == [42]
        # robot at (0, -2) facing +y: the person 1 m right and 1 m ahead, moving to the robot's right at 0.5 m/s
        np.testing.assert_allclose(obs["humans"][0], [1.0, -1.0, 0.0, -0.5], atol=0.05)
        full[0] = False
        time.sleep(0.3)
        obs, _ = env.reset(seed=1)  # forgets track 42; the positions-only person gets this tracker's first id
        snap = env._snapshot(time.monotonic())
        assert snap["track_ids"] == [0]
        np.testing.assert_allclose(obs["humans"][0], [1.0, -1.0, 0.0, 0.0], atol=0.05)  # standing still
    finally:
        env.close()
        stop.set()
        thread.join()
        probe.close()


def test_launch_starts_the_three_nodes_in_a_namespace_with_remapping_and_parameters(tmp_path) -> None:
    """``python -m sb3_irrl.robot.launch``: the simulated robot, the gate and a learner, all in ``/lab`` (relative
    topic names), ``cmd_vel`` remapped to ``base/cmd_vel``, ``safety.max_speed`` set to 0.4 by a ROS parameter;
    the learner asks for 0.6 m/s, the base gets 0.4 m/s on /lab/base/cmd_vel; SIGTERM stops all three."""
    import shlex

    from sb3_irrl.robot.config import save_config

    names = {"cmd_vel": "cmd_vel", "odom": "odom", "pose": "mcl_pose", "detections": "dr_spaam_detections"}
    names.update(goal="goal_pose", markers="virtual_pedestrians")
    names.update(cmd_request="irrl/cmd_request", safety_status="irrl/safety_status")
    topics = {key: {"name": name} for key, name in names.items()}
    cfg = base_config(topics=topics, safety={"external": True}, sim_robot={"control_topic": "irrl/sim_robot/control"})
    path = tmp_path / "lab.yaml"
    save_config(cfg, path)
    learner = script_command(HERE, ["learner", "--config", str(path)])
    command = module_command(
        "sb3_irrl.robot.launch",
        ["--config", str(path), "--namespace", "/lab", "--sim-robot", "--learner", shlex.join(learner),
         "--ros-args", "-r", "cmd_vel:=base/cmd_vel", "-p", "safety.max_speed:=0.4"],
    )  # fmt: skip
    launcher = subprocess.Popen(command, stdin=subprocess.DEVNULL)
    probe = Probe(base_config(topics={"cmd_vel": {"name": "/lab/base/cmd_vel"}}))
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            with probe.lock:
                speeds = [math.hypot(c[1], c[2]) for c in probe.commands]
            if len([v for v in speeds if v > 0.35]) >= 10:
                break
            assert launcher.poll() is None, f"the launcher exited with {launcher.returncode}"
            time.sleep(0.1)
        assert speeds and max(speeds) == pytest.approx(0.4, abs=1e-6), max(speeds or [0.0])
        expected = {("irrl_sim_robot", "/lab"), ("irrl_safety", "/lab"), ("irrl_env", "/lab")}
        deadline = time.time() + 15  # the graph (ros_discovery_info) may lag behind the topics
        while not expected <= (nodes := set(probe.node.get_node_names_and_namespaces())) and time.time() < deadline:
            time.sleep(0.2)
        assert expected <= nodes, nodes
        topic_names = {name for name, _ in probe.node.get_topic_names_and_types()}
        assert {"/lab/base/cmd_vel", "/lab/odom", "/lab/mcl_pose", "/lab/irrl/cmd_request"} <= topic_names
        assert "/cmd_vel" not in topic_names and "/lab/cmd_vel" not in topic_names
        launcher.send_signal(signal.SIGTERM)
        assert launcher.wait(timeout=20) == 128 + signal.SIGTERM
        time.sleep(0.3)
        with probe.lock:
            assert probe.commands[-1][1:] == (0.0, 0.0, 0.0)
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
        probe.close()


def _ros_wheel_entries() -> tuple[list[str], list[str]]:
    """Top-level site-packages entries of the ROS 2 wheels, and the other entries (the rest of the environment)."""
    import importlib.metadata as metadata
    import site

    site_dir = next(p for p in site.getsitepackages() if os.path.isdir(os.path.join(p, "rclpy")))
    ros: set[str] = set()
    for dist in metadata.distributions():
        name = (dist.metadata["Name"] or "").lower().replace("_", "-")
        files = list(dist.files or [])
        installs_beside = any(f.parts[0] == ".." for f in files)  # shared libraries into <prefix>/lib, share/
        if name.startswith(("ros-", "rosidl-", "rosgraph-")) or installs_beside:
            ros |= {f.parts[0] for f in files if f.parts[0] not in ("..", "__pycache__")}
    entries = [e for e in os.listdir(site_dir) if not e.endswith(".pth") and e != "__pycache__"]
    return [os.path.join(site_dir, e) for e in entries if e in ros], [
        os.path.join(site_dir, e) for e in entries if e not in ros
    ]


def test_the_package_runs_on_a_system_ros_layout(tmp_path) -> None:
    """ROS 2 laid out as a distribution installs it (``/opt/ros/<distro>``: ``lib/`` with the shared libraries,
    ``share/`` with the ament index, ``lib/python3.X/site-packages`` with rclpy and the messages, found through
    ``PYTHONPATH``/``LD_LIBRARY_PATH``/``AMENT_PREFIX_PATH`` as ``setup.bash`` sets them), and an interpreter that
    sees no ROS wheel: the safety gate node starts and takes a parameter from the command line."""
    import rclpy

    rclpy_dir = os.path.dirname(os.path.dirname(rclpy.__file__))
    if not os.path.isdir(os.path.join(sys.prefix, "share", "ament_index")) or not rclpy_dir.startswith(sys.prefix):
        pytest.skip(f"rclpy is not from the PyPI wheels ({rclpy.__file__}): this machine's own layout is in use")
    ros_entries, other_entries = _ros_wheel_entries()
    prefix = tmp_path / "opt" / "ros" / "jazzy"
    py = f"python{sys.version_info.major}.{sys.version_info.minor}"
    ros_site, lib, deps = prefix / "lib" / py / "site-packages", prefix / "lib", tmp_path / "deps"
    for folder in (ros_site, deps):
        folder.mkdir(parents=True)
    for entry in ros_entries:
        if entry.endswith(".libs"):  # the wheels' vendored libraries: in <prefix>/lib on a distribution
            for name in os.listdir(entry):
                if not (lib / name).exists():  # the same vendored library in several wheels
                    (lib / name).symlink_to(os.path.join(entry, name))
        else:
            (ros_site / os.path.basename(entry)).symlink_to(entry)
    for entry in other_entries:
        (deps / os.path.basename(entry)).symlink_to(entry)
    for name in os.listdir(os.path.join(sys.prefix, "lib")):
        if ".so" in name and not (lib / name).exists():
            (lib / name).symlink_to(os.path.join(sys.prefix, "lib", name))
    (prefix / "share").symlink_to(os.path.join(sys.prefix, "share"))
    project = os.path.dirname(os.path.dirname(HERE))
    env = {key: value for key, value in os.environ.items() if not key.startswith(("_ROS_WHEELS", "LD_LIBRARY", "PYTHON"))}
    env.update(
        PYTHONPATH=os.pathsep.join([project, str(deps), str(ros_site)]),
        LD_LIBRARY_PATH=str(lib),
        AMENT_PREFIX_PATH=str(prefix),
        RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
    )
    check = (
        "import json, sys, rclpy\n"
        "from sb3_irrl.robot.config import load_config\n"
        "from sb3_irrl.robot.safety_node import SafetyNode\n"
        "rclpy.init(args=['x', '--ros-args', '-p', 'safety.max_speed:=0.7'])\n"
        "node = SafetyNode(load_config(None))\n"
        "print(json.dumps({'rclpy': rclpy.__file__, 'max_speed': node.config.safety.max_speed,"
        " 'wheels': [p for p in sys.path if 'site-packages' in p and 'opt/ros' not in p and 'deps' not in p]}))\n"
        "node.close(); node.destroy_node(); rclpy.shutdown()\n"
    )
    # -S: no site-packages of this interpreter (and so none of the wheels' start-up hooks)
    run = subprocess.run([sys.executable, "-S", "-c", check], env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr[-3000:]
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert result["rclpy"].startswith(str(ros_site)), result
    assert result["max_speed"] == 0.7 and result["wheels"] == [], result


def wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def test_online_workflow_resumes_after_a_kill(sim_robot: SimRobot, tmp_path) -> None:
    """Pre-trained model -> evaluate -> IRRL learns -> evaluate -> Table II; killed mid-learning, resumed, no state lost."""
    import torch

    from sb3_irrl import IRRL
    from sb3_irrl.envs import CrowdNavEnv
    from sb3_irrl.wrappers.residual import ResidualActionWrapper

    torch.set_num_threads(1)
    pre = IRRL("GNNPolicy", ResidualActionWrapper(CrowdNavEnv(human_policy="sfm", n_humans=2, max_humans=5), "sfm"), seed=0)
    pre.learn(100)
    pre_path = str(tmp_path / "pre.zip")
    pre.save(pre_path)
    out = tmp_path / "online"
    cfg = base_config(hybrid={"n_virtual": 2})
    args = ["online", "--model", pre_path, "--out", str(out), "--config-json", json.dumps(cfg.to_dict())]

    def run() -> subprocess.Popen[str]:
        return subprocess.Popen(script_command(HERE, args), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True)

    first = run()
    ckpt = out / "checkpoints" / "learner.zip"
    state_path = out / "state.json"
    deadline = time.time() + 240
    while time.time() < deadline:
        if state_path.exists() and json.loads(state_path.read_text())["done"]["learn"] == 1:
            break
        assert first.poll() is None, f"the online run ended early: {first.communicate()[0][-3000:]}"
        time.sleep(0.1)
    else:
        raise AssertionError("no learning episode was checkpointed in time")
    time.sleep(1.5)  # into the second learning episode
    t_kill = time.time()
    first.kill()
    first.wait()
    assert zero_latency(sim_robot, t_kill) < STOP_BUDGET
    checkpoint = IRRL.load(str(ckpt), device="cpu")
    rows = read_csv(out / "episodes.csv")
    learn_rows = [r for r in rows if r["phase"] == "learn"]
    assert getattr(checkpoint, "online_learn_episodes", None) == 1 and [r["index"] for r in learn_rows] == ["0"]
    assert checkpoint.num_timesteps == 100 + int(learn_rows[0]["steps"])

    # the resumed run meets bad sensor data while it learns: 0.15 s of infinite odometry (shorter than its staleness
    # limit), then 1 s of NaN poses or NaN detection rows (longer: the episode is aborted), by turns, each sent while
    # the robot moves, so that a burst cannot fall wholly into the start-up or between episodes; it must finish,
    # its weights finite
    second = run()
    probe = Probe(cfg)
    bursts = [("odom", 0.15, "inf"), ("pose", 1.0, "nan"), ("odom", 0.15, "inf"), ("detections", 1.0, "nan")]
    sent = 0
    try:
        deadline = time.time() + 300
        while second.poll() is None and time.time() < deadline:
            learning = state_path.exists() and json.loads(state_path.read_text())["done"]["learn"] < 3
            if learning and probe.driving():
                name, seconds, value = bursts[sent % len(bursts)]
                probe.send_control({"corrupt": {"input": name, "seconds": seconds, "value": value}})
                sent += 1
                time.sleep(seconds + 0.4)
            else:
                time.sleep(0.05)
        output, _ = second.communicate(timeout=60)
    finally:
        probe.close()
    assert second.returncode == 0, output[-3000:]
    assert sent >= 2, f"only {sent} bursts were sent while the run learned"
    rows = read_csv(out / "episodes.csv")
    assert [(r["phase"], r["index"]) for r in rows] == [
        ("before", "0"),
        ("learn", "0"),
        ("learn", "1"),
        ("learn", "2"),
        ("after", "0"),
    ]
    final = IRRL.load(str(ckpt), device="cpu")
    learned_steps = sum(int(r["steps"]) for r in rows if r["phase"] == "learn")
    assert getattr(final, "online_learn_episodes", None) == 3
    assert final.num_timesteps == 100 + learned_steps  # the learner continued from the checkpoint, not restarted
    pre_params = torch.nn.utils.parameters_to_vector(IRRL.load(pre_path, device="cpu").policy.parameters())
    final_params = torch.nn.utils.parameters_to_vector(final.policy.parameters())
    assert not torch.equal(final_params, pre_params)
    assert bool(torch.isfinite(final_params).all()), "non-finite weights after the bad sensor data"
    outcomes = [r["outcome"] for r in rows if r["phase"] == "learn" and r["index"] != "0"]
    assert "aborted" in outcomes, f"no learning episode was aborted by the bad data: {outcomes}"
    table = (out / "table.md").read_text()
    assert "| Before |" in table and "| After |" in table and "Success" in table
    bags = sorted(p.name for p in (out / "bags").iterdir())
    # learn_001.1: the episode the kill cut off, reindexed and kept beside the redone one
    assert [b for b in bags if not b.startswith("after_")] == [
        "before_000",
        "learn_000",
        "learn_001",
        "learn_001.1",
        "learn_002",
    ]
    # a burst sent near the end of learn_002 can last into the evaluation after it: that evaluation episode is then
    # aborted, redone and its bag kept beside the redone one (after_000.1), as for the killed learning episode
    after_bags = [b for b in bags if b.startswith("after_")]
    assert after_bags[0] == "after_000" and all(b == f"after_000.{i}" for i, b in enumerate(after_bags[1:], 1))
    from rosbags.rosbag2 import Reader

    for name, least in (("learn_001", 10), ("learn_001.1", 3)):  # the killed episode ran about 1.5 s
        with Reader(out / "bags" / name) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/cmd_vel"] > least and counts["/odom"] > least and counts["/irrl/cmd_request"] > least // 2


# ---------------------------------------------------------------------------------------------- bags
#: the topic of the recording cases (std_msgs/String, numbered messages)
CHATTER = "/irrl_test/chatter"


def recorder_main(argv: list[str]) -> int:
    """A recording process: a bag of ``CHATTER`` at ``--bag``; records until killed, or ``--stop`` at once."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from sb3_irrl.robot.recorder import BagRecorder

    parser = argparse.ArgumentParser()
    parser.add_argument("--bag", required=True)
    parser.add_argument("--stop", action="store_true", help="close the new bag right away and exit")
    args = parser.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("bag_test_recorder")
    recorder = BagRecorder(node, {CHATTER: ("std_msgs/msg/String", base_config().topics.safety_status)})
    recorder.start(args.bag)
    print(f"KEPT {recorder.kept}", flush=True)
    if args.stop:
        print(f"STOPPED {recorder.stop()}", flush=True)
        recorder.close()
        return 0
    print("RECORDING", flush=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while True:
        executor.spin_once(timeout_sec=0.05)


def _bag_strings(path: Any) -> list[str]:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_HUMBLE)
    with Reader(path) as reader:
        return [typestore.deserialize_cdr(raw, con.msgtype).data for con, _, raw in reader.messages()]


def test_kill_9_mid_recording_leaves_a_readable_bag_that_a_rerun_keeps(tmp_path) -> None:
    """SIGKILL of the recording process: the bag's database holds every message published until the last commit
    before the kill; a rerun reindexes it, keeps it beside the new bag and deletes nothing."""
    import rclpy
    from std_msgs.msg import String

    from sb3_irrl.robot import ros_io
    from sb3_irrl.robot.recorder import COMMIT_INTERVAL

    bag = tmp_path / "learn_001"
    child = subprocess.Popen(
        script_command(HERE, ["recorder", "--bag", str(bag)]), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bag_test_talker", context=context, start_parameter_services=False)
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "KEPT None"
        assert child.stdout.readline().strip() == "RECORDING"
        publisher = node.create_publisher(String, CHATTER, ros_io.qos(base_config().topics.safety_status))
        deadline = time.time() + 10.0
        while publisher.get_subscription_count() == 0:
            assert time.time() < deadline, "the recorder's subscription was not discovered within 10 s"
            time.sleep(0.05)
        time.sleep(0.2)  # let the reliable match settle on both sides
        published = [f"message {i}" for i in range(200)]
        for text in published:
            publisher.publish(String(data=text))
            time.sleep(0.005)
        time.sleep(3 * COMMIT_INTERVAL + 0.2)
        child.kill()
        child.wait()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert child.returncode == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()  # what a crash leaves: the database, no index
    kept = _bag_strings(bag / "learn_001.db3")  # readable as it is
    record("bag_messages_kept_after_kill_9_of_200", float(len(kept)))
    assert kept == published

    rerun = subprocess.run(
        script_command(HERE, ["recorder", "--bag", str(bag), "--stop"]),
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    assert rerun.stdout.split("\n")[:2] == [f"KEPT {bag}.1", "STOPPED 0"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["learn_001", "learn_001.1"]
    assert (bag.parent / "learn_001.1" / "metadata.yaml").exists()
    assert _bag_strings(bag.parent / "learn_001.1") == published  # a bag directory again, nothing lost
    assert _bag_strings(bag) == []  # the new bag, beside the old one


def test_the_gate_notices_a_dead_base_driver_while_the_learner_records(tmp_path) -> None:
    """The learner's node subscribes /cmd_vel to record it; SIGKILL of the base driver must still read as
    "nobody is listening" once DDS drops the dead participant."""
    import rclpy

    from sb3_irrl.robot.recorder import BagRecorder, default_topics
    from sb3_irrl.robot.safety_node import SafetyNode

    cfg = base_config()
    # the peers drop a participant that stopped announcing itself after its lease (Fast DDS: 20 s by default);
    # the driver here announces a 2 s lease, as a robot's DDS profile may
    with open(os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"]) as handle:
        profile = handle.read()
    lease = (
        "<builtin><discovery_config><leaseDuration><sec>2</sec></leaseDuration>"
        "<leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement></discovery_config>"
    )
    assert profile.count("<builtin>") == 1
    short_lease = tmp_path / "short_lease.xml"
    short_lease.write_text(profile.replace("<builtin>", lease))
    robot = SimRobot(
        cfg, str(tmp_path / "commands.log"), env=dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(short_lease))
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    gate = SafetyNode(cfg, context=context)
    learner_node = rclpy.create_node(f"{cfg.node_name}_env", context=context, start_parameter_services=False)
    recorder = BagRecorder(learner_node, default_topics(cfg))
    try:
        deadline = time.time() + 20.0
        while not gate.has_subscriber():
            assert time.time() < deadline, "the base driver's /cmd_vel subscription was not discovered within 20 s"
            time.sleep(0.05)
        t_kill = time.time()
        robot.process.kill()
        robot.process.wait()
        deadline = time.time() + 10.0
        while gate.has_subscriber():
            assert time.time() < deadline, "the gate still counts a listener 10 s after the base driver died"
            time.sleep(0.05)
        noticed = time.time() - t_kill
        record("gate_notices_dead_driver_2s_lease", noticed)
        assert noticed > 1.0  # noticed by the lease running out (the kill announces nothing), not by chance
        assert gate._cmd_pub.get_subscription_count() >= 1  # the recorder still listens; it does not count
        out = gate.gate.output(time.monotonic(), gate.has_subscriber())
        assert not out.moving and out.reason == "no subscriber on the command topic"
        assert (out.vx, out.vy, out.wz) == (0.0, 0.0, 0.0)
    finally:
        recorder.close()
        gate.close()
        gate.destroy_node()
        learner_node.destroy_node()
        rclpy.try_shutdown(context=context)
        robot.close()


# ---------------------------------------------------------------------------------------------- learner process
def learner_main(argv: list[str]) -> int:
    """A learner process: the environment driven forward at constant speed, episode after episode."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--config-json", default=None)
    parser.add_argument("--config", default=None, help="a configuration file instead of --config-json")
    parser.add_argument("--speed", type=float, default=0.6)
    parser.add_argument("--nan-after", type=float, default=-1.0, help="one NaN action this many seconds after moving")
    parser.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=None)
    args = parser.parse_args(argv)
    from sb3_irrl.robot.config import config_from_dict
    from sb3_irrl.robot.ros_env import RosCrowdNavEnv

    config = config_from_dict(json.loads(args.config_json)) if args.config_json else load_config(args.config)
    env = RosCrowdNavEnv(config, ros_args=["--ros-args", *args.ros_args] if args.ros_args is not None else [])
    pid = env._safety_process.pid if env._safety_process is not None else -1
    print(f"SAFETY_PID {pid}", flush=True)
    nan_at = None
    try:
        while True:
            env.reset()
            print("RESET", flush=True)
            if nan_at is None and args.nan_after >= 0:
                nan_at = time.monotonic() + args.nan_after
            while True:
                action = np.array([args.speed, 0.0])
                if nan_at is not None and time.monotonic() >= nan_at:
                    action = np.array([math.nan, 0.0])
                    print(f"NAN_AT {time.time():.6f}", flush=True)
                    nan_at = math.inf
                _, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    counts = {
                        "rejected": info["rejected_inputs"],
                        "gate_rejected": info["safety"].get("rejected_inputs", {}),
                        "aborted": info.get("aborted", ""),
                    }
                    print(f"END {info['outcome']} {json.dumps(counts)}", flush=True)
                    break
    finally:
        env.close()


def online_main(argv: list[str]) -> int:
    """The online command with a configuration given as JSON (as the tests pass it)."""
    from sb3_irrl.experiments.online import OnlineSettings, run_online
    from sb3_irrl.robot.config import config_from_dict

    parser = argparse.ArgumentParser()
    parser.add_argument("--model", required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--config-json", required=True)
    args = parser.parse_args(argv)
    config = config_from_dict(json.loads(args.config_json))
    settings = OnlineSettings(model=args.model, out_dir=args.out, config=config, eval_episodes=1, learn_episodes=3)
    print(run_online(settings)["table"], flush=True)
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["learner"]:
        sys.exit(learner_main(sys.argv[2:]))
    if sys.argv[1:2] == ["online"]:
        sys.exit(online_main(sys.argv[2:]))
    if sys.argv[1:2] == ["recorder"]:
        sys.exit(recorder_main(sys.argv[2:]))
    raise SystemExit("usage: robot_ros_cases.py learner --config-json JSON")
