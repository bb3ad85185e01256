"""CrowdNav's circle- and square-crossing scenarios as a fast gymnasium environment.

A re-implementation from the specification of CrowdNav (Chen et al. 2019, vita-epfl/CrowdNav:
``crowd_sim/envs/crowd_sim.py``), as the IRRL paper (Eq. 1, Table I) used it: same geometry, same case
sampling and seeding, same step order, same whole-step collision check, same reward, same time limit. It
reproduces CrowdNav's own per-episode outcomes (``tests/test_crowdnav_fidelity.py``) and runs several times
faster (``benchmarks/bench_env.py``).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_irrl.envs.crowd_models import ORCACrowd, SocialForceCrowd
from sb3_irrl.envs.sampling import sample_humans
from sb3_irrl.envs.task import (
    CASE_SEED_OFFSET,
    DEFAULT_HUMAN_POLICY,
    CrowdNavTask,
    HumanPolicy,
    Scenario,
    check_case,
    check_count,
    refuse_old_names,
)


def point_to_segment_distance(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Distance from the origin to each segment ``start[i] -> end[i]`` (CrowdNav's ``point_to_segment_dist``).

    :param start: segment starts, (N, 2)
    :param end: segment ends, (N, 2)
    :return: distances, (N,)
    """
    delta = end - start
    length_sq = delta[:, 0] ** 2 + delta[:, 1] ** 2
    dot = -(start[:, 0] * delta[:, 0] + start[:, 1] * delta[:, 1])
    u = np.clip(np.divide(dot, length_sq, out=np.zeros_like(dot), where=length_sq > 0), 0.0, 1.0)
    closest = start + u[:, None] * delta
    return np.sqrt(closest[:, 0] ** 2 + closest[:, 1] ** 2)


class CrowdNavEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """A holonomic robot crossing a crowd, as in CrowdNav and the IRRL paper.

    The robot starts at ``(0, -circle_radius)`` with heading +y and must reach ``(0, circle_radius)``; its heading
    never changes. Pedestrians are sampled as in CrowdNav (circle crossing: on a circle with noise, goal
    opposite; square crossing: on one side, goal on the other) and driven by ORCA or the social force model.

    **Step** (CrowdNav's order): pedestrians choose their velocities from the current state; the robot's
    action is clipped to ``|u| <= v_pref``; the distance between the robot and each pedestrian over the
    whole step (pedestrian moving at its *previous* velocity, robot at ``u``) decides collision and the
    discomfort distance; the goal test uses the robot's end position; then everyone moves.

    **Reward** (paper Eq. 1, CrowdNav's values; the rule is :meth:`CrowdNavTask.judge
    <sb3_irrl.envs.task.CrowdNavTask.judge>`): time-out 0 (checked first, as CrowdNav does), collision -0.25, goal
    +1, ``(d_min - 0.2) * 0.5 * dt`` when ``d_min < 0.2`` (= ``(d_min - 0.2) * 0.125``), else 0. Success and
    collision *terminate*; reaching ``global_time >= time_limit - 1`` (CrowdNav's test, at most 97 steps for
    25 s) *truncates* (or terminates, with ``timeout_terminates=True``).

    **Observation** (robot body frame, x = heading), a ``Dict``:

    * ``robot``: ``[goal_x, goal_y, goal_angle, vx, vy]``
    * ``humans``: ``(max_humans, 4)`` rows ``[px, py, vx, vy]``, each pedestrian's position and velocity relative
      to the robot, zero-padded
    * ``mask``: ``(max_humans,)``, 1 for real rows

    **Action**: ``[vx, vy]`` in the body frame, m/s.

    ``reset(options={"case": k})`` reproduces CrowdNav's test case ``k`` (seed ``1000 + k``; ``"phase": "val"``
    gives validation case k with seed k); ``options={"humans": array (n, 4) of [px, py, gx, gy]}`` starts from
    given pedestrians (world frame). Other resets sample from the environment's own seeded generator.

    Every parameter but ``render_mode`` is a setting of the task, :class:`~sb3_irrl.envs.task.CrowdNavTask`, and
    documented there (``human_policy``: ``"sfm"``, the default, or ``"orca"``); the environment holds its task as
    :attr:`task`, and :meth:`from_task` builds the environment of a task.

    :param render_mode: ``"rgb_array"`` or None
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        human_policy: HumanPolicy = DEFAULT_HUMAN_POLICY,
        n_humans: int = 5,
        max_humans: int | None = None,
        robot_visible: bool = True,
        randomize_attributes: bool = False,
        scenario: Scenario = "circle_crossing",
        time_step: float = 0.25,
        time_limit: float = 25.0,
        timeout_terminates: bool = False,
        circle_radius: float = 4.0,
        square_width: float = 10.0,
        robot_radius: float = 0.3,
        robot_v_pref: float = 1.0,
        human_radius: float = 0.3,
        human_v_pref: float = 1.0,
        discomfort_dist: float = 0.2,
        discomfort_penalty_factor: float = 0.5,
        success_reward: float = 1.0,
        collision_penalty: float = -0.25,
        robot_heading: float = math.pi / 2,
        human_model_kwargs: dict[str, Any] | None = None,
        render_mode: str | None = None,
        **old_names: Any,
    ) -> None:
        super().__init__()
        if old_names:
            refuse_old_names(old_names, "CrowdNavEnv")
            raise TypeError(f"CrowdNavEnv got unexpected keyword arguments {sorted(old_names)}")
        self.task = CrowdNavTask(
            human_policy=human_policy,
            n_humans=n_humans,
            max_humans=max_humans,
            robot_visible=robot_visible,
            randomize_attributes=randomize_attributes,
            scenario=scenario,
            time_step=time_step,
            time_limit=time_limit,
            timeout_terminates=timeout_terminates,
            circle_radius=circle_radius,
            square_width=square_width,
            robot_radius=robot_radius,
            robot_v_pref=robot_v_pref,
            human_radius=human_radius,
            human_v_pref=human_v_pref,
            discomfort_dist=discomfort_dist,
            discomfort_penalty_factor=discomfort_penalty_factor,
            success_reward=success_reward,
            collision_penalty=collision_penalty,
            robot_heading=robot_heading,
            human_model_kwargs=human_model_kwargs or {},
        )
        max_humans = self.task.padding
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.human_policy = human_policy
        self.n_humans = n_humans
        self.max_humans = max_humans
        self.robot_visible = robot_visible
        self.randomize_attributes = randomize_attributes
        self.scenario = scenario
        self.time_step = time_step
        self.time_limit = time_limit
        self.timeout_terminates = timeout_terminates
        self.circle_radius = circle_radius
        self.square_width = square_width
        self.robot_radius = robot_radius
        self.robot_v_pref = robot_v_pref
        self.human_radius = human_radius
        self.human_v_pref = human_v_pref
        self.discomfort_dist = discomfort_dist
        self.discomfort_penalty_factor = discomfort_penalty_factor
        self.success_reward = success_reward
        self.collision_penalty = collision_penalty
        self.robot_heading = robot_heading
        self.render_mode = render_mode
        self.crowd: ORCACrowd | SocialForceCrowd = self.task.make_human_model()

        # World -> body rotation; snap exact zeros so that a heading of pi/2 rotates without rounding noise.
        cos_h, sin_h = math.cos(robot_heading), math.sin(robot_heading)
        cos_h = 0.0 if abs(cos_h) < 1e-12 else cos_h
        sin_h = 0.0 if abs(sin_h) < 1e-12 else sin_h
        self._to_body = np.array([[cos_h, sin_h], [-sin_h, cos_h]])  # v_body = R^T v_world (row form below)
        self._cos_h, self._sin_h = cos_h, sin_h

        self.observation_space: spaces.Dict = self.task.observation_space()  # type: ignore[assignment]
        self.action_space = self.task.action_space()

        self._n = 0
        # Robot state as [x, y] lists (world frame), replaced every step and never mutated.
        self._rp = [0.0, 0.0]
        self._rv = [0.0, 0.0]
        self._rg = [0.0, 0.0]
        # Pedestrian state as lists of [x, y] rows: the hot path is cheaper on floats than on tiny arrays.
        self._hp: list[list[float]] = []
        self._hv: list[list[float]] = []
        self._hg: list[list[float]] = []
        self._radii: list[float] = []
        self.human_radii = np.zeros(0)
        self.human_v_prefs = np.zeros(0)
        self.global_time = 0.0
        self.steps = 0
        self.case: int | None = None
        self._obs_mask = np.zeros(max_humans, dtype=np.float32)
        # (robot position, pedestrian positions) per step; both are replaced, never mutated, so no copies are needed
        self.history: list[tuple[list[float], list[list[float]]]] = []
        self.outcome: str | None = None

    @classmethod
    def from_task(cls, task: CrowdNavTask, render_mode: str | None = None) -> CrowdNavEnv:
        """The simulator of ``task``."""
        return cls(**task.as_kwargs(), render_mode=render_mode)

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode; see the class docstring for ``options``."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"case", "phase", "humans", "n_humans"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; known: case, phase, humans, n_humans")
        self._rp = [0.0, -self.circle_radius]
        self._rg = [0.0, self.circle_radius]
        self._rv = [0.0, 0.0]
        n = check_count(options.get("n_humans", self.n_humans), "options['n_humans']")
        self.case = None
        if "humans" in options:
            if "case" in options:
                raise ValueError("reset options 'case' and 'humans' exclude each other")
            given = self.task.check_humans(options["humans"])
            n = given.shape[0]
            self._check_n(n)
            v_prefs = np.full(n, self.human_v_pref)
            radii = np.full(n, self.human_radius)
            self._check_overlaps(given[:, :2], radii)
            starts_goals = given
        else:
            self._check_n(n)
            if "case" in options:
                case, phase = check_case(options["case"], options.get("phase", "test"))
                self.case = case
                rng: Any = np.random.RandomState(CASE_SEED_OFFSET[phase] + case)
            else:
                rng = self.np_random
            starts_goals, v_prefs, radii = sample_humans(self.task, rng, n, self._rp, self._rg)
        self._n = n
        self._hp = starts_goals[:, :2].tolist()
        self._hg = starts_goals[:, 2:].tolist()
        self._hv = [[0.0, 0.0] for _ in range(n)]
        self._radii = radii.tolist()
        self.human_v_prefs = v_prefs
        self.human_radii = radii
        self.crowd.reset(radii, v_prefs, self.robot_radius, self.robot_visible)
        self.global_time = 0.0
        self.steps = 0
        self.outcome = None
        self._obs_mask[:] = 0.0
        self._obs_mask[:n] = 1.0
        self.history = [(self._rp, self._hp)]
        return self._observation(), {"n_humans": n}

    def _check_n(self, n: int) -> None:
        if n < 0:
            raise ValueError(f"the number of humans must be >= 0, got {n}")
        if n > self.max_humans:
            raise ValueError(f"{n} humans requested but max_humans={self.max_humans} (the observation's padding size)")

    def _check_overlaps(self, starts: np.ndarray, radii: np.ndarray) -> None:
        points = np.concatenate((starts, self.robot_position[None]), axis=0)
        all_radii = np.concatenate((radii, [self.robot_radius]))
        dist = np.sqrt(((points[:, None] - points[None]) ** 2).sum(-1))
        overlap = dist < all_radii[:, None] + all_radii[None]
        np.fill_diagonal(overlap, False)
        if overlap.any():
            i, j = (int(k) for k in np.argwhere(overlap)[0])
            who = lambda k: "the robot" if k == len(radii) else f"human {k}"  # noqa: E731
            raise ValueError(f"options['humans']: {who(i)} and {who(j)} overlap at the start (distance {dist[i, j]:.3f} m)")

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Advance one control period with the body-frame velocity ``action``."""
        if np.shape(action) != (2,):
            raise ValueError(f"action must have shape (2,) [vx, vy], got {np.shape(action)}")
        vx_b, vy_b = float(action[0]), float(action[1])
        if not (math.isfinite(vx_b) and math.isfinite(vy_b)):
            raise ValueError(f"action contains NaN or inf: {[vx_b, vy_b]}")
        if self.outcome is not None:
            raise RuntimeError("step() called after the episode ended; call reset()")
        speed = math.hypot(vx_b, vy_b)
        if speed > self.robot_v_pref:
            vx_b, vy_b = vx_b * self.robot_v_pref / speed, vy_b * self.robot_v_pref / speed
        # body -> world
        c, s = self._cos_h, self._sin_h
        ax, ay = c * vx_b - s * vy_b, s * vx_b + c * vy_b

        human_actions = self.crowd.velocities(self._hp, self._hv, self._hg, self._rp, self._rv)

        # Collision check over the whole step (CrowdNav's point_to_segment_dist; the first colliding human
        # ends the scan). Plain floats: with a handful of pedestrians numpy's per-call cost would dominate.
        dmin = math.inf
        collision = False
        rx, ry = self._rp
        dt = self.time_step
        for (hx, hy), (hvx, hvy), radius in zip(self._hp, self._hv, self._radii):
            x1, y1 = hx - rx, hy - ry
            px, py = (hvx - ax) * dt, (hvy - ay) * dt
            length_sq = px * px + py * py
            if length_sq == 0:
                distance = math.sqrt(x1 * x1 + y1 * y1)
            else:
                u = (-x1 * px - y1 * py) / length_sq
                u = 1.0 if u > 1 else (0.0 if u < 0 else u)
                cx, cy = x1 + u * px, y1 + u * py
                distance = math.sqrt(cx * cx + cy * cy)
            gap = distance - radius - self.robot_radius
            if gap < 0:
                collision = True
                break
            if gap < dmin:
                dmin = gap
        end_x, end_y = rx + ax * dt, ry + ay * dt
        goal_dx, goal_dy = end_x - self._rg[0], end_y - self._rg[1]
        reaching_goal = math.sqrt(goal_dx * goal_dx + goal_dy * goal_dy) < self.robot_radius

        reward, self.outcome = self.task.judge(self.global_time, collision, reaching_goal, dmin)
        terminated, truncated = self.task.ends(self.outcome)

        self._rp = [end_x, end_y]
        self._rv = [ax, ay]
        self._hp = [[x + vx * dt, y + vy * dt] for (x, y), (vx, vy) in zip(self._hp, human_actions)]
        self._hv = human_actions
        self.global_time += self.time_step
        self.steps += 1
        self.history.append((self._rp, self._hp))

        info: dict[str, Any] = {
            "is_success": self.outcome == "success",
            "collision": self.outcome == "collision",
            "timeout": self.outcome == "timeout",
            "min_dist": dmin,
        }
        if self.outcome is not None:
            info["nav_time"] = self.global_time
            info["outcome"] = self.outcome
        return self._observation(), float(reward), terminated, truncated, info

    def _observation(self) -> dict[str, np.ndarray]:
        c, s = self._cos_h, self._sin_h
        (rx, ry), (vx, vy) = self._rp, self._rv
        gx, gy = self._rg[0] - rx, self._rg[1] - ry
        goal_x, goal_y = c * gx + s * gy, -s * gx + c * gy
        robot = np.array([goal_x, goal_y, math.atan2(goal_y, goal_x), c * vx + s * vy, -s * vx + c * vy], dtype=np.float32)
        humans = np.zeros((self.max_humans, 4), dtype=np.float32)
        if self._n:
            rows = []
            for (hx, hy), (hvx, hvy) in zip(self._hp, self._hv):
                dx, dy, dvx, dvy = hx - rx, hy - ry, hvx - vx, hvy - vy
                rows.append((c * dx + s * dy, -s * dx + c * dy, c * dvx + s * dvy, -s * dvx + c * dvy))
            humans[: self._n] = rows
        return {"robot": robot, "humans": humans, "mask": self._obs_mask.copy()}

    # ------------------------------------------------------------------ state as arrays
    @property
    def robot_position(self) -> np.ndarray:
        """The robot's position in the world frame, (2,)."""
        return np.array(self._rp)

    @robot_position.setter
    def robot_position(self, value: np.ndarray) -> None:
        self._rp = [float(value[0]), float(value[1])]

    @property
    def robot_velocity(self) -> np.ndarray:
        """The robot's velocity (its last executed action) in the world frame, (2,)."""
        return np.array(self._rv)

    @property
    def robot_goal(self) -> np.ndarray:
        """The robot's goal in the world frame, (2,)."""
        return np.array(self._rg)

    @property
    def human_positions(self) -> np.ndarray:
        """Pedestrian positions in the world frame, (N, 2)."""
        return np.array(self._hp, dtype=np.float64).reshape(self._n, 2)

    @property
    def human_velocities(self) -> np.ndarray:
        """Pedestrian velocities in the world frame, (N, 2)."""
        return np.array(self._hv, dtype=np.float64).reshape(self._n, 2)

    @property
    def human_goals(self) -> np.ndarray:
        """Pedestrian goals in the world frame, (N, 2)."""
        return np.array(self._hg, dtype=np.float64).reshape(self._n, 2)

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """An RGB frame of the current scene (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; use CrowdNavEnv(render_mode='rgb_array')")
            return None
        from sb3_irrl.envs.rendering import render_frame

        return render_frame(self)

    def plot_trajectory(self, path: str | None = None, title: str | None = None) -> Any:
        """Plot the episode so far (robot black, each pedestrian its own colour); save to ``path`` if given."""
        from sb3_irrl.envs.rendering import plot_trajectory

        return plot_trajectory(self, path=path, title=title)

    def save_animation(self, path: str, fps: int | None = None) -> str:
        """Write the episode so far as an animation (``.gif``, or ``.mp4`` where ffmpeg exists)."""
        from sb3_irrl.envs.rendering import save_animation

        return save_animation(self, path, fps=fps or self.metadata["render_fps"])
