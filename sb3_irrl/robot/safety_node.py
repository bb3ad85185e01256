"""The safety gate as an rclpy node (:class:`SafetyNode`) and its process (:func:`main`).

The gate's decisions are :class:`~sb3_irrl.robot.safety.SafetyGate` (no ROS); this node feeds it the inputs
(read and checked by :mod:`sb3_irrl.robot.inputs`) and the learner's requests and publishes what it decides.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseWithCovarianceStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from sb3_irrl.robot import ros_io
from sb3_irrl.robot.config import RobotConfig, load_config
from sb3_irrl.robot.inputs import read_input, received_at
from sb3_irrl.robot.node_process import node_options, spin_until_signal
from sb3_irrl.robot.ros_params import declare_config
from sb3_irrl.robot.safety import GateOutput, SafetyGate
from sb3_irrl.robot.validation import InputLimits

__all__ = ["SafetyNode", "main"]


class SafetyNode(Node):
    """The gate as a ROS 2 node ``<node_name>_safety``: subscribes the inputs and the requests, publishes
    ``/cmd_vel`` and a status (see :mod:`sb3_irrl.robot.safety`).

    :param config: the robot configuration (None: the defaults); its settings are declared as parameters of the
        node and overridden by ``--ros-args -p ...`` / ``--params-file`` (:mod:`sb3_irrl.robot.ros_params`)
    :param clock: monotonic clock (tests may pass their own)
    :param context: the rclpy context (None: the default one)
    """

    def __init__(
        self, config: RobotConfig | None = None, clock: Callable[[], float] = time.monotonic, context: Any = None
    ) -> None:
        config = load_config(None) if config is None else config
        super().__init__(f"{config.node_name}_safety", context=context)
        config = declare_config(self, config)
        self.config = config
        self.clock = clock
        self._ros_io = ros_io
        self.gate = SafetyGate(config.safety)
        node = self
        topics = config.topics
        self._cmd_pub, self._make_cmd = ros_io.command_publisher(node, config)
        self._recording_node = f"{config.node_name}_env"  # the learner's node: records /cmd_vel, drives nothing
        self._status_pub = node.create_publisher(String, topics.safety_status.name, ros_io.qos(topics.safety_status))
        self._String = String
        self.limits = InputLimits.from_config(config)
        #: messages rejected by the plausibility checks, per input (they do not count as received)
        self.rejected: dict[str, int] = {"pose": 0, "odom": 0, "detections": 0}
        node.create_subscription(PoseWithCovarianceStamped, topics.pose.name, self._on_pose, ros_io.qos(topics.pose))
        node.create_subscription(Odometry, topics.odom.name, self._on_odom, ros_io.qos(topics.odom))
        node.create_subscription(
            ros_io.detections_message_type(config), topics.detections.name, self._on_detections, ros_io.qos(topics.detections)
        )
        node.create_subscription(TwistStamped, topics.cmd_request.name, self._on_request, ros_io.qos(topics.cmd_request))
        self._timer = node.create_timer(1.0 / config.safety.rate_hz, self._tick)
        self._publish_lock = threading.Lock()
        self._last_reason = ""
        self._last_status_time = -math.inf
        self.published = 0
        self.last_output = GateOutput(0.0, 0.0, 0.0, False, "not started")
        self._closed = False

    def _reject(self, name: str, reason: str) -> None:
        self.rejected[name] += 1
        self.get_logger().warning(f"rejected {name} message #{self.rejected[name]}: {reason}", throttle_duration_sec=1.0)

    def _accept(self, name: str, msg: Any) -> Any:
        """The value of an acceptable message, recorded as received (by its stamp where older); None otherwise."""
        now = self.clock()
        value, reason = read_input(name, msg, self.config, self.limits)
        if reason is not None:
            self._reject(name, reason)
            return None
        received, _ = received_at(self, msg, now, self.config.safety.use_header_stamps)
        self.gate.input_received(name, received)
        return value

    def _on_pose(self, msg: Any) -> None:
        self._accept("pose", msg)

    def _on_odom(self, msg: Any) -> None:
        self._accept("odom", msg)

    def _on_detections(self, msg: Any) -> None:
        people = self._accept("detections", msg)
        if people is not None and self.config.safety.proximity_stop > 0:
            points = people.points
            # distance from the laser (a map-frame detection has no laser to measure from: it is not used)
            in_laser = msg.header.frame_id != self.config.frames.map
            self.gate.nearest_person(
                float(np.hypot(points[:, 0], points[:, 1]).min()) if in_laser and len(points) else math.inf
            )

    def _on_request(self, msg: Any) -> None:
        self.request(msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z)

    def request(self, vx: float, vy: float, wz: float) -> None:
        """A velocity request (body frame), from a subscription or directly from the learner's thread."""
        self.gate.request(vx, vy, wz, self.clock())
        self._publish()

    def _tick(self) -> None:
        self._publish()

    def has_subscriber(self) -> bool:
        """Whether ``/cmd_vel`` has a subscriber other than the learner's node (the base driver, presumably).

        The learner's node ``<node_name>_env`` subscribes ``/cmd_vel`` to record it into the bags; counting it
        would hide a dead base driver for as long as the recording runs.
        """
        if self._cmd_pub.get_subscription_count() == 0:
            return False
        infos = self.get_subscriptions_info_by_topic(self._cmd_pub.topic_name)
        return any(info.node_name != self._recording_node for info in infos)

    def _publish(self) -> None:
        with self._publish_lock:
            if self._closed:
                return
            now = self.clock()
            out = self.gate.output(now, self.has_subscriber())
            self._cmd_pub.publish(self._make_cmd(out.vx, out.vy, out.wz))
            self.published += 1
            self.last_output = out
            if out.reason != self._last_reason or now - self._last_status_time > 0.5:
                status = {
                    "moving": out.moving,
                    "reason": out.reason,
                    "command": [out.vx, out.vy, out.wz],
                    "invalid_requests": self.gate.invalid_requests,
                    "rejected_inputs": dict(self.rejected),
                }
                self._status_pub.publish(self._String(data=json.dumps(status)))
                self._last_reason = out.reason
                self._last_status_time = now

    def stop(self, reason: str = "stopped", repeats: int | None = None) -> None:
        """Latch zero and publish it ``repeats`` times (default ``safety.stop_repeats``), 10 ms apart."""
        self.gate.stop(reason)
        repeats = self.config.safety.stop_repeats if repeats is None else repeats
        with self._publish_lock:
            if self._closed:
                return
            for i in range(max(repeats, 1)):
                self._cmd_pub.publish(self._make_cmd(0.0, 0.0, 0.0))
                if i + 1 < repeats:
                    time.sleep(0.01)
            self.last_output = GateOutput(0.0, 0.0, 0.0, False, reason)

    def close(self, reason: str = "closed") -> None:
        """Stop (zero published, ``reason`` latched) and stop the loop; ``destroy_node`` releases the rest."""
        if self._closed:
            return
        self.stop(reason)
        with self._publish_lock:
            self._closed = True
        with contextlib.suppress(Exception):  # shutdown races
            self._timer.cancel()


def main(args: Sequence[str] | None = None) -> int:
    """Run the gate until SIGINT/SIGTERM: ``python -m sb3_irrl.robot.safety_node [--config FILE] [--ros-args ...]``.

    :param args: the command line without the program name (None: ``sys.argv[1:]``)
    """
    _, config, ros_args = node_options("sb3_irrl safety gate: learner requests -> /cmd_vel", args)
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = SafetyNode(config)
        try:
            spin_until_signal(node, node, "safety gate ready")
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
