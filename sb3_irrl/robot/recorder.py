"""Record ROS 2 topics into rosbag2 bags with the ``rosbags`` library (pure Python), one bag per episode.

The subscriptions take the *serialized* messages (``raw=True``): the CDR bytes go into the bag unchanged, with
the message definitions of ROS 2 Humble from ``rosbags``' type store, so a bag opens in any rosbag2 reader
(``rosbags``, ``ros2 bag`` of Jazzy and later; the bag format is version 8).
"""

from __future__ import annotations

import importlib
import os
import queue
import shutil
import threading
import time
from collections.abc import Mapping
from typing import Any

__all__ = ["BagRecorder", "default_topics"]


def default_topics(config: Any) -> dict[str, tuple[str, Any]]:
    """Topic name -> (ROS type name, QoS topic config) of everything an episode involves."""
    t = config.topics
    cmd_type = "geometry_msgs/msg/TwistStamped" if t.cmd_vel.type == "TwistStamped" else "geometry_msgs/msg/Twist"
    return {
        t.cmd_vel.name: (cmd_type, t.cmd_vel),
        t.odom.name: ("nav_msgs/msg/Odometry", t.odom),
        t.pose.name: ("geometry_msgs/msg/PoseWithCovarianceStamped", t.pose),
        t.detections.name: (
            "sensor_msgs/msg/PointCloud2" if t.detections.type == "PointCloud2" else "geometry_msgs/msg/PoseArray",
            t.detections,
        ),
        t.markers.name: ("visualization_msgs/msg/MarkerArray", t.markers),
        t.cmd_request.name: ("geometry_msgs/msg/TwistStamped", t.cmd_request),
        t.safety_status.name: ("std_msgs/msg/String", t.safety_status),
    }


class BagRecorder:
    """Subscribe to ``topics`` on ``node`` and write what arrives into the bag opened by :meth:`start`.

    The bag is written by a thread of its own (SQLite objects stay in the thread that made them, and a slow disk
    never holds up the executor that delivers the robot's inputs).

    :param node: an rclpy node (its executor delivers the messages)
    :param topics: topic name -> (ROS type name such as ``"nav_msgs/msg/Odometry"``, TopicConfig for the QoS)
    """

    def __init__(self, node: Any, topics: Mapping[str, tuple[str, Any]]) -> None:
        from rosbags.typesys import Stores, get_typestore

        from sb3_irrl.robot import ros_io

        self._typestore = get_typestore(Stores.ROS2_HUMBLE)
        self._queue: queue.Queue[tuple[Any, ...]] = queue.Queue()
        self._recording = False
        self.topics = dict(topics)
        self.messages = 0
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="irrl-bag-writer", daemon=True)
        self._thread.start()
        for name, (type_name, topic_cfg) in self.topics.items():
            package, _, message = type_name.split("/")
            msg_class = getattr(importlib.import_module(f"{package}.msg"), message)
            node.create_subscription(msg_class, name, self._callback(name), ros_io.qos(topic_cfg), raw=True)

    def _callback(self, topic: str) -> Any:
        def on_message(data: bytes) -> None:
            if self._recording:
                self._queue.put(("msg", topic, time.time_ns(), data))

        return on_message

    def _run(self) -> None:
        from rosbags.rosbag2 import Writer

        writer: Any = None
        connections: dict[str, Any] = {}
        while True:
            item = self._queue.get()
            kind = item[0]
            try:
                if kind == "msg" and writer is not None:
                    writer.write(connections[item[1]], item[2], item[3])
                    self.messages += 1
                elif kind == "start":
                    if writer is not None:
                        writer.close()
                    path = item[1]
                    if os.path.exists(path):  # left by a run that died mid-episode: that episode is being redone
                        shutil.rmtree(path)
                    writer = Writer(path, version=8)
                    writer.open()
                    connections = {
                        name: writer.add_connection(name, type_name, typestore=self._typestore)
                        for name, (type_name, _) in self.topics.items()
                    }
                    self.messages = 0
                elif kind in ("stop", "quit"):
                    if writer is not None:
                        writer.close()
                    writer = None
            except Exception as error:  # keep the robot running; report at stop()
                self.error = error
                writer = None
            if kind in ("start", "stop", "quit"):
                item[-1].set()
            if kind == "quit":
                return

    def _command(self, *item: Any) -> None:
        done = threading.Event()
        self._queue.put((*item, done))
        done.wait(timeout=30.0)

    def start(self, path: str | os.PathLike[str]) -> None:
        """Open a new bag at ``path`` (a directory; one left by an interrupted episode is replaced)."""
        self.error = None
        self._command("start", os.fspath(path))
        self._recording = True

    def stop(self) -> int:
        """Close the current bag (if any); returns the number of messages written.

        :raises RuntimeError: when writing failed (the robot kept running; the bag is incomplete)
        """
        self._recording = False
        self._command("stop")
        if self.error is not None:
            raise RuntimeError(f"writing the bag failed: {self.error!r}") from self.error
        return self.messages

    def close(self) -> None:
        """Close the bag and end the writer thread."""
        self._recording = False
        self._command("quit")
