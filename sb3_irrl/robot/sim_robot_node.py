"""The simulated robot as an rclpy node (:class:`SimRobotNode`) and its process (:func:`main`).

The bases it integrates are in :mod:`sb3_irrl.robot.sim_robot` (no ROS).
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any, TextIO

import numpy as np
import rclpy
from geometry_msgs.msg import Pose, PoseArray, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from sb3_irrl.envs.task import CrowdNavTask
from sb3_irrl.robot import ros_io
from sb3_irrl.robot.config import RobotConfig, load_config
from sb3_irrl.robot.hybrid import ShuttleFrame, VirtualCrowd, rotation
from sb3_irrl.robot.node_process import node_options, spin_until_signal
from sb3_irrl.robot.ros_params import declare_config
from sb3_irrl.robot.sim_robot import TRACK_ID_BASE, DifferentialBase, MecanumBase

__all__ = ["SimRobotNode", "main"]


class SimRobotNode(Node):
    """The robot side as an rclpy node ``<node_name>_sim_robot`` (see :mod:`sb3_irrl.robot.sim_robot`).

    :param config: the robot configuration (None: the defaults); its settings are declared as parameters of the
        node (:mod:`sb3_irrl.robot.ros_params`)
    :param command_log: open text file receiving ``wall_time vx vy wz`` per received command
    :param context: the rclpy context (None: the default one)
    """

    def __init__(self, config: RobotConfig | None = None, command_log: TextIO | None = None, context: Any = None) -> None:
        config = load_config(None) if config is None else config
        super().__init__(f"{config.node_name}_sim_robot", context=context)
        config = declare_config(self, config)
        self.config = config
        sim = config.sim_robot
        base_type = MecanumBase if config.drive.kinematics == "omnidirectional" else DifferentialBase
        self.base = base_type(sim.start[0], sim.start[1], sim.start[2], sim.max_accel, sim.max_angular_accel)
        self._lock = threading.Lock()
        self.command = (0.0, 0.0, 0.0)
        self.command_time = -math.inf
        self.commands_received = 0
        self._command_log = command_log
        self._rng = np.random.default_rng(sim.seed)
        topics = config.topics
        self.create_subscription(
            ros_io.command_message_type(config), topics.cmd_vel.name, self._on_command, ros_io.qos(topics.cmd_vel)
        )
        self._odom_pub = self.create_publisher(Odometry, topics.odom.name, ros_io.qos(topics.odom))
        self._pose_pub = self.create_publisher(PoseWithCovarianceStamped, topics.pose.name, ros_io.qos(topics.pose))
        self._tracks = topics.detections.type == "PointCloud2"  # a tracker's output: ids and velocities as well
        self._det_pub = self.create_publisher(
            ros_io.detections_message_type(config), topics.detections.name, ros_io.qos(topics.detections)
        )
        self._Odometry, self._Pose, self._PoseArray = Odometry, PoseWithCovarianceStamped, PoseArray
        self.muted: set[str] = set()
        #: input -> [until (monotonic s), messages still to corrupt, kind]: see :meth:`_corrupted`
        self._corrupt: dict[str, list[Any]] = {}
        #: input -> seconds added to its header stamps (negative: the messages look delayed)
        self._stamp_offset: dict[str, float] = {}
        self.create_subscription(String, sim.control_topic, self._on_control, 10)
        self._ros_io = ros_io

        # the "physical" crowd: the simulator's pedestrians, crossing the shuttle circle forever
        start, goal = config.episode.shuttle_points
        self.frame = ShuttleFrame((start[0], start[1]), (goal[0], goal[1]))
        self.crowd = VirtualCrowd(
            sim.n_humans, sim.human_policy, sim.cooperative, False, CrowdNavTask.from_kwargs(config.sim_env)
        )
        self.crowd.reset(self.frame, seed=sim.seed)
        self._crowd_time = time.monotonic()

        self._last_physics = time.monotonic()
        self.create_timer(1.0 / sim.physics_hz, self._physics)
        self.create_timer(1.0 / sim.odom_hz, self._publish_odom)
        self.create_timer(1.0 / sim.pose_hz, self._publish_pose)
        self.create_timer(1.0 / sim.detections_hz, self._publish_detections)
        if sim.n_humans:
            self.create_timer(self.crowd.time_step, self._crowd_step)

    # ------------------------------------------------------------------ robot
    def _on_command(self, msg: Any) -> None:
        vx, vy, wz = self._ros_io.read_twist(msg)
        if not all(math.isfinite(v) for v in (vx, vy, wz)):
            vx = vy = wz = 0.0  # a base driver would reject it; never integrate NaN
        with self._lock:
            self.command = (vx, vy, wz)
            self.command_time = time.monotonic()
            self.commands_received += 1
        if self._command_log is not None:
            self._command_log.write(f"{time.time():.6f} {vx:.6f} {vy:.6f} {wz:.6f}\n")
            self._command_log.flush()

    def _on_control(self, msg: Any) -> None:
        try:
            command = json.loads(msg.data)
        except ValueError:
            self.get_logger().warning(f"ignored control message (not JSON): {msg.data!r}")
            return
        with self._lock:
            self.muted |= set(command.get("mute", []))
            self.muted -= set(command.get("unmute", []))
            self._stamp_offset.update({str(k): float(v) for k, v in command.get("stamp_offset", {}).items()})
            corrupt = command.get("corrupt")
            if corrupt is not None:
                name, kind = corrupt["input"], corrupt.get("value", "nan")
                if name not in ("pose", "odom", "detections") or kind not in ("nan", "inf", "far"):
                    self.get_logger().warning(f"ignored corrupt command {corrupt!r}")
                else:
                    self._corrupt[name] = [time.monotonic() + float(corrupt.get("seconds", 0.0)), 1, kind]
            if "set_pose" in command:
                x, y, yaw = (float(v) for v in command["set_pose"])
                self.base.x, self.base.y, self.base.yaw = x, y, yaw
                self.base.vx = self.base.vy = self.base.wz = 0.0

    def _physics(self) -> None:
        now = time.monotonic()
        dt = min(now - self._last_physics, 0.2)
        self._last_physics = now
        with self._lock:
            command = self.command
            timeout = self.config.sim_robot.cmd_timeout
            if timeout > 0 and now - self.command_time > timeout:
                command = (0.0, 0.0, 0.0)
            self.base.step(command, dt)

    def _corrupted(self, name: str) -> str | None:
        """The kind of bad value (``"nan"``, ``"inf"``, ``"far"``) to publish on ``name`` now, or None.

        A ``{"corrupt": {"input": name, "seconds": s, "value": kind}}`` control message corrupts every message of
        that input for ``s`` seconds, and at least one (``s = 0``: exactly one).
        """
        with self._lock:
            entry = self._corrupt.get(name)
            if entry is None:
                return None
            until, at_least, kind = entry
            if at_least <= 0 and time.monotonic() >= until:
                del self._corrupt[name]
                return None
            entry[1] = at_least - 1
            return str(kind)

    def _stamp(self, name: str) -> Any:
        """The header stamp of a message of ``name``: now, plus the offset a ``stamp_offset`` control set."""
        from rclpy.duration import Duration

        offset = self._stamp_offset.get(name, 0.0)
        return (self.get_clock().now() + Duration(nanoseconds=int(offset * 1e9))).to_msg()

    @staticmethod
    def _bad_value(kind: str, good: float) -> float:
        return {"nan": math.nan, "inf": math.inf}.get(kind, good + 1e4)

    def _publish_odom(self) -> None:
        if "odom" in self.muted:
            return
        bad = self._corrupted("odom")
        msg = self._Odometry()
        msg.header.stamp = self._stamp("odom")
        msg.header.frame_id = self.config.frames.odom
        msg.child_frame_id = self.config.frames.base
        with self._lock:
            b = self.base
            self._ros_io.fill_pose(msg.pose.pose, b.x, b.y, b.yaw)
            msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z = b.vx, b.vy, b.wz
        if bad is not None:
            msg.twist.twist.linear.x = self._bad_value(bad, b.vx)
        self._odom_pub.publish(msg)

    def _publish_pose(self) -> None:
        if "pose" in self.muted:
            return
        bad = self._corrupted("pose")
        msg = self._Pose()
        msg.header.stamp = self._stamp("pose")
        msg.header.frame_id = self.config.frames.map
        with self._lock:
            self._ros_io.fill_pose(msg.pose.pose, self.base.x, self.base.y, self.base.yaw)
        if bad is not None:
            msg.pose.pose.position.x = self._bad_value(bad, msg.pose.pose.position.x)
        covariance = [0.0] * 36
        covariance[0] = covariance[7] = 0.01**2
        covariance[35] = 0.01**2
        msg.pose.covariance = covariance
        self._pose_pub.publish(msg)

    # ------------------------------------------------------------------ crowd
    def _crowd_step(self) -> None:
        with self._lock:
            position = np.array([self.base.x, self.base.y])
            velocity = self.base.map_velocity
        crowd = self.crowd
        # turn around at the goal: the new goal is the point opposite on the circle
        if crowd.n_humans:
            to_goal = np.hypot(*(crowd.goals - crowd.positions).T)
            center = self.frame.center
            for i in np.flatnonzero(to_goal < 0.5):
                crowd.goals[i] = 2.0 * center - crowd.goals[i]
        crowd.choose_velocities(position, velocity)
        crowd.advance()
        self._crowd_time = time.monotonic()

    def human_positions(self) -> np.ndarray:
        """The pedestrians' map positions now (linear interpolation within the crowd's time step)."""
        if self.crowd.n_humans == 0:
            return np.zeros((0, 2))
        elapsed = min(time.monotonic() - self._crowd_time, self.crowd.time_step)
        return self.crowd.previous_positions + self.crowd.velocities * elapsed

    def _publish_detections(self) -> None:
        if "detections" in self.muted:
            return
        cfg = self.config
        if self._tracks:
            self._publish_tracks()
            return
        msg = self._PoseArray()
        msg.header.stamp = self._stamp("detections")
        msg.header.frame_id = cfg.frames.laser
        people = self.human_positions()
        if len(people):
            with self._lock:
                x, y, yaw = self.base.x, self.base.y, self.base.yaw
            ox, oy, oyaw = cfg.frames.laser_offset
            in_base = (people - np.array([x, y])) @ rotation(yaw)
            in_laser = (in_base - np.array([ox, oy])) @ rotation(oyaw)
            if cfg.sim_robot.detection_noise > 0:
                in_laser = in_laser + self._rng.normal(0.0, cfg.sim_robot.detection_noise, in_laser.shape)
            for px, py in in_laser.tolist():
                if math.hypot(px, py) <= cfg.sim_robot.detection_range:
                    pose = self._geometry_pose()
                    self._ros_io.fill_pose(pose, px, py, 0.0)
                    msg.poses.append(pose)
        bad = self._corrupted("detections")
        if bad is not None:  # one bad row beside the good ones (a detector glitch)
            pose = self._geometry_pose()
            self._ros_io.fill_pose(pose, self._bad_value(bad, 1.0), 1.0, 0.0)
            msg.poses.append(pose)
        self._det_pub.publish(msg)

    def _publish_tracks(self) -> None:
        """The pedestrians as a tracker would give them: PointCloud2 in the laser frame, ids and true velocities."""
        cfg = self.config
        with self._lock:
            x, y, yaw = self.base.x, self.base.y, self.base.yaw
        ox, oy, oyaw = cfg.frames.laser_offset
        laser_yaw = yaw + oyaw
        people = self.human_positions().reshape(-1, 2)
        in_laser = ((people - np.array([x, y])) @ rotation(yaw) - np.array([ox, oy])) @ rotation(oyaw)
        velocities = self.crowd.velocities.reshape(-1, 2) @ rotation(laser_yaw)
        seen = np.hypot(in_laser[:, 0], in_laser[:, 1]) <= cfg.sim_robot.detection_range
        ids = [TRACK_ID_BASE + i for i in np.flatnonzero(seen).tolist()]
        stamp = self._stamp("detections")
        msg = self._ros_io.make_track_cloud(stamp, cfg.frames.laser, in_laser[seen], velocities[seen], ids)
        self._det_pub.publish(msg)

    @staticmethod
    def _geometry_pose() -> Any:
        return Pose()

    def close(self, reason: str = "closed") -> None:
        """Nothing to stop (a robot that loses its driver just stays where it is); ``reason`` is for the log."""
        self.get_logger().info(f"closing: {reason}")

    def state(self) -> dict[str, Any]:
        """Robot state and the last command (for tests and logs)."""
        with self._lock:
            b = self.base
            return {"x": b.x, "y": b.y, "yaw": b.yaw, "vx": b.vx, "vy": b.vy, "wz": b.wz, "command": list(self.command)}


def main(args: Sequence[str] | None = None) -> int:
    """Run the simulated robot until SIGINT/SIGTERM: ``python -m sb3_irrl.robot.sim_robot_node [--config FILE]
    [--command-log FILE] [--ros-args ...]``.

    :param args: the command line without the program name (None: ``sys.argv[1:]``)
    """
    log_option = {"default": None, "help": "append every received command as 'wall_time vx vy wz'"}
    options, config, ros_args = node_options(
        "sb3_irrl simulated robot (Mecanum or differential base, emcl-style pose, DR-SPAAM-style detections)",
        args,
        [("--command-log", log_option)],
    )
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        with contextlib.ExitStack() as stack:
            log = stack.enter_context(open(options.command_log, "a", encoding="utf-8")) if options.command_log else None
            node = SimRobotNode(config, command_log=log)
            try:
                spin_until_signal(node, node, "sim robot ready")
            finally:
                node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
