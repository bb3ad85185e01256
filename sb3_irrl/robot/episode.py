"""Success, collision, timeout and reward of a step in physical space, decided as the simulator decides them.

:func:`judge_step` measures the step (collision over the whole step: the distance from the robot to each pedestrian
along their relative motion during the step, CrowdNav's ``point_to_segment_dist``, imported from the simulator;
the goal: ``|p_end - goal| < robot_radius``) and applies the task's own rule,
:meth:`CrowdNavTask.judge <sb3_irrl.envs.task.CrowdNavTask.judge>`, the one the simulator applies.

The relative motion uses the measured start and end positions of both the robot and each pedestrian (virtual
pedestrians move straight at their chosen velocity; a detected person's position at the two ends comes from
its track), where the simulator uses the pedestrian's previous velocity: in physical space the real motion is
known, the simulator's shortcut is not needed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sb3_irrl.envs.crowd_nav import CrowdNavEnv, point_to_segment_distance
from sb3_irrl.envs.task import CrowdNavTask

__all__ = ["StepJudgement", "judge_step"]


@dataclass
class StepJudgement:
    """Outcome of one step.

    :param reward: the paper's Eq. 1
    :param terminated: success or collision
    :param truncated: time limit
    :param outcome: ``"success"``, ``"collision"``, ``"timeout"`` or None
    :param min_dist: smallest gap (surface to surface) to any pedestrian during the step, m (inf when none)
    :param collided_with: index of the pedestrian hit (into the arrays given), or None
    """

    reward: float
    terminated: bool
    truncated: bool
    outcome: str | None
    min_dist: float
    collided_with: int | None


def judge_step(
    task: CrowdNavTask | CrowdNavEnv,
    global_time: float,
    rel_start: np.ndarray,
    rel_end: np.ndarray,
    radii: np.ndarray,
    robot_end: np.ndarray,
    goal: np.ndarray,
) -> StepJudgement:
    """Judge one step with the simulator's rules.

    :param task: the task (or a :class:`CrowdNavEnv`, whose task is used)
    :param global_time: episode time at the *start* of the step (``steps * time_step``)
    :param rel_start: (M, 2) pedestrian positions relative to the robot at the start of the step (map axes)
    :param rel_end: (M, 2) the same at the end of the step
    :param radii: (M,) pedestrian radii
    :param robot_end: the robot's map position at the end of the step
    :param goal: the goal's map position
    :return: the judgement
    """
    if isinstance(task, CrowdNavEnv):
        task = task.task
    rel_start = np.asarray(rel_start, dtype=np.float64).reshape(-1, 2)
    rel_end = np.asarray(rel_end, dtype=np.float64).reshape(-1, 2)
    radii = np.asarray(radii, dtype=np.float64).reshape(-1)
    if not (len(rel_start) == len(rel_end) == len(radii)):
        raise ValueError(
            f"rel_start, rel_end and radii must have equal lengths, got {len(rel_start)}, {len(rel_end)}, {len(radii)}"
        )
    dmin = math.inf
    collided: int | None = None
    if len(radii):
        gaps = point_to_segment_distance(rel_start, rel_end) - radii - task.robot_radius
        hits = np.flatnonzero(gaps < 0)
        if len(hits):
            collided = int(hits[0])
            dmin = float(gaps[:collided].min()) if collided else math.inf
        else:
            dmin = float(gaps.min())
    reaching_goal = math.hypot(float(robot_end[0] - goal[0]), float(robot_end[1] - goal[1])) < task.robot_radius
    reward, outcome = task.judge(global_time, collided is not None, reaching_goal, dmin)
    terminated, truncated = task.ends(outcome)
    return StepJudgement(float(reward), terminated, truncated, outcome, dmin, collided)
