"""The ROS 2 side of :class:`~sb3_irrl.robot.ros_env.RosCrowdNavEnv`: its node and executor thread.

:class:`RosBridge` owns an rclpy context, the environment's node, a single-threaded executor spinning in a daemon
thread, the input subscriptions (pose, odometry, detections, goal, the gate's status), the velocity requests to the
safety gate (a publisher, or the in-process gate node), the gate's process and the RViz2 markers. Everything the
callbacks write is behind :attr:`RosBridge.inputs` ``.lock``; :meth:`RosBridge.snapshot` copies it.

Needs rclpy (``pip install "sb3_irrl[robot]"``).
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_irrl.robot.config import RobotConfig
from sb3_irrl.robot.hybrid import DetectionTracker
from sb3_irrl.robot.inputs import LaserToMap, read_input, received_at
from sb3_irrl.robot.ros_params import declare_config
from sb3_irrl.robot.validation import InputLimits

__all__ = ["Inputs", "RosBridge"]


class Inputs:
    """Latest input messages with their receipt times (filled by the executor thread)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.pose: tuple[float, float, float] | None = None
        self.pose_time = -math.inf
        self.twist: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.odom_time = -math.inf
        self.detections_time = -math.inf
        self.goal: tuple[float, float] | None = None
        self.goal_time = -math.inf
        self.safety: dict[str, Any] = {}
        self.safety_time = -math.inf
        #: messages refused (a wrong frame, implausible values: :mod:`sb3_irrl.robot.inputs`), per input
        self.rejected: dict[str, int] = {"pose": 0, "odom": 0, "detections": 0}
        #: why the latest one of each input was refused
        self.last_rejection: dict[str, str] = {}
        #: age of the latest accepted message of each input at receipt, by its header stamp, s
        self.stamp_age: dict[str, float] = {}


class RosBridge:
    """The environment's node, executor thread, subscriptions, requests to the gate and markers.

    :param config: the robot configuration; its settings become ROS parameters of the node
        (:mod:`sb3_irrl.robot.ros_params`), and :attr:`config` is what they give
    :param ros_args: ROS arguments for this process's nodes and the gate's process (``["--ros-args", "-r",
        "__ns:=/robot1", "-p", "safety.max_speed:=0.5"]``: remapping, a namespace, parameters, ``--params-file``)
    """

    def __init__(self, config: RobotConfig, ros_args: Sequence[str] = ()) -> None:
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        self.config = config
        self.ros_args = list(ros_args)
        self.inputs = Inputs()
        self.closed = False
        self.callback_errors = 0
        self.last_request_time = -math.inf
        #: the longest gap between two requests beyond ``safety.command_timeout`` since :meth:`clear_stall`, s
        #: (the gate's watchdog stopped the robot then; every request is zero until the stall is cleared)
        self.stall: float | None = None
        self.safety_process: subprocess.Popen[bytes] | None = None
        self._safety_node: Any = None
        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(args=["irrl", *self.ros_args], context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        try:
            self._setup_node()
        except BaseException:
            self.close()
            raise

    def _setup_node(self) -> None:
        from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String
        from visualization_msgs.msg import MarkerArray

        from sb3_irrl.robot import ros_io

        self._ros_io = ros_io
        self.node = self._rclpy.create_node(f"{self.config.node_name}_env", context=self.context)
        node = self.node
        self.config = cfg = declare_config(node, self.config)
        t = cfg.topics
        h = cfg.hybrid
        self.limits = InputLimits.from_config(cfg)
        #: the detected people, in the map frame (fed by the detections callback)
        self.tracker = DetectionTracker(h.track_gate, h.track_timeout, h.velocity_smoothing)
        self.laser_to_map = LaserToMap(cfg, node)
        node.create_subscription(PoseWithCovarianceStamped, t.pose.name, self._on_pose, ros_io.qos(t.pose))
        node.create_subscription(Odometry, t.odom.name, self._on_odom, ros_io.qos(t.odom))
        node.create_subscription(
            ros_io.detections_message_type(cfg), t.detections.name, self._on_detections, ros_io.qos(t.detections)
        )
        node.create_subscription(PoseStamped, t.goal.name, self._on_goal, ros_io.qos(t.goal))
        node.create_subscription(String, t.safety_status.name, self._on_safety, ros_io.qos(t.safety_status))
        self._marker_pub = node.create_publisher(MarkerArray, t.markers.name, ros_io.qos(t.markers))
        self._TwistStamped = TwistStamped
        self._executor: Any = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(node)
        if cfg.safety.spawn_process or cfg.safety.external:
            self._request_pub = node.create_publisher(TwistStamped, t.cmd_request.name, ros_io.qos(t.cmd_request))
        else:
            from sb3_irrl.robot.safety_node import SafetyNode

            self._safety_node = SafetyNode(cfg, context=self.context)
            self._executor.add_node(self._safety_node)
        self._spin_thread = threading.Thread(target=self._spin, name="irrl-ros-executor", daemon=True)
        self._spin_thread.start()

    def _spin(self) -> None:
        while not self.closed and self.context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception as error:
                if self.closed or not self.context.ok():  # shutdown races: the context went away
                    break
                # a failing callback must not leave the environment blind: report it and go on
                self.callback_errors += 1
                self.node.get_logger().error(f"callback failed: {error!r}")

    def start_safety_process(self, ready_timeout: float) -> None:
        """Start the safety gate in its own process and wait (``ready_timeout`` s, 0 = not) for its first status."""
        from sb3_irrl.robot.launch import module_command

        args = ["--config-json", json.dumps(self.config.to_dict()), "--parent-death", *self.ros_args]
        cmd = module_command("sb3_irrl.robot.safety", args)
        self.safety_process = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)
        if ready_timeout <= 0:
            return
        deadline = time.monotonic() + ready_timeout
        while time.monotonic() < deadline:
            if self.safety_process.poll() is not None:
                raise RuntimeError(f"the safety gate process exited with code {self.safety_process.returncode}")
            with self.inputs.lock:
                if self.inputs.safety_time > -math.inf:
                    return
            time.sleep(0.05)
        raise RuntimeError(
            f"the safety gate sent no status on {self.config.topics.safety_status.name} within {ready_timeout} s"
        )

    # ------------------------------------------------------------------ callbacks (executor thread)
    def _reject(self, name: str, reason: str) -> None:
        """Count and log a refused message; its input keeps its last good value and time (so goes stale)."""
        with self.inputs.lock:
            self.inputs.rejected[name] = self.inputs.rejected.get(name, 0) + 1
            self.inputs.last_rejection[name] = reason
            count = self.inputs.rejected[name]
        self.node.get_logger().warning(f"rejected {name} message #{count}: {reason}", throttle_duration_sec=1.0)

    def _accept(self, name: str, msg: Any) -> tuple[Any, float] | None:
        """The value of an acceptable message and when it counts as received; None (counted, logged) otherwise."""
        now = time.monotonic()
        value, reason = read_input(name, msg, self.config, self.limits)
        if reason is not None:
            self._reject(name, reason)
            return None
        received, age = received_at(self.node, msg, now, self.config.safety.use_header_stamps)
        if age is not None:
            with self.inputs.lock:
                self.inputs.stamp_age[name] = age
        return value, received

    def _on_pose(self, msg: Any) -> None:
        accepted = self._accept("pose", msg)
        if accepted is not None:
            with self.inputs.lock:
                self.inputs.pose, self.inputs.pose_time = accepted

    def _on_odom(self, msg: Any) -> None:
        accepted = self._accept("odom", msg)
        if accepted is not None:
            with self.inputs.lock:
                self.inputs.twist, self.inputs.odom_time = accepted

    def _on_detections(self, msg: Any) -> None:
        accepted = self._accept("detections", msg)
        if accepted is None:
            return
        people, received = accepted
        cfg = self.config
        with self.inputs.lock:
            self.inputs.detections_time = received
            people = self.laser_to_map(people, msg, self.inputs.pose)
            if people is None:  # no pose yet to place them
                return
            points = people.points
            roi = cfg.hybrid.roi
            inside = np.ones(len(points), dtype=bool)
            if roi is not None and len(points):
                inside = (
                    (points[:, 0] >= roi[0]) & (points[:, 0] <= roi[1]) & (points[:, 1] >= roi[2]) & (points[:, 1] <= roi[3])
                )
            if people.ids is None:
                self.tracker.update(points[inside], received)
            else:  # the tracker's own ids (and velocities, where it gives them)
                velocities = None if people.velocities is None else people.velocities[inside]
                ids = [i for i, keep in zip(people.ids, inside) if keep]
                self.tracker.update_tracks(ids, points[inside], velocities, received)

    def _on_goal(self, msg: Any) -> None:
        accepted = self._accept("goal", msg)
        if accepted is not None:
            with self.inputs.lock:
                self.inputs.goal, self.inputs.goal_time = accepted

    def _on_safety(self, msg: Any) -> None:
        try:
            status = json.loads(msg.data)
        except ValueError:
            return
        with self.inputs.lock:
            self.inputs.safety = status
            self.inputs.safety_time = time.monotonic()

    # ------------------------------------------------------------------ commands
    def send(self, vx: float, vy: float, wz: float = 0.0) -> None:
        """A velocity request to the gate (body frame); zero after a stall, until :meth:`clear_stall`."""
        if self.closed:
            return
        now = time.monotonic()
        self.check_stall(now)
        self.last_request_time = now
        if self.stall is not None and all(math.isfinite(v) for v in (vx, vy, wz)):
            vx = vy = wz = 0.0  # the watchdog stopped the robot: it stays stopped until the next reset
        if self._safety_node is not None:
            self._safety_node.request(vx, vy, wz)
            return
        msg = self._TwistStamped()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = self.config.frames.base
        msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = float(vx), float(vy), float(wz)
        self._request_pub.publish(msg)

    def snapshot(self, now: float) -> dict[str, Any]:
        """A copy of the latest inputs, their ages at ``now`` and the tracks."""
        inp = self.inputs
        with inp.lock:
            ids, positions, velocities = self.tracker.current(now)
            return {
                "pose": inp.pose,
                "twist": inp.twist,
                "ages": {"pose": now - inp.pose_time, "odom": now - inp.odom_time, "detections": now - inp.detections_time},
                "goal": inp.goal,
                "safety": dict(inp.safety),
                "safety_age": now - inp.safety_time,
                "track_ids": list(ids),
                "track_positions": positions.copy(),
                "track_velocities": velocities.copy(),
                "rejected": dict(inp.rejected),
                "last_rejection": dict(inp.last_rejection),
                "stamp_age": dict(inp.stamp_age),
            }

    def check_stall(self, now: float) -> float | None:
        """Note a stall when the last request is older than ``safety.command_timeout`` at ``now`` (the gate's
        watchdog has stopped the robot); returns :attr:`stall`."""
        gap = now - self.last_request_time
        if math.isfinite(gap) and gap > self.config.safety.command_timeout:
            self.stall = max(gap, self.stall or 0.0)
        return self.stall

    def clear_stall(self) -> None:
        """Allow motion again after a stall (a reset: the episode it interrupted is over); the gap before the next
        request does not count."""
        self.stall = None
        self.last_request_time = -math.inf

    def reset_tracks(self) -> None:
        """Forget every tracked person (a new episode starts with no history)."""
        with self.inputs.lock:
            self.tracker.reset()

    def check_safety_process(self) -> None:
        """Raise if the gate's process has exited."""
        if self.safety_process is not None and self.safety_process.poll() is not None:
            raise RuntimeError(f"the safety gate process exited (code {self.safety_process.returncode})")

    def publish_markers(
        self,
        robot: tuple[float, float, float] | None,
        robot_radius: float,
        virtual: np.ndarray,
        virtual_radii: list[float],
        detected: np.ndarray,
        goal: tuple[float, float],
    ) -> None:
        """The RViz2 markers of the scene (see :func:`sb3_irrl.robot.ros_io.make_markers`)."""
        cfg = self.config
        markers = self._ros_io.make_markers(
            self.node,
            cfg.frames.map,
            robot,
            robot_radius,
            virtual,
            virtual_radii,
            detected,
            cfg.hybrid.detection_radius,
            cfg.hybrid.marker_lifetime,
            goal=goal,
        )
        self._marker_pub.publish(markers)

    def close(self) -> None:
        """Stop the gate (its process or node), the executor thread and the node; shut the context down."""
        if self._safety_node is not None:
            self._safety_node.close()
        self.closed = True
        if self.safety_process is not None and self.safety_process.poll() is None:
            self.safety_process.send_signal(signal.SIGTERM)
            try:
                self.safety_process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self.safety_process.kill()
                self.safety_process.wait()
        thread = getattr(self, "_spin_thread", None)
        if thread is not None:
            thread.join(timeout=2.0)
        try:
            if getattr(self, "_executor", None) is not None:
                self._executor.shutdown(timeout_sec=1.0)
                self._executor = None  # destroyed now, while the context is still up
            if self._safety_node is not None:
                self._safety_node.destroy_node()
            if hasattr(self, "node"):
                self.node.destroy_node()
        finally:
            self._rclpy.try_shutdown(context=self.context)
