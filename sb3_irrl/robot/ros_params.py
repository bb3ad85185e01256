"""The robot configuration as ROS 2 parameters of each node (imports rclpy).

Every setting with a ROS parameter type (a number, a string, a boolean, a list of numbers or of strings) is
declared on the node under its dotted name, ``topics.cmd_vel.name``, ``frames.laser``, ``safety.rate_hz``,
``safety.input_timeouts.pose``, ..., with the configuration's value as default. ``--ros-args -p
safety.rate_hz:=10.0`` or ``--params-file params.yaml`` (nested keys under ``<node>: ros__parameters:``, or
``/**:`` for every node) then override it, and ``ros2 param get`` shows it. Settings without a ROS type
(``episode.shuttle_points``, ``sim_env``, unset values such as ``hybrid.roi: null``) come from the file only.
"""

from __future__ import annotations

from typing import Any

from sb3_irrl.robot.config import RobotConfig, config_from_dict

__all__ = ["declare_config", "parameter_items"]

#: settings fixed when a node is created, not parameters
_NOT_PARAMETERS = {"node_name"}


def _ros_typed(value: Any) -> bool:
    if isinstance(value, (bool, int, float, str)):
        return True
    if isinstance(value, list) and value:
        kinds = {bool if isinstance(v, bool) else float if isinstance(v, (int, float)) else type(v) for v in value}
        return len(kinds) == 1 and kinds <= {bool, float, str}
    return False


def parameter_items(config: RobotConfig) -> dict[str, Any]:
    """Dotted setting name -> value of every setting that can be a ROS parameter."""
    out: dict[str, Any] = {}

    def walk(prefix: str, data: dict[str, Any]) -> None:
        for key, value in data.items():
            name = f"{prefix}{key}"
            if name in _NOT_PARAMETERS or name == "sim_env":
                continue
            if isinstance(value, dict):
                walk(name + ".", value)
            elif _ros_typed(value):
                out[name] = [float(v) for v in value] if isinstance(value, list) and not isinstance(value[0], str) else value

    walk("", config.to_dict())
    return out


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    nested: dict[str, Any] = {}
    for name, value in flat.items():
        *path, leaf = name.split(".")
        target = nested
        for key in path:
            target = target.setdefault(key, {})
        target[leaf] = value
    return nested


def declare_config(node: Any, config: RobotConfig) -> RobotConfig:
    """Declare the settings as parameters of ``node`` (defaults: ``config``) and return the configuration they give.

    :raises ValueError: naming the parameter, for an override of the wrong type or a bad value
    """
    from rcl_interfaces.msg import ParameterDescriptor

    values = parameter_items(config)
    # dynamic typing: ``-p safety.rate_hz:=10`` (an integer) must not be refused for a float setting
    descriptor = ParameterDescriptor(dynamic_typing=True)
    read: dict[str, Any] = {}
    for name, default in values.items():
        parameter = node.declare_parameter(name, default, descriptor)
        read[name] = list(parameter.value) if isinstance(parameter.value, (list, tuple)) else parameter.value
        if hasattr(parameter.value, "tolist"):  # array.array from a DOUBLE_ARRAY parameter
            read[name] = parameter.value.tolist()
    changed = {name: value for name, value in read.items() if value != values[name]}
    if not changed:
        return config
    data = config.to_dict()

    def merge(base: dict[str, Any], extra: dict[str, Any]) -> None:
        for key, value in extra.items():
            if isinstance(value, dict):
                merge(base[key], value)
            else:
                base[key] = value

    merge(data, _nest(changed))
    try:
        return config_from_dict(data)
    except ValueError as error:
        raise ValueError(f"ROS parameters of node {node.get_name()!r}: {error}") from error
