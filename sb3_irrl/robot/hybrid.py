"""Hybrid pedestrians: virtual ones simulated in the map frame, merged with detected people.

No ROS here (plain numpy), so everything is testable without rclpy:

* :class:`ShuttleFrame`: the circle-crossing frame of one episode (start ``(0, -R)``, goal ``(0, R)``) in the map.
* :class:`VirtualCrowd`: pedestrians sampled exactly as :class:`~sb3_irrl.envs.CrowdNavEnv` samples its crowd
  (same code: a private ``CrowdNavEnv`` of the task draws them), placed in the map through the episode's frame, then moved
  by the simulator's own models (:class:`~sb3_irrl.envs.SocialForceCrowd`, :class:`~sb3_irrl.envs.ORCACrowd`)
  around the *real* robot. Both models are rotation invariant, so they run in the map frame directly.
* :class:`DetectionTracker`: DR-SPAAM gives positions only; a nearest-neighbour tracker with a gate gives each
  person a velocity (smoothed finite differences) and an id (for the whole-step collision check). A tracker's own
  ids and velocities, where it gives them, are used as they are (:meth:`DetectionTracker.update_tracks`).
* :func:`merge_humans`: one observation block from both sources, nearest ``max_humans`` kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sb3_irrl.envs.crowd_models import ORCACrowd, SocialForceCrowd
from sb3_irrl.envs.crowd_nav import CrowdNavEnv
from sb3_irrl.envs.task import DEFAULT_HUMAN_POLICY, CrowdNavTask, HumanPolicy, check_human_policy
from sb3_irrl.robot.geometry import laser_to_map, quaternion_from_yaw, rotation, wrap_angle, yaw_from_quaternion

__all__ = [
    "DetectionTracker",
    "ShuttleFrame",
    "VirtualCrowd",
    "laser_to_map",
    "merge_humans",
    "quaternion_from_yaw",
    "rotation",
    "wrap_angle",
    "yaw_from_quaternion",
]


@dataclass(frozen=True)
class ShuttleFrame:
    """The circle-crossing frame of an episode: local ``(0, -R)`` is ``start``, ``(0, R)`` is ``goal`` (map frame).

    :param start: start point in the map frame
    :param goal: goal point in the map frame
    """

    start: tuple[float, float]
    goal: tuple[float, float]

    @property
    def radius(self) -> float:
        """Half the start-goal distance (the simulator's ``circle_radius``)."""
        return 0.5 * math.dist(self.start, self.goal)

    @property
    def center(self) -> np.ndarray:
        return 0.5 * (np.asarray(self.start, dtype=np.float64) + np.asarray(self.goal, dtype=np.float64))

    @property
    def heading(self) -> float:
        """Map-frame direction from start to goal (the local +y axis), radians."""
        return math.atan2(self.goal[1] - self.start[1], self.goal[0] - self.start[0])

    def _local_to_map(self) -> np.ndarray:
        # local +y -> map direction `heading`; local +x -> heading - pi/2
        return rotation(self.heading - math.pi / 2)

    def points_to_map(self, points: np.ndarray) -> np.ndarray:
        """Local points (N, 2) -> map frame."""
        return np.asarray(points, dtype=np.float64).reshape(-1, 2) @ self._local_to_map().T + self.center

    def points_to_local(self, points: np.ndarray) -> np.ndarray:
        """Map points (N, 2) -> local frame."""
        return (np.asarray(points, dtype=np.float64).reshape(-1, 2) - self.center) @ self._local_to_map()


class VirtualCrowd:
    """Virtual pedestrians in the map frame around the real robot.

    :param n_humans: number of virtual pedestrians (0 = none)
    :param human_policy: ``"sfm"`` or ``"orca"``
    :param cooperative: the pedestrians see and avoid the robot (CrowdNav's ``robot_visible``)
    :param randomize_attributes: v_pref U(0.5, 1.5), radius U(0.3, 0.5) per pedestrian
    :param task: the simulator's task (radii, v_pref, time step, scenario, model arguments); default
        :class:`~sb3_irrl.envs.task.CrowdNavTask`'s defaults
    """

    def __init__(
        self,
        n_humans: int,
        human_policy: HumanPolicy = DEFAULT_HUMAN_POLICY,
        cooperative: bool = False,
        randomize_attributes: bool = False,
        task: CrowdNavTask | None = None,
    ) -> None:
        if n_humans < 0:
            raise ValueError(f"n_humans must be >= 0, got {n_humans}")
        self.n_humans = n_humans
        self.human_policy = check_human_policy(human_policy)
        self.cooperative = cooperative
        self.randomize_attributes = randomize_attributes
        #: the task of the virtual crowd: the simulator's, with this crowd's size, model and visibility
        self.task = (task or CrowdNavTask()).replace(
            n_humans=n_humans,
            max_humans=n_humans,
            human_policy=human_policy,
            robot_visible=cooperative,
            randomize_attributes=randomize_attributes,
        )
        self.time_step = self.task.time_step
        self.robot_radius = self.task.robot_radius
        self.positions = np.zeros((0, 2))
        self.velocities = np.zeros((0, 2))
        self.goals = np.zeros((0, 2))
        self.radii = np.zeros(0)
        self.v_prefs = np.zeros(0)
        self.previous_positions = np.zeros((0, 2))
        self.frame: ShuttleFrame | None = None
        self._model: ORCACrowd | SocialForceCrowd | None = None

    def clear(self) -> None:
        """Remove every virtual pedestrian (between episodes)."""
        self.positions = self.velocities = self.goals = self.previous_positions = np.zeros((0, 2))
        self.radii = self.v_prefs = np.zeros(0)
        self._model = None

    @property
    def count(self) -> int:
        """Virtual pedestrians present now."""
        return len(self.positions)

    def reset(self, frame: ShuttleFrame, seed: int | None = None, case: int | None = None) -> None:
        """Sample a new crowd for the episode ``frame`` (CrowdNav's circle crossing with ``circle_radius = R``).

        :param frame: the episode's start and goal
        :param seed: seed of the sampling (ignored when ``case`` is given)
        :param case: CrowdNav test case ``k`` (seed ``1000 + k``), for reproducible evaluations
        """
        self.frame = frame
        if self.n_humans == 0:
            self.clear()
            return
        sampler = CrowdNavEnv.from_task(self.task.replace(circle_radius=frame.radius))
        options = {"case": case} if case is not None else None
        sampler.reset(seed=seed, options=options)
        self.positions = frame.points_to_map(sampler.human_positions)
        self.goals = frame.points_to_map(sampler.human_goals)
        self.velocities = np.zeros((self.n_humans, 2))
        self.previous_positions = self.positions.copy()
        self.radii = sampler.human_radii.copy()
        self.v_prefs = sampler.human_v_prefs.copy()
        self._model = self.task.make_human_model()
        self._model.reset(self.radii, self.v_prefs, self.robot_radius, self.cooperative)

    def choose_velocities(self, robot_position: np.ndarray, robot_velocity: np.ndarray) -> np.ndarray:
        """The pedestrians' velocities for the coming step, from the current state (the simulator's order).

        :param robot_position: the robot's map position
        :param robot_velocity: the robot's map velocity
        :return: (N, 2) velocities, also stored
        """
        if self._model is None or self.count == 0:
            return self.velocities
        new = self._model.velocities(
            self.positions.tolist(),
            self.velocities.tolist(),
            self.goals.tolist(),
            [float(robot_position[0]), float(robot_position[1])],
            [float(robot_velocity[0]), float(robot_velocity[1])],
        )
        self.velocities = np.asarray(new, dtype=np.float64).reshape(self.count, 2)
        return self.velocities

    def advance(self, duration: float | None = None) -> None:
        """Move every pedestrian at its chosen velocity for ``duration`` (default: one time step)."""
        self.previous_positions = self.positions.copy()
        self.positions = self.positions + self.velocities * (self.time_step if duration is None else duration)


class DetectionTracker:
    """Nearest-neighbour tracking of detected people (positions only in, positions + velocities + ids out).

    :param gate: a detection farther than this from every live track starts a new track, m
    :param timeout: a track unseen for this long is dropped, s
    :param smoothing: exponential smoothing of the velocity (1 = the raw finite difference)
    :param max_speed: velocity estimates are clipped to this speed, m/s
    """

    def __init__(self, gate: float = 1.0, timeout: float = 0.5, smoothing: float = 0.5, max_speed: float = 3.0) -> None:
        self.gate = gate
        self.timeout = timeout
        self.smoothing = smoothing
        self.max_speed = max_speed
        self._next_id = 0
        self.ids: list[int] = []
        self.positions = np.zeros((0, 2))
        self.velocities = np.zeros((0, 2))
        self.last_seen = np.zeros(0)

    def reset(self) -> None:
        """Forget every track."""
        self.ids = []
        self.positions = np.zeros((0, 2))
        self.velocities = np.zeros((0, 2))
        self.last_seen = np.zeros(0)

    def update(self, points: np.ndarray, t: float) -> None:
        """Associate a frame of detections (map frame, (N, 2)) received at time ``t`` with the tracks."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        alive = t - self.last_seen <= self.timeout
        ids = [i for i, a in zip(self.ids, alive) if a]
        positions, velocities, last_seen = self.positions[alive], self.velocities[alive], self.last_seen[alive]
        n_tracks, n_points = len(ids), len(points)
        assigned_track = np.full(n_points, -1)
        if n_tracks and n_points:
            dist = np.sqrt(((positions[:, None, :] - points[None, :, :]) ** 2).sum(-1))
            order = np.argsort(dist, axis=None)
            used_t, used_p = set(), set()
            for flat in order.tolist():
                ti, pi = divmod(flat, n_points)
                if dist[ti, pi] > self.gate:
                    break
                if ti in used_t or pi in used_p:
                    continue
                used_t.add(ti)
                used_p.add(pi)
                assigned_track[pi] = ti
        new_ids: list[int] = []
        new_pos, new_vel, new_seen = [], [], []
        matched = set()
        for pi in range(n_points):
            ti = int(assigned_track[pi])
            if ti >= 0:
                matched.add(ti)
                dt = t - last_seen[ti]
                velocity = velocities[ti]
                if dt > 1e-6:
                    raw = (points[pi] - positions[ti]) / dt
                    velocity = self.smoothing * raw + (1.0 - self.smoothing) * velocities[ti]
                    speed = float(np.hypot(*velocity))
                    if speed > self.max_speed:
                        velocity = velocity * (self.max_speed / speed)
                new_ids.append(ids[ti])
                new_vel.append(velocity)
            else:
                new_ids.append(self._next_id)
                self._next_id += 1
                new_vel.append(np.zeros(2))
            new_pos.append(points[pi])
            new_seen.append(t)
        # tracks not seen in this frame survive until their timeout (a missed detection is common)
        for ti in range(n_tracks):
            if ti not in matched:
                new_ids.append(ids[ti])
                new_pos.append(positions[ti])
                new_vel.append(velocities[ti])
                new_seen.append(last_seen[ti])
        self.ids = new_ids
        self.positions = np.array(new_pos, dtype=np.float64).reshape(-1, 2)
        self.velocities = np.array(new_vel, dtype=np.float64).reshape(-1, 2)
        self.last_seen = np.array(new_seen, dtype=np.float64)

    def update_tracks(self, ids: list[int], points: np.ndarray, velocities: np.ndarray | None, t: float) -> None:
        """A frame of people tracked elsewhere (map frame): ids as given; velocities as given, or (None) smoothed
        differences of each id's positions. Tracks absent from the frame survive until their timeout.

        :param ids: one integer id per row
        :param points: (N, 2) positions
        :param velocities: (N, 2) velocities, or None
        :param t: receipt time
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if len(ids) != len(points) or (velocities is not None and len(velocities) != len(points)):
            raise ValueError(f"{len(ids)} ids, {len(points)} positions and velocities of another length")
        alive = t - self.last_seen <= self.timeout
        previous = {i: k for k, (i, a) in enumerate(zip(self.ids, alive)) if a}
        new_ids, new_pos, new_vel, new_seen = [], [], [], []
        for row, track_id in enumerate(ids):
            k = previous.pop(int(track_id), None)
            if velocities is not None:
                velocity = np.asarray(velocities[row], dtype=np.float64)
            elif k is not None and t - self.last_seen[k] > 1e-6:
                raw = (points[row] - self.positions[k]) / (t - self.last_seen[k])
                velocity = self.smoothing * raw + (1.0 - self.smoothing) * self.velocities[k]
            else:
                velocity = np.zeros(2) if k is None else self.velocities[k]
            speed = float(np.hypot(*velocity))
            if speed > self.max_speed:
                velocity = velocity * (self.max_speed / speed)
            new_ids.append(int(track_id))
            new_pos.append(points[row])
            new_vel.append(velocity)
            new_seen.append(t)
        for track_id, k in previous.items():
            new_ids.append(track_id)
            new_pos.append(self.positions[k])
            new_vel.append(self.velocities[k])
            new_seen.append(self.last_seen[k])
        self.ids = new_ids
        self.positions = np.array(new_pos, dtype=np.float64).reshape(-1, 2)
        self.velocities = np.array(new_vel, dtype=np.float64).reshape(-1, 2)
        self.last_seen = np.array(new_seen, dtype=np.float64)

    def current(self, t: float) -> tuple[list[int], np.ndarray, np.ndarray]:
        """Live tracks at time ``t``: ids, positions (N, 2), velocities (N, 2)."""
        alive = t - self.last_seen <= self.timeout
        return [i for i, a in zip(self.ids, alive) if a], self.positions[alive], self.velocities[alive]


def merge_humans(
    robot_position: np.ndarray,
    robot_yaw: float,
    robot_velocity: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    max_humans: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The observation's ``humans`` block and ``mask`` from pedestrians in the map frame.

    Rows are ``[px, py, vx, vy]`` = position and velocity relative to the robot (``p_h - p_r``, ``v_h - v_r``)
    rotated into the body frame (x = the robot's heading), nearest first; the nearest ``max_humans`` are kept.

    :param robot_position: map position of the robot, (2,)
    :param robot_yaw: the robot's heading in the map frame
    :param robot_velocity: map velocity of the robot, (2,)
    :param positions: (M, 2) pedestrian positions (virtual and detected together)
    :param velocities: (M, 2) their velocities
    :param max_humans: padding size
    :return: ``humans`` (max_humans, 4) float32, ``mask`` (max_humans,) float32, ``kept`` indices into the M rows
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    velocities = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
    humans = np.zeros((max_humans, 4), dtype=np.float32)
    mask = np.zeros(max_humans, dtype=np.float32)
    if len(positions) == 0 or max_humans == 0:
        return humans, mask, np.zeros(0, dtype=np.int64)
    rel_p = positions - np.asarray(robot_position, dtype=np.float64)
    rel_v = velocities - np.asarray(robot_velocity, dtype=np.float64)
    kept = np.argsort(np.hypot(rel_p[:, 0], rel_p[:, 1]), kind="stable")[:max_humans]
    to_body = rotation(robot_yaw)  # v_body = R^T v_map, row form: v_map @ R
    n = len(kept)
    humans[:n, :2] = rel_p[kept] @ to_body
    humans[:n, 2:] = rel_v[kept] @ to_body
    mask[:n] = 1.0
    return humans, mask, kept
