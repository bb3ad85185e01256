"""CrowdNav's placement of pedestrians (circle and square crossing), draw for draw, for a :class:`CrowdNavTask`."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sb3_irrl.envs.task import CrowdNavTask

__all__ = ["MAX_PLACEMENT_ATTEMPTS", "sample_humans"]

#: CrowdNav redraws forever; a crowd that cannot fit raises instead.
MAX_PLACEMENT_ATTEMPTS = 10_000


def _sample_attributes(task: CrowdNavTask, rng: Any) -> tuple[float, float]:
    if task.randomize_attributes:
        v_pref = float(rng.uniform(0.5, 1.5))
        radius = float(rng.uniform(0.3, 0.5))
        return v_pref, radius
    return task.human_v_pref, task.human_radius


def sample_humans(
    task: CrowdNavTask, rng: Any, n: int, robot_start: list[float], robot_goal: list[float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    CrowdNav's ``generate_random_human_position``, draw for draw.

    :param task: the task (scenario, sizes, radii, speeds, whether attributes are randomised)
    :param rng: ``numpy.random.RandomState`` or ``Generator`` (``random``/``uniform``)
    :param n: number of pedestrians
    :param robot_start: the robot's start ``[x, y]`` (kept clear, as its goal)
    :param robot_goal: the robot's goal ``[x, y]``
    :return: ``(n, 4)`` rows ``[px, py, gx, gy]``, v_prefs ``(n,)``, radii ``(n,)``
    """
    (rx, ry), (rgx, rgy) = robot_start, robot_goal
    agents: list[tuple[float, float, float, float, float]] = [(rx, ry, rgx, rgy, task.robot_radius)]
    starts_goals: list[tuple[float, float, float, float]] = []
    v_prefs: list[float] = []
    radii: list[float] = []
    for _ in range(n):
        v_pref, radius = _sample_attributes(task, rng)
        if task.scenario == "circle_crossing":
            for attempt in range(MAX_PLACEMENT_ATTEMPTS + 1):
                if attempt == MAX_PLACEMENT_ATTEMPTS:
                    _placement_failed(task, len(starts_goals), n)
                angle = rng.random() * np.pi * 2
                px_noise = (rng.random() - 0.5) * v_pref
                py_noise = (rng.random() - 0.5) * v_pref
                px = task.circle_radius * np.cos(angle) + px_noise
                py = task.circle_radius * np.sin(angle) + py_noise
                if not any(
                    math.hypot(px - ax, py - ay) < radius + ar + task.discomfort_dist
                    or math.hypot(px - agx, py - agy) < radius + ar + task.discomfort_dist
                    for ax, ay, agx, agy, ar in agents
                ):
                    break
            gx, gy = -px, -py
        else:
            sign = -1 if rng.random() > 0.5 else 1
            for attempt in range(MAX_PLACEMENT_ATTEMPTS + 1):
                if attempt == MAX_PLACEMENT_ATTEMPTS:
                    _placement_failed(task, len(starts_goals), n)
                px = rng.random() * task.square_width * 0.5 * sign
                py = (rng.random() - 0.5) * task.square_width
                if not any(math.hypot(px - ax, py - ay) < radius + ar + task.discomfort_dist for ax, ay, _, _, ar in agents):
                    break
            for attempt in range(MAX_PLACEMENT_ATTEMPTS + 1):
                if attempt == MAX_PLACEMENT_ATTEMPTS:
                    _placement_failed(task, len(starts_goals), n)
                gx = rng.random() * task.square_width * 0.5 * -sign
                gy = (rng.random() - 0.5) * task.square_width
                if not any(
                    math.hypot(gx - agx, gy - agy) < radius + ar + task.discomfort_dist for _, _, agx, agy, ar in agents
                ):
                    break
        agents.append((px, py, gx, gy, radius))
        starts_goals.append((px, py, gx, gy))
        v_prefs.append(v_pref)
        radii.append(radius)
    return np.array(starts_goals, dtype=np.float64).reshape(n, 4), np.array(v_prefs), np.array(radii)


def _placement_failed(task: CrowdNavTask, placed: int, n: int) -> None:
    size = f"circle_radius={task.circle_radius}" if task.scenario == "circle_crossing" else f"square_width={task.square_width}"
    raise ValueError(
        f"could not place human {placed + 1} of {n} without overlap after {MAX_PLACEMENT_ATTEMPTS} draws: "
        f"the scene is too small for {n} humans ({size}); use a larger one"
    )
