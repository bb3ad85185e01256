"""ROS 2 launch description of a robot run: ``ros2 launch sb3_irrl/robot/robot_launch.py config:=lab.yaml
namespace:=/lab sim_robot:=true learner:="sb3-irrl online --model m.zip --out runs/lab1"``.

The same processes as ``python -m sb3_irrl.robot.launch`` (:func:`sb3_irrl.robot.launch.robot_processes`): the
simulated robot (``sim_robot:=true``), the safety gate and the learner, every one reading ``config`` and living in
``namespace``. Needs ROS 2's ``launch`` package (on a ROS 2 robot; not on PyPI).
"""

from __future__ import annotations

import shlex
from typing import Any

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration

from sb3_irrl.robot.launch import robot_processes


def _processes(context: LaunchContext) -> list[Any]:
    def value(name: str) -> str:
        return str(LaunchConfiguration(name).perform(context))

    learner = shlex.split(value("learner")) or None
    processes = robot_processes(value("config") or None, learner, value("namespace"), value("sim_robot") == "true")
    return [ExecuteProcess(cmd=command, name=name, output="screen", sigterm_timeout="10") for name, command in processes]


def generate_launch_description() -> LaunchDescription:
    """The arguments and the run's processes."""
    return LaunchDescription(
        [
            DeclareLaunchArgument("config", default_value="", description="robot configuration file"),
            DeclareLaunchArgument("namespace", default_value="", description="ROS namespace of every node"),
            DeclareLaunchArgument("sim_robot", default_value="false", description="start the simulated robot"),
            DeclareLaunchArgument("learner", default_value="", description="the learner's command line"),
            OpaqueFunction(function=_processes),
        ]
    )
