"""A gymnasium environment backed by a ROS 2 node: the robot (real or simulated) as a CrowdNav environment.

:class:`RosCrowdNavEnv` has the observation and action spaces of :class:`~sb3_irrl.envs.CrowdNavEnv` built with
``config.sim_env`` (same keys, shapes, bounds, dtypes), so a model trained there runs unchanged, wrapped the same
way (e.g. in :class:`~sb3_irrl.wrappers.ResidualActionWrapper`). Success, collision and timeout and the reward
are the simulator's (:func:`sb3_irrl.robot.episode.judge_step`: the rule and constants of the task,
:class:`~sb3_irrl.envs.task.CrowdNavTask`).

**Inputs** (read and checked by :mod:`sb3_irrl.robot.inputs`: frames, plausibility, header stamps; times in this
process' monotonic clock): ``/mcl_pose`` (map pose), ``/odom`` (body twist), ``/dr_spaam_detections`` (people;
laser frame -> map through tf2 or the latest pose and ``frames.laser_offset``; tracked for velocities, or a
tracker's ids and velocities), ``/goal_pose`` (``episode.goal_source = "topic"``). **Outputs**: velocity requests
to the safety gate (:mod:`sb3_irrl.robot.safety`, a separate process by default, which alone publishes
``/cmd_vel``), RViz2 markers. The robot's state, the observation and the markers are
:class:`~sb3_irrl.robot.scene.Scene`'s; the reset's motions :class:`~sb3_irrl.robot.motions.ResetMotions`'.

**Step** (fixed rate, period ``time_step``): the action (body ``[vx, vy]``; NaN/inf -> zero, see
``episode.on_invalid_action``; clipped to ``|u| <= v_pref`` as in the simulator) is sent at once, with a yaw-rate
term holding the heading set at reset (a differential base gets ``(v, omega)`` instead:
:mod:`sb3_irrl.robot.drive`); the virtual pedestrians choose their velocities from the state at the
start of the step (the simulator's order) and move for one period; the step returns at the next tick of a fixed
grid (``time_step`` after the previous one; a late call starts a new grid and is counted in ``info["late"]``),
with the observation of that moment. Between calls the gate holds the last request for ``safety.command_timeout``
at most, then stops the robot (a stalled learner) and stays stopped: the step after a stall ends the episode
(``outcome = "aborted"``, ``info["aborted"]`` says how long the stall was) and only the next reset moves the robot.

**Reset**: stop; wait until every required input is fresh and the gate reports it would move; with
``goal_source = "shuttle"`` the start is the shuttle point nearest the robot and the goal the other one (the
robot drives back slowly to the start if it is farther than ``start_tolerance``, pausing near people); turn to
face the goal; settle; sample the virtual crowd (``reset(seed=...)``, or ``options={"case": k}`` for CrowdNav's
test case ``k``).

**info** of a step: the simulator's keys (``is_success``, ``collision``, ``timeout``, ``min_dist``, and
``nav_time``/``outcome`` at the end), plus ``executed_action``, ``invalid_action``, ``late``,
``control_latency`` (s from the previous observation to this command), ``n_virtual``, ``n_detected``,
``n_humans_dropped`` (pedestrians beyond ``max_humans``), ``stale_inputs``, ``rejected_inputs`` (implausible
messages so far, per input: NaN/inf, a pose outside the arena, see :mod:`sb3_irrl.robot.validation`; they do not
refresh their input, which then goes stale), ``safety`` (the gate's last status), and ``aborted`` when stale
inputs or a stall ended the episode.
"""

from __future__ import annotations

import atexit
import contextlib
import math
import os
import signal
import subprocess
import threading
import time
import weakref
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_irrl.envs.task import CrowdNavTask
from sb3_irrl.robot.config import RobotConfig, load_config
from sb3_irrl.robot.drive import base_command
from sb3_irrl.robot.episode import judge_step
from sb3_irrl.robot.hybrid import (
    ShuttleFrame,
    VirtualCrowd,
    wrap_angle,
)
from sb3_irrl.robot.motions import ResetMotions
from sb3_irrl.robot.ros_bridge import RosBridge
from sb3_irrl.robot.scene import Scene

__all__ = ["RosCrowdNavEnv"]


class RosCrowdNavEnv(Scene, ResetMotions, gym.Env[dict[str, np.ndarray], np.ndarray]):
    """The robot as a CrowdNav environment over ROS 2 (see the module docstring).

    :param config: a :class:`RobotConfig`, a path to a YAML/JSON file, or None for the defaults
    :param ready_timeout: seconds the constructor waits for the safety gate process to start (0 = do not wait)
    :param install_sigterm_handler: turn SIGTERM into ``SystemExit`` (when no handler is set) so ``close()`` runs
    :param ros_args: ROS arguments of the node (and the gate's process): ``["--ros-args", "-r", "__ns:=/robot1",
        "-r", "/cmd_vel:=/base/cmd_vel", "-p", "safety.max_speed:=0.5", "--params-file", "params.yaml"]``
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        config: RobotConfig | str | os.PathLike[str] | None = None,
        ready_timeout: float = 30.0,
        install_sigterm_handler: bool = True,
        ros_args: Sequence[str] = (),
    ) -> None:
        super().__init__()
        cfg = config if isinstance(config, RobotConfig) else load_config(config)
        self.config = cfg.validate()
        #: the simulator's task fixes the spaces and every constant (time step, radii, reward)
        self.task = CrowdNavTask.from_kwargs(cfg.sim_env)
        self.observation_space = self.task.observation_space()  # type: ignore[assignment]
        self.action_space = self.task.action_space()
        self.time_step = float(self.task.time_step)
        self.v_pref = float(self.task.robot_v_pref)
        self.max_humans = self.task.padding
        self._closed = False
        self.bridge = RosBridge(cfg, ros_args)
        #: the settings with the node's ROS parameters applied
        self.config = self.bridge.config
        self.tracker = self.bridge.tracker
        try:
            h = self.config.hybrid
            self.crowd = VirtualCrowd(h.n_virtual, h.human_policy, h.cooperative, h.randomize_attributes, self.task)
            self._warm_up()
            if self.config.safety.spawn_process and not self.config.safety.external:
                self.bridge.start_safety_process(ready_timeout)
        except BaseException:
            self.close()
            raise
        main_thread = threading.current_thread() is threading.main_thread()
        if install_sigterm_handler and main_thread and signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None):
            signal.signal(signal.SIGTERM, _sigterm_to_exit)
        _finalizer = weakref.ref(self)
        atexit.register(lambda: (_finalizer() is not None) and _finalizer().close())  # type: ignore[union-attr]

        # episode state
        self.frame: ShuttleFrame | None = None
        self.goal = np.zeros(2)
        self.global_time = 0.0
        self.steps = 0
        self.outcome: str | None = None
        self._tick = 0.0
        self._obs_time = 0.0
        self._yaw_ref = 0.0
        self._robot_pos = np.zeros(2)
        self._robot_yaw = 0.0
        self._robot_vel = np.zeros(2)
        self._executed = np.zeros(2)
        self._prev_rel: dict[Any, np.ndarray] = {}
        self.episode_count = 0
        self.invalid_actions = 0
        self.stalls = 0
        self.late_steps = 0
        self.latencies: list[float] = []
        self.tick_errors: list[float] = []

    # ------------------------------------------------------------------ the ROS side
    @property
    def node(self) -> Any:
        """The environment's ROS 2 node."""
        return self.bridge.node

    @property
    def _safety_process(self) -> subprocess.Popen[bytes] | None:
        return self.bridge.safety_process

    @property
    def callback_errors(self) -> int:
        """Callbacks that raised (reported and skipped by the executor thread)."""
        return self.bridge.callback_errors

    def _send(self, vx: float, vy: float, wz: float = 0.0) -> None:
        """A velocity request to the gate (body frame), converted for the base (``drive.mode``)."""
        if not self._closed:
            d = self.config.drive
            self.bridge.send(*base_command(vx, vy, wz, d.mode, d.lookahead, self.config.safety.max_angular))

    def stop(self) -> None:
        """Request zero velocity now."""
        self._send(0.0, 0.0, 0.0)

    def _snapshot(self, now: float) -> dict[str, Any]:
        return self.bridge.snapshot(now)

    def _check_safety_process(self) -> None:
        self.bridge.check_safety_process()

    # ------------------------------------------------------------------ reset
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Stop, bring the robot to the start facing the goal, sample the virtual crowd; see the module docstring.

        :param seed: seeds the virtual crowd's sampling (and this env's generator)
        :param options: ``{"case": k}`` samples the virtual crowd of CrowdNav's test case ``k``;
            ``{"goal": [x, y]}`` overrides the goal for this episode (the start is where the robot stands)
        """
        super().reset(seed=seed)
        if self._closed:
            raise RuntimeError("reset() on a closed RosCrowdNavEnv")
        options = dict(options or {})
        unknown = set(options) - {"case", "goal"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; known: case, goal")
        ep = self.config.episode
        self.bridge.clear_stall()
        self.stop()
        self.crowd.clear()  # the last episode's virtual pedestrians leave the scene
        self.bridge.reset_tracks()  # and the tracked people's history (a NaN velocity must never outlive it)
        deadline = time.monotonic() + ep.reset_timeout
        snap = self.wait_ready()
        self._update_robot(snap)
        if "goal" in options:
            goal = np.asarray(options["goal"], dtype=np.float64).reshape(2)
            start = self._robot_pos.copy()
        elif ep.goal_source == "topic":
            while snap["goal"] is None:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"reset: no goal received on {self.config.topics.goal.name}")
                self._hold(0.1)
                snap = self._snapshot(time.monotonic())
            goal = np.asarray(snap["goal"], dtype=np.float64)
            start = self._robot_pos.copy()
        else:
            points = np.asarray(ep.shuttle_points, dtype=np.float64)
            nearest = int(np.argmin(np.hypot(*(points - self._robot_pos).T)))
            start, goal = points[nearest], points[1 - nearest]
            if float(np.hypot(*(start - self._robot_pos))) > ep.start_tolerance:
                self._drive_to(start, deadline)
        if float(np.hypot(*(goal - start))) < 1.0:
            raise ValueError(f"reset: the goal {goal.tolist()} is less than 1 m from the start {start.tolist()}")
        self.frame = ShuttleFrame((float(start[0]), float(start[1])), (float(goal[0]), float(goal[1])))
        self.goal = goal
        self._turn_to(self.frame.heading, deadline)
        # settle
        while True:
            self._hold(0.1)
            snap = self._snapshot(time.monotonic())
            if math.hypot(snap["twist"][0], snap["twist"][1]) < ep.settle_speed and abs(snap["twist"][2]) < 0.1:
                break
            if time.monotonic() > deadline:
                raise RuntimeError("reset: the robot did not come to rest")
        snap = self.wait_ready()
        self._update_robot(snap)
        self._yaw_ref = self._robot_yaw
        case = options.get("case")
        crowd_seed = None if case is not None else int(self.np_random.integers(2**31 - 1))
        self.crowd.reset(self.frame, seed=crowd_seed, case=None if case is None else int(case))
        self.global_time = 0.0
        self.steps = 0
        self.outcome = None
        self._executed = np.zeros(2)
        now = time.monotonic()
        snap = self._snapshot(now)
        self._update_robot(snap)
        obs, info = self._observation(snap)
        self._remember_relative(snap)
        self._publish_markers(snap)
        self.stop()  # a fresh request: the learner's own time until the first step is all the watchdog counts
        self._tick = self._obs_time = now
        self.episode_count += 1
        info.update({"start": start.tolist(), "goal": goal.tolist(), "episode": self.episode_count})
        return obs, info

    # ------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One control period with the body-frame velocity ``action``; see the module docstring."""
        called = time.monotonic()
        if self.outcome is not None:
            raise RuntimeError("step() called after the episode ended; call reset()")
        if self.frame is None:
            raise RuntimeError("step() called before reset()")
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (2,):
            self.stop()
            raise ValueError(f"action must have shape (2,) [vx, vy], got {action.shape}")
        invalid = not bool(np.all(np.isfinite(action)))
        if invalid:
            # forwarded as is: the gate stops at once on a non-finite request (a plain zero request would be ramped)
            self._send(math.nan, math.nan, math.nan)
            self.invalid_actions += 1
            if self.config.episode.on_invalid_action == "raise":
                raise ValueError(f"action contains NaN or inf: {action.tolist()} (the robot was stopped)")
            action = np.zeros(2)
        vx, vy = float(action[0]), float(action[1])
        speed = math.hypot(vx, vy)
        if speed > self.v_pref:
            vx, vy = vx * self.v_pref / speed, vy * self.v_pref / speed
        wz = 0.0
        gain = self.config.episode.heading_hold_gain
        if gain > 0 and self.config.drive.mode == "holonomic":  # a differential base turns to steer instead
            max_w = self.config.safety.max_angular
            wz = float(np.clip(gain * wrap_angle(self._yaw_ref - self._robot_yaw), -max_w, max_w))
        # the virtual pedestrians choose from the state at the start of the step, as in the simulator
        robot_start = self._robot_pos.copy()
        self.crowd.choose_velocities(self._robot_pos, self._robot_vel)
        self._send(vx, vy, wz)
        latency = called - self._obs_time
        self.latencies.append(latency)
        d = self.config.drive
        if d.mode == "differential":  # what the base executes: the look-ahead point's velocity, (v, b * omega)
            v, _, omega = base_command(vx, vy, 0.0, d.mode, d.lookahead, self.config.safety.max_angular)
            self._executed = np.array([v, d.lookahead * omega])
        else:
            self._executed = np.array([vx, vy])

        deadline = self._tick + self.time_step
        late = called >= deadline
        if late:
            self.late_steps += 1
            deadline = called + self.time_step
        # keep the request alive while waiting (the watchdog then bounds only the learner's own time)
        period = 1.0 / self.config.safety.rate_hz
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            time.sleep(min(period, remaining))
            if deadline - time.monotonic() > 0.5 * period:
                self._send(vx, vy, wz)
        self._tick = deadline
        self.tick_errors.append(time.monotonic() - deadline)
        self.crowd.advance(self.time_step)

        now = time.monotonic()
        snap = self._snapshot(now)
        self._update_robot(snap)
        stale = self._stale(snap)
        keys, positions, _, radii = self._pedestrians(snap)
        rel_end = positions - self._robot_pos
        rel_start = np.array([self._prev_rel.get(k, rel_end[i]) for i, k in enumerate(keys)]).reshape(-1, 2)
        judgement = judge_step(self.task, self.global_time, rel_start, rel_end, radii, self._robot_pos, self.goal)
        self.global_time += self.time_step
        self.steps += 1
        terminated, truncated, self.outcome = judgement.terminated, judgement.truncated, judgement.outcome
        reward = judgement.reward
        aborted = None
        # a stall that ended in the wait above sent nothing since: ask the clock too
        if self.bridge.check_stall(time.monotonic()) is not None and self.outcome is None:
            # the learner stalled (between steps or within this one): the gate stopped the robot, which must not
            # drive on mid-episode; the episode ends here and the next reset starts afresh
            self.stalls += 1
            timeout = self.config.safety.command_timeout
            truncated, self.outcome = True, "aborted"
            aborted = f"stalled: {self.bridge.stall:.2f} s without a request (watchdog {timeout} s)"
        elif stale and self.config.episode.abort_on_stale and self.outcome is None:
            truncated, self.outcome, aborted = True, "aborted", "stale inputs: " + ", ".join(stale)
        if self.outcome is not None:
            self.stop()
        obs, info = self._observation(snap)
        self._remember_relative(snap)
        self._publish_markers(snap)
        self._obs_time = time.monotonic()
        info.update(
            {
                "is_success": self.outcome == "success",
                "collision": self.outcome == "collision",
                "timeout": self.outcome == "timeout",
                "min_dist": judgement.min_dist,
                "executed_action": self._executed.astype(np.float32),
                "invalid_action": invalid,
                "late": late,
                "control_latency": latency,
                "stale_inputs": stale,
                "rejected_inputs": snap["rejected"],
                "safety": snap["safety"],
                "robot_start": robot_start,
            }
        )
        if judgement.collided_with is not None:
            info["collided_with"] = "virtual" if keys[judgement.collided_with][0] == "v" else "detected"
        if aborted is not None:
            info["aborted"] = aborted
        if self.outcome is not None:
            info["nav_time"] = self.global_time
            info["outcome"] = self.outcome
        return obs, float(reward), terminated, truncated, info

    # ------------------------------------------------------------------ close
    def close(self) -> None:
        """Stop the robot (zero requested and, from the gate, published), stop the gate, release ROS."""
        if getattr(self, "_closed", True):
            return
        bridge = getattr(self, "bridge", None)
        if bridge is not None:
            with contextlib.suppress(Exception):
                bridge.send(0.0, 0.0, 0.0)
        self._closed = True
        if bridge is not None:
            bridge.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()


def _sigterm_to_exit(signum: int, _frame: Any) -> None:
    raise SystemExit(128 + signum)
