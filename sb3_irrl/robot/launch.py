"""Start the robot-side processes (safety gate, simulated robot) quickly.

The safety gate and the simulated robot need neither the learning stack (torch, Stable-Baselines3: seconds on a
Jetson or a busy CPU) nor the environment registration of ``import sb3_irrl``, so :func:`module_command` starts
them with a stub parent package (only ``sb3_irrl.robot``, ``sb3_irrl.envs`` and what they import are loaded):
the gate is up in well under a second.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

__all__ = ["PACKAGE_DIR", "module_command", "script_command"]

#: the ``sb3_irrl`` package directory
PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

_STUB = """\
import runpy, sys, types
if "sb3_irrl" not in sys.modules:
    _pkg = types.ModuleType("sb3_irrl")
    _pkg.__path__ = [{package_dir!r}]
    sys.modules["sb3_irrl"] = _pkg
"""
_BOOTSTRAP = (
    _STUB
    + """\
sys.argv = [{module!r}] + sys.argv[1:]
runpy.run_module({module!r}, run_name="__main__", alter_sys=True)
"""
)
_SCRIPT = (
    _STUB
    + """\
sys.argv = [{path!r}] + sys.argv[1:]
runpy.run_path({path!r}, run_name="__main__")
"""
)


def module_command(module: str, args: Sequence[str] = (), light: bool = True) -> list[str]:
    """The command line running ``python -m module args`` (with the stub parent package when ``light``).

    :param module: e.g. ``"sb3_irrl.robot.safety"``
    :param args: its arguments
    :param light: skip ``sb3_irrl/__init__`` (and so torch)
    """
    if not light:
        return [sys.executable, "-m", module, *args]
    return [sys.executable, "-c", _BOOTSTRAP.format(package_dir=PACKAGE_DIR, module=module), *args]


def script_command(path: str, args: Sequence[str] = ()) -> list[str]:
    """The command line running the script ``path`` with ``args`` under the stub parent package."""
    path = os.path.abspath(path)
    return [sys.executable, "-c", _SCRIPT.format(package_dir=PACKAGE_DIR, path=path), *args]
