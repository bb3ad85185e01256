"""Reading the robot's input messages: frame, plausibility and header stamp, shared by the environment and the gate.

:func:`read_input` turns a message of one input (``pose``, ``odom``, ``detections``, ``goal``) into its value, or
into the reason it is refused: a ``frame_id`` other than the configured one (:func:`~sb3_irrl.robot.validation.
check_frame`), or an implausible value (NaN/inf, outside the arena: :mod:`sb3_irrl.robot.validation`).
:func:`received_at` dates an accepted message: its receipt time, or earlier when its header stamp says it is
older (``safety.use_header_stamps``), so a message delayed in transit goes stale as it should.

:class:`LaserToMap` moves detections from the laser frame to the map frame: with tf2 when it is importable (it is
on every ROS 2 robot; the PyPI wheels lack it), else with the latest pose and the fixed ``frames.laser_offset``.

Messages are read by attribute only; rclpy is needed only where a node is passed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sb3_irrl.robot.geometry import laser_to_map, rotation, yaw_from_quaternion
from sb3_irrl.robot.settings import RobotConfig
from sb3_irrl.robot.validation import (
    InputLimits,
    check_detections,
    check_frame,
    check_pose,
    check_track_velocities,
    check_twist,
)

__all__ = ["INPUTS", "Detected", "LaserToMap", "read_input", "received_at", "tracks_from_cloud"]

#: the inputs that go stale (``goal`` is read the same way but never goes stale)
INPUTS = ("pose", "odom", "detections")


def _pose2d(pose: Any) -> tuple[float, float, float]:
    q = pose.orientation
    return float(pose.position.x), float(pose.position.y), yaw_from_quaternion(q.x, q.y, q.z, q.w)


def read_input(name: str, msg: Any, config: RobotConfig, limits: InputLimits) -> tuple[Any, str | None]:
    """``(value, None)`` for an acceptable message of input ``name``, ``(None, reason)`` otherwise.

    Values: ``pose`` ``(x, y, yaw)`` (PoseWithCovarianceStamped), ``odom`` ``(vx, vy, wz)`` in the body frame
    (Odometry), ``detections`` a :class:`Detected` in the message's frame (PoseArray: positions; PointCloud2:
    tracks, :func:`tracks_from_cloud`), ``goal`` ``(x, y)`` (PoseStamped).
    """
    frames = config.frames
    frame_id = str(msg.header.frame_id)
    if name == "pose":
        value: Any = _pose2d(msg.pose.pose)
        return _first(check_frame("pose", frame_id, frames) or check_pose(value, limits), value)
    if name == "odom":
        t = msg.twist.twist
        value = (float(t.linear.x), float(t.linear.y), float(t.angular.z))
        reason = check_frame("odom", frame_id, frames, child_frame_id=str(msg.child_frame_id))
        return _first(reason or check_twist(value, limits), value)
    if name == "detections":
        reason = check_frame("detections", frame_id, frames)
        if reason is not None:
            return None, reason
        if hasattr(msg, "poses"):  # PoseArray: positions only
            positions = [[p.position.x, p.position.y] for p in msg.poses]
            found: Detected | None = Detected(np.array(positions, dtype=np.float64).reshape(-1, 2))
        else:
            found, reason = tracks_from_cloud(msg)
        if found is None:
            return None, reason
        people = found
        reason = check_detections(people.points, limits, in_map=frame_id == frames.map)
        if reason is None and people.velocities is not None:
            reason = check_track_velocities(people.velocities, limits)
        return _first(reason, people)
    if name == "goal":
        value = (float(msg.pose.position.x), float(msg.pose.position.y))
        return _first(check_frame("goal", frame_id, frames) or check_pose((*value, 0.0), limits), value)
    raise ValueError(f"unknown input {name!r}; known: pose, odom, detections, goal")


@dataclass(frozen=True)
class Detected:
    """People in one detections message, in its frame.

    :param points: (N, 2) positions
    :param velocities: (N, 2) velocities (ground velocities along the frame's axes) where the tracker gives them
    :param ids: the tracker's ids where it gives them
    """

    points: np.ndarray
    velocities: np.ndarray | None = None
    ids: list[int] | None = None


#: sensor_msgs/PointField datatypes
_FIELD_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


def tracks_from_cloud(msg: Any) -> tuple[Detected | None, str | None]:
    """People of a sensor_msgs/PointCloud2 with fields ``x``, ``y`` and, where the tracker gives them, ``vx``,
    ``vy`` (both) and ``id`` (any integer or float type); ``(None, reason)`` for a cloud without them."""
    fields = {f.name: f for f in msg.fields}
    missing = [name for name in ("x", "y") if name not in fields]
    if missing or (("vx" in fields) != ("vy" in fields)):
        return None, f"PointCloud2 tracks need fields x, y [, vx, vy] [, id]; got {sorted(fields)}"
    n = int(msg.width) * int(msg.height)
    if n and int(msg.row_step) * int(msg.height) != n * int(msg.point_step):
        return None, "PointCloud2 tracks with padded rows are not supported"
    used = [name for name in ("x", "y", "vx", "vy", "id") if name in fields]
    if any(fields[name].datatype not in _FIELD_TYPES for name in used):
        return None, f"PointCloud2 tracks with an unknown field datatype: {[fields[k].datatype for k in used]}"
    order = ">" if msg.is_bigendian else "<"
    dtype = np.dtype(
        {
            "names": used,
            "formats": [order + _FIELD_TYPES[fields[name].datatype] for name in used],
            "offsets": [int(fields[name].offset) for name in used],
            "itemsize": int(msg.point_step),
        }
    )
    rows = np.frombuffer(bytes(msg.data), dtype=dtype, count=n)
    points = np.stack([rows["x"], rows["y"]], axis=1).astype(np.float64)
    velocities = np.stack([rows["vx"], rows["vy"]], axis=1).astype(np.float64) if "vx" in fields else None
    ids = None
    if "id" in fields:
        raw = rows["id"].astype(np.float64)
        if not np.isfinite(raw).all():
            return None, "non-finite track ids"
        ids = [int(v) for v in raw.tolist()]
    return Detected(points, velocities, ids), None


def _first(reason: str | None, value: Any) -> tuple[Any, str | None]:
    return (None, reason) if reason is not None else (value, None)


def received_at(node: Any, msg: Any, now: float, use_stamps: bool) -> tuple[float, float | None]:
    """When an accepted message counts as received, in the caller's monotonic clock, and its age at receipt.

    :param node: an rclpy node (its clock reads the stamps: ROS time, or simulated time with ``use_sim_time``)
    :param msg: the message (with ``header.stamp``)
    :param now: the receipt time (monotonic clock)
    :param use_stamps: date the message by its stamp when that is older than the receipt
    :return: ``(time, age)``; ``age`` is None when the stamp is unset (zero), negative for a stamp in the future
        (which never makes a message fresher than its receipt)
    """
    stamp = msg.header.stamp
    stamp_ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    if stamp_ns == 0:
        return now, None
    age = (node.get_clock().now().nanoseconds - stamp_ns) * 1e-9
    return (now - max(age, 0.0) if use_stamps else now), age


class LaserToMap:
    """Detections (laser frame) to the map frame: tf2 when importable and ``frames.use_tf``, else the fixed offset.

    :param config: the robot configuration
    :param node: the rclpy node that listens to ``/tf`` (None: the fixed offset only)
    """

    def __init__(self, config: RobotConfig, node: Any = None) -> None:
        self.config = config
        self.buffer: Any = None
        self._listener: Any = None
        if node is not None and config.frames.use_tf:
            try:
                import tf2_ros
            except ImportError:
                tf2_ros = None
            if tf2_ros is not None:  # pragma: no cover - tf2 has no PyPI wheel; present on a ROS 2 robot
                self.buffer = tf2_ros.Buffer()
                self._listener = tf2_ros.TransformListener(self.buffer, node)

    @property
    def uses_tf(self) -> bool:
        """Whether the transform comes from tf2."""
        return self.buffer is not None

    def transform(self, msg: Any, pose: tuple[float, float, float] | None) -> tuple[float, float, float] | None:
        """``(x, y, yaw)`` of the frame of ``msg`` in the map frame, or None when not known yet."""
        frames = self.config.frames
        if msg.header.frame_id == frames.map:
            return 0.0, 0.0, 0.0
        if self.buffer is not None:  # pragma: no cover - see __init__
            from rclpy.time import Time

            try:
                tf = self.buffer.lookup_transform(frames.map, msg.header.frame_id, Time.from_msg(msg.header.stamp))
            except Exception:  # not yet known, extrapolation: the static offset below is the fallback
                tf = None
            if tf is not None:
                t, q = tf.transform.translation, tf.transform.rotation
                return float(t.x), float(t.y), yaw_from_quaternion(q.x, q.y, q.z, q.w)
        if pose is None:
            return None
        ox, oy, oyaw = frames.laser_offset
        (x, y), yaw = laser_to_map(np.array([[ox, oy]]), pose, (0.0, 0.0, 0.0))[0], pose[2] + oyaw
        return float(x), float(y), float(yaw)

    def __call__(self, people: Detected, msg: Any, pose: tuple[float, float, float] | None) -> Detected | None:
        """``people`` of ``msg`` (in its frame) in the map frame, or None when no transform is known yet."""
        transform = self.transform(msg, pose)
        if transform is None:
            return None
        x, y, yaw = transform
        turn = rotation(yaw)
        points = np.asarray(people.points, dtype=np.float64).reshape(-1, 2) @ turn.T + np.array([x, y])
        velocities = None if people.velocities is None else people.velocities @ turn.T
        return Detected(points, velocities, people.ids)
