"""One configuration for the robot side: topics, message variants, QoS, frames, rates, limits, episodes.

Everything the ROS 2 environment (:mod:`sb3_irrl.robot.ros_env`), the safety gate (:mod:`sb3_irrl.robot.safety`)
and the simulated robot (:mod:`sb3_irrl.robot.sim_robot`) need to agree on lives in :class:`RobotConfig`.
Its defaults follow the topic contract of the paper's stack (``/cmd_vel`` Twist, ``/odom``, ``/mcl_pose`` from
emcl2, ``/dr_spaam_detections`` PoseArray, ``/goal_pose``); a YAML or JSON file overrides any subset::

    cfg = load_config("robot.yaml")          # or load_config(None) for the defaults
    cfg = load_config(None, overrides={"safety": {"max_speed": 0.5}})
    save_config(cfg, "robot.yaml")           # the full file, every setting written out

The shipped ``sb3_irrl/robot/robot.yaml`` is :func:`default_config` written by :func:`save_config`. A ROS 2
parameters file (``/**: {ros__parameters: {safety: {rate_hz: 10.0}}}``) is read as well: the same file can go to
``--params-file`` of the nodes, which declare the settings as parameters (:mod:`sb3_irrl.robot.ros_params`).
Unknown keys and bad values raise :class:`ValueError` naming the key.

The simulator's own settings (time step, time limit, radii, ``v_pref``, reward constants, ``max_humans``) are not
repeated here: ``sim_env`` holds :class:`~sb3_irrl.envs.CrowdNavEnv` keyword arguments, the task's settings; the
robot environment takes its constants, spaces and reward rule from that task
(:meth:`CrowdNavTask.from_kwargs <sb3_irrl.envs.task.CrowdNavTask.from_kwargs>`), so a model trained on
``CrowdNavEnv(**sim_env)`` runs unchanged. The sections themselves are in :mod:`sb3_irrl.robot.settings`.
"""

from __future__ import annotations

import dataclasses
import json
import os
from typing import Any, Literal, get_args, get_origin, get_type_hints

from sb3_irrl.envs.task import refuse_old_names
from sb3_irrl.robot.settings import (
    DriveConfig,
    EpisodeConfig,
    FramesConfig,
    HybridConfig,
    RobotConfig,
    SafetyConfig,
    SimRobotConfig,
    TopicConfig,
    TopicsConfig,
)

__all__ = [
    "DriveConfig",
    "EpisodeConfig",
    "FramesConfig",
    "HybridConfig",
    "RobotConfig",
    "SafetyConfig",
    "SimRobotConfig",
    "TopicConfig",
    "TopicsConfig",
    "config_from_dict",
    "default_config",
    "load_config",
    "save_config",
]


def default_config() -> RobotConfig:
    """The defaults (the stack of the notes' topic table)."""
    return RobotConfig()


def _convert(value: Any, hint: Any, where: str) -> Any:
    """Turn ``value`` (from a file) into ``hint`` (a type annotation), raising ValueError naming ``where``."""
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ValueError(f"{where} must be a mapping, got {type(value).__name__}")
        return _from_dict(hint, value, where)  # only for sections whose every field has a default
    origin = get_origin(hint)
    args = get_args(hint)
    if origin is Literal:
        if value not in args:
            raise ValueError(f"{where} must be one of {list(args)}, got {value!r}")
        return value
    if origin in (list,):
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{where} must be a list, got {type(value).__name__}")
        return [_convert(v, args[0], f"{where}[{i}]") for i, v in enumerate(value)] if args else list(value)
    if origin is dict:
        if not isinstance(value, dict):
            raise ValueError(f"{where} must be a mapping, got {type(value).__name__}")
        return {str(k): (_convert(v, args[1], f"{where}.{k}") if args and args[1] is not Any else v) for k, v in value.items()}
    if args and type(None) in args:  # Optional[X] / X | None
        if value is None:
            return None
        inner = next(a for a in args if a is not type(None))
        return _convert(value, inner, where)
    if hint is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where} must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where} must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where} must be a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ValueError(f"{where} must be a string, got {value!r}")
        return value
    return value


def _from_dict(cls: Any, data: dict[str, Any], where: str = "", base: Any = None) -> Any:
    """``base`` (default ``cls()``) with the settings in ``data`` replaced; nested sections merge key by key."""
    hints = get_type_hints(cls)
    refuse_old_names(data, where or "the robot configuration")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - names
    if unknown:
        prefix = f"{where}." if where else ""
        known_in = where or "the top level"
        raise ValueError(f"unknown setting(s) {sorted(prefix + k for k in unknown)}; known in {known_in}: {sorted(names)}")
    base = cls() if base is None else base
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        path = f"{where}.{f.name}" if where else f.name
        current = getattr(base, f.name)
        if dataclasses.is_dataclass(current):
            if not isinstance(data[f.name], dict):
                raise ValueError(f"{path} must be a mapping, got {type(data[f.name]).__name__}")
            kwargs[f.name] = _from_dict(type(current), data[f.name], path, base=current)
        else:
            kwargs[f.name] = _convert(data[f.name], hints[f.name], path)
    return dataclasses.replace(base, **kwargs)


def _deep_merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict) and key != "sim_env":
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def _read_file(path: str) -> dict[str, Any]:
    with open(path, encoding="utf-8") as handle:
        text = handle.read()
    if path.endswith(".json"):
        data = json.loads(text)
    else:
        try:
            import yaml
        except ImportError as error:  # pragma: no cover - pyyaml is in the robot extra
            raise ValueError(f"reading {path} needs PyYAML (pip install pyyaml), or use a .json file") from error
        data = yaml.safe_load(text)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: the top level must be a mapping, got {type(data).__name__}")
    return _unwrap_ros_parameters(data)


def _unwrap_ros_parameters(data: dict[str, Any]) -> dict[str, Any]:
    """The settings of a ROS 2 parameters file (``<node or /**>: {ros__parameters: {...}}``), merged in file order;
    any other mapping as it is."""
    sections = [value for value in data.values() if isinstance(value, dict) and "ros__parameters" in value]
    if not sections:
        return data
    if len(sections) != len(data):
        raise ValueError("a ROS 2 parameters file holds only <node>: {ros__parameters: ...} sections")
    merged: dict[str, Any] = {}
    for section in sections:
        merged = _deep_merge(merged, section["ros__parameters"] or {})
    return merged


def load_config(path: str | os.PathLike[str] | None = None, overrides: dict[str, Any] | None = None) -> RobotConfig:
    """Read a YAML (``.yaml``/``.yml``) or JSON (``.json``) file over the defaults, then ``overrides``.

    :param path: the file, or None for the defaults
    :param overrides: nested settings applied last (same layout as the file)
    :return: the validated configuration
    """
    data: dict[str, Any] = {}
    if path is not None:
        data = _read_file(os.fspath(path))
    if overrides:
        data = _deep_merge(data, overrides)
    return _from_dict(RobotConfig, data).validate()


def config_from_dict(data: dict[str, Any]) -> RobotConfig:
    """Build a validated :class:`RobotConfig` from a nested dict (as :meth:`RobotConfig.to_dict` writes)."""
    return _from_dict(RobotConfig, data).validate()


def save_config(config: RobotConfig, path: str | os.PathLike[str]) -> None:
    """Write every setting to ``path`` (YAML, or JSON when it ends in ``.json``)."""
    path = os.fspath(path)
    data = config.to_dict()
    with open(path, "w", encoding="utf-8") as handle:
        if path.endswith(".json"):
            json.dump(data, handle, indent=2)
        else:
            import yaml

            handle.write("# sb3_irrl robot configuration (sb3_irrl.robot.config.RobotConfig); every key is optional.\n")
            yaml.safe_dump(data, handle, sort_keys=False, default_flow_style=None, width=120)
