"""The one ``main`` of the robot's node processes (the safety gate, the simulated robot).

:func:`node_parser` gives the options they share (``--config``, ``--config-json``, ``--parent-death``);
:func:`run_node` reads the configuration, builds the node, spins it in a single-threaded executor until SIGINT
or SIGTERM, then closes it. Each process's ``main`` is a few lines around these two.
"""

from __future__ import annotations

import argparse
import json
import signal
from collections.abc import Callable
from typing import Any, Protocol

from sb3_irrl.common.process import set_parent_death_signal
from sb3_irrl.robot.config import RobotConfig, config_from_dict, load_config

__all__ = ["SpunNode", "node_parser", "run_node"]


class SpunNode(Protocol):
    """What :func:`run_node` spins: an object holding an rclpy node that it can close with a reason."""

    node: Any

    def close(self, reason: str = "closed") -> None:
        """Stop (the reason: ``"signal 15"``, ``"exception"``) and release the ROS entities."""


def node_parser(description: str) -> argparse.ArgumentParser:
    """An argument parser with the options every node process has."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--config", default=None, help="robot configuration file (YAML/JSON); defaults if omitted")
    parser.add_argument("--config-json", default=None, help="the configuration as a JSON string (overrides --config)")
    parser.add_argument("--parent-death", action="store_true", help="stop when the parent process dies")
    return parser


def run_node(args: argparse.Namespace, build: Callable[[RobotConfig], SpunNode], ready: str) -> int:
    """
    Run one node until SIGINT/SIGTERM.

    :param args: parsed :func:`node_parser` options
    :param build: makes the node from the configuration (called once rclpy is initialised)
    :param ready: printed (flushed) once the node spins, for the parent process to wait on
    :return: the exit status
    """
    if args.parent_death:
        set_parent_death_signal(signal.SIGTERM)
    config = config_from_dict(json.loads(args.config_json)) if args.config_json else load_config(args.config)

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    # The handler only appends to a list: a threading.Event.set() there deadlocks when a second signal lands while
    # the first handler holds the Event's lock (seen: SIGTERM and the parent-death SIGTERM together).
    received: list[int] = []

    def on_signal(signum: int, _frame: Any) -> None:
        received.append(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    spun: SpunNode | None = None
    executor = None
    try:
        spun = build(config)
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(spun.node)
        print(ready, flush=True)
        while not received:
            executor.spin_once(timeout_sec=0.02)
        spun.close(f"signal {received[0]}")
    except BaseException:
        if spun is not None:
            spun.close("exception")
        raise
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)  # while the context is up (else its __del__ complains at exit)
        rclpy.try_shutdown()
    return 0
