"""Record ROS 2 topics into rosbag2 bags with the ``rosbags`` library (pure Python), one bag per episode.

The subscriptions take the *serialized* messages (``raw=True``): the CDR bytes go into the bag unchanged, with
the message definitions of ROS 2 Humble from ``rosbags``' type store, so a bag opens in any rosbag2 reader
(``rosbags``, ``ros2 bag`` of Jazzy and later; the bag format is version 8).

Crash safety: the messages go into the bag's SQLite file (``<bag>/<bag>.db3``) in transactions committed at least
every :data:`COMMIT_INTERVAL` seconds, so a process killed mid-episode (``SIGKILL``, a crash) leaves a valid
database with everything up to the last commit; only ``metadata.yaml`` is missing, which ``rosbag2`` readers need
for a bag directory. :func:`reindex_bag` writes it from the database. Recorded data is never deleted: a bag that
already exists where a new one starts (an interrupted or repeated episode) is reindexed if needed and moved aside to
``<bag>.<k>`` (k = 1, 2, ...), and the new bag is written at ``<bag>``.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import queue
import sqlite3
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["COMMIT_INTERVAL", "BagRecorder", "default_topics", "keep_existing_bag", "reindex_bag"]

#: longest time, s, that written messages stay uncommitted (what a crash of the recording process can lose)
COMMIT_INTERVAL = 0.1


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


def reindex_bag(path: str | os.PathLike[str]) -> int:
    """Write the ``metadata.yaml`` of a bag directory that a crash left without one; returns its message count.

    The SQLite file is first opened for writing, which rolls back a transaction the crash cut off (the readers open
    it read-only and would not), then read with ``rosbags`` for the topics, counts and times. A bag that has its
    ``metadata.yaml`` is left as it is.

    :param path: the bag directory
    :raises ValueError: when ``path`` holds no ``.db3`` file, or more than one
    """
    import yaml
    from rosbags.interfaces import ConnectionExtRosbag2
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.metadata import dump_qos_v8

    bag = Path(path)
    if (bag / "metadata.yaml").exists():
        with Reader(bag) as reader:
            return int(reader.message_count)
    files = sorted(bag.glob("*.db3"))
    if len(files) != 1:
        raise ValueError(f"{bag} must hold exactly one .db3 file to be reindexed, found {len(files)}")
    with contextlib.closing(sqlite3.connect(files[0])) as conn:
        conn.execute("SELECT count(*) FROM messages").fetchone()
    with Reader(files[0]) as reader:
        count = int(reader.message_count)
        start = int(reader.start_time) if count else 0
        duration = int(reader.end_time) - 1 - start if count else 0  # the storage reader's end is the last + 1
        topics = [
            {
                "topic_metadata": {
                    "name": c.topic,
                    "type": c.msgtype,
                    "serialization_format": ext.serialization_format,
                    "offered_qos_profiles": dump_qos_v8(list(ext.offered_qos_profiles)),
                    "type_description_hash": c.digest,
                },
                "message_count": int(c.msgcount),
            }
            for c in reader.connections
            if isinstance(ext := c.ext, ConnectionExtRosbag2)
        ]
    span = {"starting_time": {"nanoseconds_since_epoch": start}, "duration": {"nanoseconds": duration}}
    info = {
        "version": 8,
        "storage_identifier": "sqlite3",
        "relative_file_paths": [files[0].name],
        **span,
        "message_count": count,
        "topics_with_message_count": topics,
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": files[0].name, **span, "message_count": count}],
        "custom_data": {"reindexed": "after an interrupted recording"},
        "ros_distro": "rosbags",
    }
    tmp = bag / "metadata.yaml.tmp"
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    tmp.replace(bag / "metadata.yaml")
    return count


def keep_existing_bag(path: str | os.PathLike[str]) -> Path | None:
    """Move a bag found at ``path`` aside to ``<path>.<k>`` (the first free k >= 1), reindexed where needed.

    :param path: where a new bag is about to be written
    :return: the bag's new place, None when nothing was at ``path``
    """
    bag = Path(path)
    if not bag.exists():
        return None
    k = 1
    while Path(f"{bag}.{k}").exists():
        k += 1
    kept = bag.rename(f"{bag}.{k}")
    with contextlib.suppress(Exception):  # an unreadable leftover is still kept, as it is
        reindex_bag(kept)
    return kept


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
        #: where the last :meth:`start` moved a bag it found at its path (None: there was none)
        self.kept: Path | None = None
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
        uncommitted = 0
        last_commit = time.monotonic()
        while True:
            try:
                item = self._queue.get(timeout=COMMIT_INTERVAL)
            except queue.Empty:
                item = ("idle",)
            kind = item[0]
            try:
                if kind == "msg" and writer is not None:
                    writer.write(connections[item[1]], item[2], item[3])
                    self.messages += 1
                    uncommitted += 1
                elif kind == "start":
                    if writer is not None:
                        writer.close()
                    self.kept = keep_existing_bag(item[1])
                    writer = Writer(item[1], version=8)
                    writer.open()
                    connections = {
                        name: writer.add_connection(name, type_name, typestore=self._typestore)
                        for name, (type_name, _) in self.topics.items()
                    }
                    writer.storage.conn.commit()  # the topics are in the file from the first moment
                    self.messages = 0
                    uncommitted = 0
                elif kind in ("stop", "quit"):
                    if writer is not None:
                        writer.close()
                    writer = None
                    uncommitted = 0
                now = time.monotonic()
                if uncommitted and now - last_commit >= COMMIT_INTERVAL:
                    # a crash keeps everything up to here: the file is a valid database between transactions
                    writer.storage.conn.commit()
                    uncommitted = 0
                    last_commit = now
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
        """Open a new bag at ``path`` (a directory); a bag already there is kept (:func:`keep_existing_bag`)."""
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
