"""Which algorithm a saved model belongs to, read from its policy class before SB3's ``load()`` builds it."""

import base64
import io
import json
import pathlib
import zipfile
from typing import Any

import cloudpickle

__all__ = ["check_saved_algorithm", "saved_policy_class"]


def saved_policy_class(path: str | pathlib.Path | io.BufferedIOBase) -> type | None:
    """
    :param path: a file written by ``save()`` (``.zip`` may be left out, as for SB3's ``load()``) or a readable,
        seekable file object (left at its position)
    :return: the policy class the file was saved with, ``None`` when it cannot be read here (``load()`` then
        reports the problem itself)
    """
    try:
        if isinstance(path, (str, pathlib.Path)):
            file = pathlib.Path(path)
            if not file.exists() and file.with_suffix(".zip").exists():
                file = file.with_suffix(".zip")
            with zipfile.ZipFile(file) as archive:
                data = archive.read("data")
        else:
            position = path.tell()
            try:
                with zipfile.ZipFile(path) as archive:  # type: ignore[arg-type]
                    data = archive.read("data")
            finally:
                path.seek(position)
        entry: Any = json.loads(data)["policy_class"]
        policy_class = cloudpickle.loads(base64.b64decode(entry[":serialized:"].encode()))
    except Exception:
        return None
    return policy_class if isinstance(policy_class, type) else None


#: Module of a policy class (or of one of its bases) -> the algorithm(s) whose policies it holds; by name, so
#: that this module imports no algorithm.
_POLICY_MODULES: tuple[tuple[str, str], ...] = (
    ("sb3_irrl.algorithms.irrl.", "IRRL"),
    ("sb3_irrl.algorithms.stream_ac.", "StreamAC"),
    ("sb3_irrl.algorithms.sac1.", "SAC1 or SAC"),
    ("sb3_irrl.algorithms.td3_1.", "TD3_1 or TD3"),
    ("stable_baselines3.sac.", "SAC1 or SAC"),
    ("stable_baselines3.td3.", "TD3_1 or TD3"),
)


def _holder(policy_class: type) -> str:
    """The algorithm(s) whose policies ``policy_class`` is one of (the first of its classes that is known)."""
    for cls in policy_class.__mro__:
        if cls.__module__ == "stable_baselines3.common.policies" and cls.__name__ == "ActorCriticPolicy":
            return "PPO or A2C"
        for prefix, name in _POLICY_MODULES:
            if cls.__module__.startswith(prefix):
                return name
    return f"another algorithm ({policy_class.__module__})"


def check_saved_algorithm(path: str | pathlib.Path | io.BufferedIOBase, algorithm: str, policy_base: type) -> None:
    """
    Refuse a file saved by another algorithm, naming the algorithm it holds (SB3's ``load()`` would fail later
    with a missing-attribute error of the policy).

    :param path: the file given to ``load()``
    :param algorithm: the loading algorithm's name
    :param policy_base: the base class of that algorithm's policies
    :raises ValueError: if the file's policy class is not a ``policy_base``
    """
    policy_class = saved_policy_class(path)
    if policy_class is not None and not issubclass(policy_class, policy_base):
        holder = _holder(policy_class)
        raise ValueError(
            f"{algorithm}.load(): {path!s} was saved by {holder} (policy {policy_class.__module__}."
            f"{policy_class.__qualname__}), not by {algorithm}: load it with that algorithm"
        )
