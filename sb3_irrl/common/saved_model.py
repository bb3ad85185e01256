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


def _holder(policy_class: type) -> str:
    """The algorithm(s) whose policies ``policy_class`` is one of."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    from sb3_irrl.algorithms.irrl.policies import IRRLPolicy
    from sb3_irrl.algorithms.stream_ac.policies import StreamACPolicy

    families: list[tuple[type, str]] = [
        (IRRLPolicy, "IRRL"),
        (StreamACPolicy, "StreamAC"),
        (SACPolicy, "SAC1 or SAC"),
        (TD3Policy, "TD3_1 or TD3"),
        (ActorCriticPolicy, "PPO or A2C"),
    ]
    for base, name in families:
        if issubclass(policy_class, base):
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
