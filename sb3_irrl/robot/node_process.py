"""What the robot's node processes (the safety gate, the simulated robot) share around their ``main``.

:func:`node_options` splits a command line into the process's own options (``--config``, ``--config-json``,
``--parent-death``) and the ROS arguments (``--ros-args ...``: remapping, a namespace, ``-p`` parameters,
``--params-file``), which go to ``rclpy.init``. :func:`spin_until_signal` spins a node until SIGINT or SIGTERM and
then lets it stop the robot before the context goes away (rclpy's own handlers would shut the context down
first, and a node can no longer publish its zero command then).
"""

from __future__ import annotations

import argparse
import json
import signal
from collections.abc import Sequence
from typing import Any, Protocol

from sb3_irrl.common.process import set_parent_death_signal
from sb3_irrl.robot.config import RobotConfig, config_from_dict, load_config

__all__ = ["ClosableNode", "node_options", "spin_until_signal"]


class ClosableNode(Protocol):
    """A node that stops the robot (publishes zero, latches it) when closed with a reason."""

    def close(self, reason: str = "closed") -> None:
        """Stop (the reason: ``"signal 15"``, ``"exception"``)."""


def node_options(
    description: str, args: Sequence[str] | None, extra: Sequence[tuple[str, dict[str, Any]]] = ()
) -> tuple[argparse.Namespace, RobotConfig, list[str]]:
    """Parse a node process's command line.

    :param description: the ``--help`` text
    :param args: the command line without the program name (None: ``sys.argv[1:]``)
    :param extra: more options, as ``(flag, argparse keyword arguments)``
    :return: the options, the configuration they name, and the arguments for ``rclpy.init`` (the ROS ones)
    """
    import sys

    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv[1:] if args is None else args)
    parser = argparse.ArgumentParser(description=description, epilog="ROS arguments follow --ros-args.")
    parser.add_argument("--config", default=None, help="robot configuration file (YAML/JSON, or a ROS 2 parameters file)")
    parser.add_argument("--config-json", default=None, help="the configuration as a JSON string (overrides --config)")
    parser.add_argument("--parent-death", action="store_true", help="stop when the parent process dies")
    for flag, kwargs in extra:
        parser.add_argument(flag, **kwargs)
    options = parser.parse_args(remove_ros_args(["node", *argv])[1:])
    if options.parent_death:
        set_parent_death_signal(signal.SIGTERM)
    config = config_from_dict(json.loads(options.config_json)) if options.config_json else load_config(options.config)
    return options, config, ["node", *argv]


def spin_until_signal(node: Any, closable: ClosableNode, ready: str) -> str:
    """Spin ``node`` until SIGINT or SIGTERM, then ``closable.close("signal N")``; on an exception
    ``closable.close("exception")`` and re-raise.

    :param node: the rclpy node
    :param closable: what stops the robot (usually the node itself)
    :param ready: printed (flushed) once the node spins, for a parent process to wait on
    :return: the reason it stopped
    """
    import rclpy

    # The handler only appends to a list: a threading.Event.set() there deadlocks when a second signal lands while
    # the first handler holds the Event's lock (seen: SIGTERM and the parent-death SIGTERM together).
    received: list[int] = []

    def on_signal(signum: int, _frame: Any) -> None:
        received.append(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    executor = rclpy.executors.SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        print(ready, flush=True)
        while not received:
            executor.spin_once(timeout_sec=0.02)
        reason = f"signal {received[0]}"
        closable.close(reason)
        return reason
    except BaseException:
        closable.close("exception")
        raise
    finally:
        executor.shutdown(timeout_sec=1.0)  # while the context is up (else its __del__ complains at exit)
