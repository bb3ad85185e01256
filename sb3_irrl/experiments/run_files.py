"""The files of a run: JSON written atomically, its status, checkpoints, replay buffers and model files.

The layout of a run folder is in :mod:`sb3_irrl.experiments.runner`.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_irrl.experiments.methods import normalize_stats_path

if TYPE_CHECKING:
    from sb3_irrl.experiments.spec import RunSpec

__all__ = [
    "clear_run",
    "copy_model_files",
    "episodes_compact",
    "has_big_buffer",
    "jsonable",
    "latest_checkpoint",
    "load_buffer",
    "metrics_dict",
    "read_json",
    "remove_checkpoints",
    "run_status",
    "save_buffer",
    "save_model",
    "save_normalize",
    "write_json",
]


def jsonable(value: Any) -> Any:
    """Plain JSON data: non-finite floats -> None, numpy scalars -> Python, other objects -> their repr."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, type):
        return f"{value.__module__}.{value.__qualname__}"
    return repr(value)


def write_json(path: str, data: Any) -> None:
    """Write ``data`` as JSON atomically (temporary file + rename); NaN/inf become ``null``."""
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as file:
        json.dump(jsonable(data), file, indent=1, allow_nan=False)
        file.write("\n")
    os.replace(tmp, path)


def read_json(path: str) -> Any:
    """Read a JSON file written by :func:`write_json` (files of earlier versions: see :func:`_upgrade`)."""
    with open(path, encoding="utf-8") as file:
        return _upgrade(json.load(file))


def _upgrade(data: Any) -> Any:
    """Files written by earlier versions name the pedestrian model ``pedestrians``: read it as ``human_policy``."""
    if isinstance(data, dict):
        data = {("human_policy" if key == "pedestrians" else key): _upgrade(value) for key, value in data.items()}
    return data


def metrics_dict(result: Any) -> dict[str, Any]:
    return dict(result.as_dict())


def episodes_compact(result: Any) -> list[dict[str, Any]]:
    """Per-episode outcome, duration and return of a :class:`~sb3_irrl.evaluation.NavigationMetrics`."""
    return [
        {"case": r.case, "outcome": r.outcome, "time": r.time, "return": r.discounted_return, "min_dist": r.min_dist}
        for r in result.episodes
    ]


# ---------------------------------------------------------------------------------------------------- run status
def run_status(spec: RunSpec) -> str:
    """``"done"`` (``run.json`` with the same budget), ``"resume"`` (a checkpoint), ``"new"``, or ``"conflict"`` (a
    finished run or a checkpoint made with other settings: remove it or choose another ``out``)."""
    path = os.path.join(spec.run_dir, "run.json")
    if os.path.isfile(path):
        try:
            record = read_json(path)
        except (OSError, ValueError):
            return "new"
        return "done" if record.get("config", {}).get("budget") == spec.budget() else "conflict"
    checkpoint = latest_checkpoint(spec.run_dir)
    if checkpoint is not None:
        try:
            state = read_json(os.path.join(checkpoint, "state.json"))
        except (OSError, ValueError):
            return "new"
        return "resume" if state.get("budget") == spec.budget() else "conflict"
    return "new"


def latest_checkpoint(run_dir: str) -> str | None:
    pointer = os.path.join(run_dir, "checkpoint.json")
    if not os.path.isfile(pointer):
        return None
    try:
        name = read_json(pointer)["dir"]
    except (OSError, ValueError, KeyError):
        return None
    path = os.path.join(run_dir, name)
    return path if os.path.isfile(os.path.join(path, "state.json")) else None


def remove_checkpoints(run_dir: str) -> None:
    pointer = os.path.join(run_dir, "checkpoint.json")
    if os.path.exists(pointer):
        os.remove(pointer)
    for name in os.listdir(run_dir):
        if name.startswith("ckpt-"):
            shutil.rmtree(os.path.join(run_dir, name), ignore_errors=True)


# ------------------------------------------------------------------------------------------------ replay buffers
_BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def save_buffer(buffer: Any, path: str) -> None:
    """Save the filled part of an SB3 (Dict)ReplayBuffer (``save_replay_buffer`` would write all of it)."""
    n = buffer.buffer_size if buffer.full else buffer.pos
    arrays: dict[str, np.ndarray] = {}
    for name in _BUFFER_FIELDS:
        value = getattr(buffer, name, None)
        if isinstance(value, dict):
            for key, array in value.items():
                arrays[f"{name}__{key}"] = array[:n]
        elif isinstance(value, np.ndarray):
            arrays[name] = value[:n]
    np.savez(path, _pos=np.array(buffer.pos), _full=np.array(buffer.full), **arrays)  # type: ignore[arg-type]


def load_buffer(buffer: Any, path: str) -> None:
    with np.load(path) as data:
        for key in data.files:
            if key.startswith("_"):
                continue
            name, _, sub = key.partition("__")
            target = getattr(buffer, name)
            array = target[sub] if sub else target
            array[: len(data[key])] = data[key]
        buffer.pos = int(data["_pos"])
        buffer.full = bool(data["_full"])


def has_big_buffer(model: Any) -> bool:
    buffer = getattr(model, "replay_buffer", None)
    return buffer is not None and getattr(buffer, "buffer_size", 1) > 1


def save_model(model: Any, path: str) -> None:
    """``model.save`` without the episode-progress hook (an instance attribute SB3 would try to pickle)."""
    hook = model.__dict__.pop("_update_current_progress_remaining", None)
    try:
        tmp = path[:-4] + f".tmp{os.getpid()}.zip"
        model.save(tmp)
        os.replace(tmp, path)
    finally:
        if hook is not None:
            model._update_current_progress_remaining = hook


def save_normalize(vec_normalize: Any, model_path: str) -> None:
    if vec_normalize is not None:
        vec_normalize.save(normalize_stats_path(model_path))


def copy_model_files(source_zip: str, target_zip: str) -> None:
    shutil.copyfile(source_zip, target_zip)
    stats = normalize_stats_path(source_zip)
    if os.path.isfile(stats):
        shutil.copyfile(stats, normalize_stats_path(target_zip))


def clear_run(spec: RunSpec) -> None:
    """Delete everything a run wrote (its whole :attr:`RunSpec.run_dir`)."""
    if os.path.isdir(spec.run_dir):
        shutil.rmtree(spec.run_dir)
