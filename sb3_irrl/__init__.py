"""sb3_irrl: Incremental Residual RL for social navigation, built on Stable-Baselines3.

``import sb3_irrl`` registers the gymnasium environments and nothing heavier: the algorithms (and torch) load
on first use of :class:`IRRL`, :class:`SAC1`, :class:`TD3_1` or :class:`StreamAC`, so that light processes (the
robot's safety gate, the command line's parser) start fast.
"""

from __future__ import annotations

import importlib
import os
from typing import TYPE_CHECKING, Any

from sb3_irrl import envs  # noqa: F401  (registers the gymnasium environments)

if TYPE_CHECKING:
    from sb3_irrl.algorithms import IRRL, SAC1, TD3_1, StreamAC

with open(os.path.join(os.path.dirname(__file__), "version.txt")) as _file_handler:
    __version__ = _file_handler.read().strip()

__all__ = ["IRRL", "SAC1", "TD3_1", "StreamAC", "__version__"]

_ALGORITHMS = ("IRRL", "SAC1", "TD3_1", "StreamAC")


def __getattr__(name: str) -> Any:
    if name in _ALGORITHMS:
        return getattr(importlib.import_module("sb3_irrl.algorithms"), name)
    raise AttributeError(f"module 'sb3_irrl' has no attribute {name!r}")
