"""Start the robot-side processes (safety gate, simulated robot, learner): command lines and a launcher.

:func:`robot_processes` is the launch description of a run, as command lines: the simulated robot (optional), the
safety gate and the learner, each reading the same configuration file, each with the same namespace and ROS
arguments. ``ros2 launch sb3_irrl/robot/robot_launch.py`` starts them with ROS 2's launch system (on a robot:
``launch`` is not on PyPI); ``python -m sb3_irrl.robot.launch`` starts them without it (:func:`main`): it waits
for the learner, forwards SIGINT/SIGTERM, and stops the others when the learner ends or any process fails.

The safety gate and the simulated robot need neither the learning stack (torch, Stable-Baselines3: seconds on a
Jetson or a busy CPU) nor the environment registration of ``import sb3_irrl``, so :func:`module_command` starts
them with a stub parent package (only ``sb3_irrl.robot``, ``sb3_irrl.envs`` and what they import are loaded):
the gate is up in well under a second.
"""

from __future__ import annotations

import argparse
import os
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Sequence

__all__ = ["PACKAGE_DIR", "main", "module_command", "robot_processes", "run_processes", "script_command"]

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


def robot_processes(
    config: str | None,
    learner: Sequence[str] | None,
    namespace: str = "",
    sim_robot: bool = False,
    ros_args: Sequence[str] = (),
) -> list[tuple[str, list[str]]]:
    """The processes of a robot run, as ``(name, command line)``: the simulated robot (``sim_robot``), the safety
    gate, and the learner (any command that builds a :class:`~sb3_irrl.robot.ros_env.RosCrowdNavEnv` from the same
    configuration with ``safety.external: true``, e.g. ``sb3-irrl online ...``).

    :param config: the robot configuration file (YAML/JSON or a ROS 2 parameters file) every process reads
    :param learner: the learner's command line (None: no learner)
    :param namespace: ROS namespace of every node (relative topic names in the configuration resolve in it)
    :param sim_robot: start the simulated robot too
    :param ros_args: more ROS arguments for every process (remapping ``-r a:=b``, ``-p name:=value``)
    """
    extra = ["--ros-args", *(["-r", f"__ns:={namespace}"] if namespace else []), *_ros_args_tail(ros_args)]
    file_args = ["--config", config] if config else []
    out = []
    if sim_robot:
        out.append(("sim_robot", module_command("sb3_irrl.robot.sim_robot", [*file_args, *extra])))
    out.append(("safety", module_command("sb3_irrl.robot.safety", [*file_args, *extra])))
    if learner:
        out.append(("learner", [*learner, *extra]))
    return out


def _ros_args_tail(ros_args: Sequence[str]) -> list[str]:
    args = list(ros_args)
    return args[1:] if args[:1] == ["--ros-args"] else args


def run_processes(processes: Sequence[tuple[str, list[str]]], wait_for: str = "learner", stop_timeout: float = 10.0) -> int:
    """Start ``processes`` in order; wait until ``wait_for`` exits (or any of them, when it is not among them or a
    signal arrives), then SIGTERM the rest (SIGKILL after ``stop_timeout`` s).

    :return: the exit status of ``wait_for`` (or of the first process that failed; 128 + N after signal N)
    """
    received: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        received.append(signum)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    running: dict[str, subprocess.Popen[bytes]] = {}
    status = 0
    try:
        for name, command in processes:
            running[name] = subprocess.Popen(command, stdin=subprocess.DEVNULL)
        names = [name for name, _ in processes]
        while not received:
            done = {name: p.returncode for name, p in running.items() if p.poll() is not None}
            if wait_for in done or (wait_for not in names and done):
                status = done.get(wait_for, next(iter(done.values())))
                break
            failed = {name: code for name, code in done.items() if code != 0}
            if failed:
                name, status = next(iter(failed.items()))
                print(f"{name} exited with status {status}; stopping the others", file=sys.stderr, flush=True)
                break
            time.sleep(0.05)
        if received:
            status = 128 + received[0]
    finally:
        for process in reversed(list(running.values())):  # the learner first, the gate, then the robot
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + stop_timeout
        for process in running.values():
            try:
                process.wait(timeout=max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return status


def main(args: Sequence[str] | None = None) -> int:
    """``python -m sb3_irrl.robot.launch --config lab.yaml --namespace /lab [--sim-robot] --learner "sb3-irrl
    online ..." [--ros-args ...]``: start the run's processes (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m sb3_irrl.robot.launch", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default=None, help="robot configuration (YAML/JSON or ROS 2 parameters file)")
    parser.add_argument("--namespace", default="", help="ROS namespace of every node")
    parser.add_argument("--sim-robot", action="store_true", help="start the simulated robot too")
    parser.add_argument("--learner", default=None, help="the learner's command line (one string; none: no learner)")
    parser.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[], help="for every process")
    options = parser.parse_args(args)
    learner = shlex.split(options.learner) if options.learner else None
    processes = robot_processes(options.config, learner, options.namespace, options.sim_robot, options.ros_args)
    return run_processes(processes, wait_for="learner" if learner else "safety")


if __name__ == "__main__":
    sys.exit(main())
