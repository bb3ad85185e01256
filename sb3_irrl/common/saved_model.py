"""Which algorithm a saved model belongs to, read from its policy class before SB3's ``load()`` builds it."""

import base64
import io
import json
import pathlib
import zipfile
from typing import TYPE_CHECKING, Any, ClassVar

import cloudpickle

if TYPE_CHECKING:
    from typing import Self

    import torch as th
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.type_aliases import GymEnv

    _Algorithm = BaseAlgorithm
else:  # a plain mixin at run time: the algorithm's own bases provide load()
    _Algorithm = object

__all__ = ["RefuseOtherAlgorithmsMixin", "check_saved_algorithm", "saved_policy_class"]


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


class RefuseOtherAlgorithmsMixin(_Algorithm):
    """
    SB3's :meth:`~stable_baselines3.common.base_class.BaseAlgorithm.load`, refusing a file saved by another
    algorithm with a message naming it (:func:`check_saved_algorithm`). Put it first among the algorithm's bases
    and set :attr:`saved_policy_base`.
    """

    #: the base class of the algorithm's policies
    saved_policy_base: ClassVar[type]

    @classmethod
    def load(  # type: ignore[override]
        cls,
        path: str | pathlib.Path | io.BufferedIOBase,
        env: "GymEnv | None" = None,
        device: "th.device | str" = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> "Self":
        """SB3's ``load()`` after :func:`check_saved_algorithm` on ``path``."""
        check_saved_algorithm(path, cls.__name__, cls.saved_policy_base)
        return super().load(path, env, device, custom_objects, print_system_info, force_reset, **kwargs)
