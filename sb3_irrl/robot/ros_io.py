"""rclpy glue shared by the environment, the safety gate and the simulated robot (imports rclpy).

QoS profiles from :class:`~sb3_irrl.robot.config.TopicConfig`, the ``/cmd_vel`` publisher in either message
variant, message <-> numpy conversions and the RViz2 markers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from sb3_irrl.robot.config import RobotConfig, TopicConfig
from sb3_irrl.robot.geometry import quaternion_from_yaw, yaw_from_quaternion

__all__ = [
    "command_publisher",
    "detections_message_type",
    "make_markers",
    "make_track_cloud",
    "pose2d_from_msg",
    "poses_from_pose_array",
    "qos",
    "read_twist",
    "stamp_age",
]


def qos(topic: TopicConfig) -> QoSProfile:
    """The QoS profile of ``topic`` (keep last ``depth``, its reliability and durability)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=topic.depth,
        reliability=ReliabilityPolicy.RELIABLE if topic.reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if topic.durability == "transient_local" else DurabilityPolicy.VOLATILE,
    )


def command_publisher(node: Any, config: RobotConfig) -> tuple[Any, Callable[[float, float, float], Any]]:
    """A ``/cmd_vel`` publisher of the configured variant and a function ``(vx, vy, wz) -> message``."""
    from geometry_msgs.msg import Twist, TwistStamped

    topic = config.topics.cmd_vel
    if topic.type == "TwistStamped":
        frame = config.frames.base

        def make_stamped(vx: float, vy: float, wz: float) -> Any:
            msg = TwistStamped()
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.header.frame_id = frame
            msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = float(vx), float(vy), float(wz)
            return msg

        return node.create_publisher(TwistStamped, topic.name, qos(topic)), make_stamped

    def make_twist(vx: float, vy: float, wz: float) -> Any:
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = float(vx), float(vy), float(wz)
        return msg

    return node.create_publisher(Twist, topic.name, qos(topic)), make_twist


def command_message_type(config: RobotConfig) -> Any:
    """The ``/cmd_vel`` message class of the configured variant."""
    from geometry_msgs.msg import Twist, TwistStamped

    return TwistStamped if config.topics.cmd_vel.type == "TwistStamped" else Twist


def detections_message_type(config: RobotConfig) -> Any:
    """The detections' message class: geometry_msgs/PoseArray (positions) or sensor_msgs/PointCloud2 (tracks)."""
    if config.topics.detections.type == "PointCloud2":
        from sensor_msgs.msg import PointCloud2

        return PointCloud2
    from geometry_msgs.msg import PoseArray

    return PoseArray


def make_track_cloud(
    stamp: Any, frame: str, points: np.ndarray, velocities: np.ndarray | None = None, ids: Sequence[int] | None = None
) -> Any:
    """A sensor_msgs/PointCloud2 of tracked people: float32 fields x, y [, vx, vy] and uint32 id (where given)."""
    from sensor_msgs.msg import PointCloud2, PointField

    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    names = ["x", "y"] + (["vx", "vy"] if velocities is not None else [])
    dtype = np.dtype([(name, "<f4") for name in names] + ([("id", "<u4")] if ids is not None else []))
    rows = np.zeros(len(points), dtype=dtype)
    rows["x"], rows["y"] = points[:, 0], points[:, 1]
    if velocities is not None:
        v = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
        rows["vx"], rows["vy"] = v[:, 0], v[:, 1]
    if ids is not None:
        rows["id"] = np.asarray(ids, dtype=np.uint32)
    msg = PointCloud2()
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.height, msg.width = 1, len(points)
    kinds = {"<f4": PointField.FLOAT32, "<u4": PointField.UINT32}
    layout: Mapping[str, Any] = dtype.fields or {}
    msg.fields = [
        PointField(name=name, offset=int(layout[name][1]), datatype=kinds[layout[name][0].str], count=1) for name in layout
    ]
    msg.is_bigendian = False
    msg.point_step = dtype.itemsize
    msg.row_step = dtype.itemsize * len(points)
    msg.data = rows.tobytes()
    msg.is_dense = True
    return msg


def read_twist(msg: Any) -> tuple[float, float, float]:
    """``(vx, vy, wz)`` of a Twist or TwistStamped."""
    twist = msg.twist if hasattr(msg, "twist") else msg
    return float(twist.linear.x), float(twist.linear.y), float(twist.angular.z)


def stamp_age(node: Any, stamp: Any) -> float | None:
    """Seconds from a header stamp to the node's clock now (negative for a stamp in the future), or None when
    the stamp is unset (zero)."""
    stamp_ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    if stamp_ns == 0:
        return None
    return (node.get_clock().now().nanoseconds - stamp_ns) * 1e-9


def pose2d_from_msg(pose: Any) -> tuple[float, float, float]:
    """``(x, y, yaw)`` of a geometry_msgs/Pose."""
    q = pose.orientation
    return float(pose.position.x), float(pose.position.y), yaw_from_quaternion(q.x, q.y, q.z, q.w)


def fill_pose(pose: Any, x: float, y: float, yaw: float) -> None:
    """Set a geometry_msgs/Pose to ``(x, y, yaw)``."""
    pose.position.x, pose.position.y, pose.position.z = float(x), float(y), 0.0
    qx, qy, qz, qw = quaternion_from_yaw(yaw)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = qx, qy, qz, qw


def poses_from_pose_array(msg: Any) -> np.ndarray:
    """(N, 2) ``x, y`` of a PoseArray's poses, every row as received (NaN rows too: the caller checks them)."""
    return np.array([[p.position.x, p.position.y] for p in msg.poses], dtype=np.float64).reshape(-1, 2)


def make_markers(
    node: Any,
    frame: str,
    robot: tuple[float, float, float] | None,
    robot_radius: float,
    virtual: np.ndarray,
    virtual_radii: Sequence[float],
    detected: np.ndarray,
    detected_radius: float,
    lifetime: float,
    goal: tuple[float, float] | None = None,
) -> Any:
    """RViz2 MarkerArray: robot blue cylinder, virtual pedestrians green, detected people yellow, goal red.

    Namespaces ``robot``, ``virtual``, ``detected``, ``goal``; ids are indices; a DELETEALL first clears markers of
    pedestrians that left.
    """
    from builtin_interfaces.msg import Duration
    from visualization_msgs.msg import Marker, MarkerArray

    stamp = node.get_clock().now().to_msg()
    seconds = int(lifetime)
    life = Duration(sec=seconds, nanosec=int((lifetime - seconds) * 1e9))
    out = MarkerArray()
    clear = Marker()
    clear.action = Marker.DELETEALL
    out.markers.append(clear)

    def cylinder(ns: str, index: int, x: float, y: float, radius: float, rgb: tuple[float, float, float]) -> Any:
        m = Marker()
        m.header.frame_id = frame
        m.header.stamp = stamp
        m.ns, m.id, m.type, m.action = ns, index, Marker.CYLINDER, Marker.ADD
        fill_pose(m.pose, x, y, 0.0)
        m.pose.position.z = 0.5
        m.scale.x = m.scale.y = 2.0 * float(radius)
        m.scale.z = 1.0
        m.color.r, m.color.g, m.color.b, m.color.a = rgb[0], rgb[1], rgb[2], 0.8
        m.lifetime = life
        return m

    if robot is not None:
        out.markers.append(cylinder("robot", 0, robot[0], robot[1], robot_radius, (0.1, 0.3, 1.0)))
    for i, ((x, y), r) in enumerate(zip(np.asarray(virtual).reshape(-1, 2).tolist(), virtual_radii)):
        out.markers.append(cylinder("virtual", i, x, y, float(r), (0.1, 0.9, 0.2)))
    for i, (x, y) in enumerate(np.asarray(detected).reshape(-1, 2).tolist()):
        out.markers.append(cylinder("detected", i, x, y, detected_radius, (1.0, 0.85, 0.1)))
    if goal is not None:
        g = cylinder("goal", 0, goal[0], goal[1], 0.15, (1.0, 0.1, 0.1))
        g.scale.z = 0.05
        g.pose.position.z = 0.025
        out.markers.append(g)
    return out


def yaw_error(target: float, current: float) -> float:
    """``target - current`` wrapped to ``[-pi, pi)``."""
    return (target - current + math.pi) % (2.0 * math.pi) - math.pi
