"""The crowd-navigation task, defined once: constants, spaces, the pedestrian model and the outcome/reward rule.

:class:`CrowdNavTask` is a frozen record of everything that defines the task of the IRRL paper (CrowdNav's
values by default). The simulator (:class:`~sb3_irrl.envs.CrowdNavEnv`), the robot environment
(:class:`~sb3_irrl.robot.ros_env.RosCrowdNavEnv`) and its virtual pedestrians
(:class:`~sb3_irrl.robot.hybrid.VirtualCrowd`) all take one, so that a model trained in simulation meets the
same spaces, time step and rewards on the robot.

The pedestrian model has one name, ``human_policy`` (:data:`HUMAN_POLICIES`, default
:data:`DEFAULT_HUMAN_POLICY`), checked in one place (:func:`check_human_policy`); the spellings of earlier
versions are refused with a message naming it (:func:`refuse_old_names`).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np
from gymnasium import spaces

from sb3_irrl.envs.crowd_models import ORCACrowd, SocialForceCrowd

__all__ = [
    "CASE_CAPACITY",
    "CASE_SEED_OFFSET",
    "DEFAULT_HUMAN_POLICY",
    "HUMAN_POLICIES",
    "HUMAN_POLICY_LABELS",
    "OLD_HUMAN_POLICY_NAMES",
    "SCENARIOS",
    "CrowdNavTask",
    "HumanPolicy",
    "Outcome",
    "Scenario",
    "add_human_policy_option",
    "check_human_policy",
    "refuse_old_names",
]

#: The pedestrian models: ``"sfm"`` (Helbing & Molnar social force) and ``"orca"`` (RVO2).
HumanPolicy = Literal["sfm", "orca"]
HUMAN_POLICIES: tuple[str, ...] = get_args(HumanPolicy)
#: The one default pedestrian model, everywhere (API, command line, configs).
DEFAULT_HUMAN_POLICY: HumanPolicy = "sfm"
#: Pedestrian model -> its label in tables ("scenario" columns).
HUMAN_POLICY_LABELS: dict[str, str] = {"sfm": "SFM pedestrians", "orca": "ORCA pedestrians"}
#: Names the pedestrian model had in earlier versions (keyword arguments, config keys, command-line options).
OLD_HUMAN_POLICY_NAMES: tuple[str, ...] = ("pedestrians", "crowd", "crowds", "pedestrian_model")

Scenario = Literal["circle_crossing", "square_crossing"]
SCENARIOS: tuple[str, ...] = get_args(Scenario)
#: How an episode ends.
Outcome = Literal["success", "collision", "timeout"]

#: CrowdNav's seed offsets per phase (crowd_sim.py ``counter_offset`` with case_capacity val = test = 1000).
CASE_SEED_OFFSET: dict[str, int] = {"val": 0, "test": 1000, "train": 2000}
#: The number of cases of each phase (CrowdNav's ``case_capacity``): case k of a phase has the seed
#: ``CASE_SEED_OFFSET[phase] + k``, so a larger k would replay a case of the next phase.
CASE_CAPACITY: dict[str, int] = {"val": 1000, "test": 1000, "train": 2**32 - 1 - 2000}


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def check_count(value: object, name: str, low: int = 0) -> int:
    """
    An integer setting (a number of pedestrians), checked.

    :param value: the given value
    :param name: its name, for the message
    :param low: the smallest valid value
    :return: ``value`` as an int
    :raises ValueError: for a non-integer (``2.5``, ``True``, ``"3"``) or a value below ``low``
    """
    if not _is_int(value) or int(value) < low:  # type: ignore[call-overload]
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)  # type: ignore[call-overload]


def check_case(case: object, phase: object) -> tuple[int, str]:
    """
    A reset's ``options["case"]`` and ``options["phase"]``, checked.

    :param case: the case index within the phase
    :param phase: ``"val"``, ``"test"`` or ``"train"``
    :return: ``(case, phase)``
    :raises ValueError: for an unknown phase, or a case that is not an integer in ``[0, CASE_CAPACITY[phase])``
    """
    if phase not in CASE_SEED_OFFSET:
        raise ValueError(f"options['phase'] must be one of {sorted(CASE_SEED_OFFSET)}, got {phase!r}")
    capacity = CASE_CAPACITY[phase]  # type: ignore[index]
    if not _is_int(case) or not 0 <= int(case) < capacity:  # type: ignore[call-overload]
        raise ValueError(f"options['case'] must be an integer in [0, {capacity - 1}] for phase {phase!r}, got {case!r}")
    return int(case), phase  # type: ignore[call-overload, return-value]


def check_human_policy(value: object) -> HumanPolicy:
    """
    The pedestrian model ``value``, checked.

    :param value: ``"sfm"`` or ``"orca"``
    :return: ``value``
    :raises ValueError: for any other value
    """
    if value not in HUMAN_POLICIES:
        raise ValueError(f"unknown human_policy {value!r}: use one of {', '.join(map(repr, HUMAN_POLICIES))}")
    return value  # type: ignore[return-value]


def refuse_old_names(names: Mapping[str, Any] | set[str] | list[str], where: str = "") -> None:
    """
    Refuse the old names of the pedestrian model among ``names`` (keyword arguments or config keys).

    :param names: the given names (a mapping's keys are used)
    :param where: what was given, for the message (e.g. ``"RunSpec"``)
    :raises ValueError: naming ``human_policy``
    """
    old = sorted(name for name in names if name in OLD_HUMAN_POLICY_NAMES)
    if old:
        place = f" of {where}" if where else ""
        raise ValueError(f"{', '.join(map(repr, old))}{place}: the pedestrian model is called 'human_policy' now")


class _OldOption(argparse.Action):
    def __call__(self, parser: argparse.ArgumentParser, namespace: Any, values: Any, option_string: str | None = None) -> None:
        parser.error(f"{option_string} is called --human-policy now")


def add_human_policy_option(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup, *, many: bool = False, default: Any = DEFAULT_HUMAN_POLICY
) -> None:
    """
    Add ``--human-policy`` (the pedestrian model) to a command line; the old options are refused, naming it.

    :param parser: the parser (or argument group)
    :param many: accept several models (``nargs="+"``)
    :param default: the default value (a list when ``many``)
    """
    help_text = f"pedestrian model(s) (default: {default})" if many else f"pedestrian model (default: {default})"
    parser.add_argument(
        "--human-policy", nargs="+" if many else None, choices=list(HUMAN_POLICIES), default=default, help=help_text
    )
    parser.add_argument(
        *(f"--{name.replace('_', '-')}" for name in OLD_HUMAN_POLICY_NAMES),
        nargs="*",
        action=_OldOption,
        help=argparse.SUPPRESS,
    )


@dataclass(frozen=True)
class CrowdNavTask:
    """
    The task: a holonomic robot crossing a crowd to its goal (CrowdNav's settings by default).

    **Outcome and reward** (paper Eq. 1, CrowdNav's values, :meth:`judge`): the time limit is checked first
    (``global_time >= time_limit - 1``: reward 0, truncated, or terminated with ``timeout_terminates``), then
    collision (``collision_penalty``, terminated), then the goal (``success_reward``, terminated), then the
    discomfort penalty ``(d_min - discomfort_dist) * discomfort_penalty_factor * time_step`` when
    ``d_min < discomfort_dist``, else 0.

    :param human_policy: pedestrian model, ``"sfm"`` (social force) or ``"orca"`` (RVO2)
    :param n_humans: number of pedestrians
    :param max_humans: padding size of the observation (default: ``n_humans``)
    :param robot_visible: pedestrians react to the robot (the paper's setting) if True
    :param randomize_attributes: sample each pedestrian's v_pref U(0.5, 1.5) and radius U(0.3, 0.5)
    :param scenario: ``"circle_crossing"`` or ``"square_crossing"``
    :param time_step: control period, s
    :param time_limit: episode time limit, s (CrowdNav ends at ``global_time >= time_limit - 1``)
    :param timeout_terminates: report a time-out as ``terminated`` (CrowdNav's own ``done``, which its trainers
        do not bootstrap past: a robot that stalls is worth 0) instead of ``truncated`` (the default: the time
        limit is not part of the task, so value learning bootstraps through it)
    :param circle_radius: circle radius, m
    :param square_width: square side for square crossing, m
    :param robot_radius: m
    :param robot_v_pref: robot preferred (and maximum) speed, m/s
    :param human_radius: m
    :param human_v_pref: m/s
    :param discomfort_dist: m
    :param discomfort_penalty_factor: CrowdNav's factor (0.5)
    :param success_reward: reward for reaching the goal
    :param collision_penalty: reward for a collision
    :param robot_heading: the robot's fixed heading in the world frame, radians
    :param human_model_kwargs: extra arguments of the pedestrian model (:class:`~sb3_irrl.envs.ORCACrowd` or
        :class:`~sb3_irrl.envs.SocialForceCrowd`)
    """

    human_policy: HumanPolicy = DEFAULT_HUMAN_POLICY
    n_humans: int = 5
    max_humans: int | None = None
    robot_visible: bool = True
    randomize_attributes: bool = False
    scenario: Scenario = "circle_crossing"
    time_step: float = 0.25
    time_limit: float = 25.0
    timeout_terminates: bool = False
    circle_radius: float = 4.0
    square_width: float = 10.0
    robot_radius: float = 0.3
    robot_v_pref: float = 1.0
    human_radius: float = 0.3
    human_v_pref: float = 1.0
    discomfort_dist: float = 0.2
    discomfort_penalty_factor: float = 0.5
    success_reward: float = 1.0
    collision_penalty: float = -0.25
    robot_heading: float = math.pi / 2
    human_model_kwargs: Mapping[str, Any] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        check_human_policy(self.human_policy)
        if self.scenario not in SCENARIOS:
            raise ValueError(f"scenario must be 'circle_crossing' or 'square_crossing', got {self.scenario!r}")
        object.__setattr__(self, "n_humans", check_count(self.n_humans, "n_humans"))
        if self.max_humans is None:
            object.__setattr__(self, "max_humans", self.n_humans)
        else:
            object.__setattr__(self, "max_humans", check_count(self.max_humans, "max_humans"))
            if self.n_humans > self.max_humans:  # type: ignore[operator]
                raise ValueError(
                    f"n_humans={self.n_humans} is more than max_humans={self.max_humans}, the observation's padding size"
                )
        if not (math.isfinite(self.time_step) and self.time_step > 0):
            raise ValueError(f"time_step must be a finite number of seconds > 0, got {self.time_step}")
        # an episode ends at global_time >= time_limit - 1 (CrowdNav's rule): the limit must be finite and leave
        # at least one step
        if not (math.isfinite(self.time_limit) and self.time_limit > 1):
            raise ValueError(
                f"time_limit must be a finite number of seconds > 1 (an episode times out at time_limit - 1), "
                f"got {self.time_limit}"
            )
        object.__setattr__(self, "human_model_kwargs", dict(self.human_model_kwargs or {}))

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any] | None = None, **overrides: Any) -> CrowdNavTask:
        """
        A task from :class:`~sb3_irrl.envs.CrowdNavEnv` keyword arguments (e.g. a robot config's ``sim_env``).

        :param kwargs: the settings; old names of the pedestrian model are refused, unknown keys raise
        :param overrides: settings replacing those of ``kwargs``
        """
        given = {**(kwargs or {}), **overrides}
        refuse_old_names(given, "the task settings")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(given) - known)
        if unknown:
            raise ValueError(f"unknown task settings {unknown}; known: {sorted(known)}")
        return cls(**given)

    def replace(self, **changes: Any) -> CrowdNavTask:
        """A copy with ``changes`` (``max_humans`` follows ``n_humans`` unless given)."""
        if "n_humans" in changes and "max_humans" not in changes:
            changes["max_humans"] = max(changes["n_humans"], self.max_humans or 0)
        return dataclasses.replace(self, **changes)

    def as_kwargs(self) -> dict[str, Any]:
        """The settings as :class:`~sb3_irrl.envs.CrowdNavEnv` keyword arguments (a fresh dict)."""
        kwargs = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        kwargs["human_model_kwargs"] = dict(self.human_model_kwargs)
        return kwargs

    @property
    def padding(self) -> int:
        """The observation's number of pedestrian rows (``max_humans``)."""
        assert self.max_humans is not None
        return self.max_humans

    # ------------------------------------------------------------------ spaces
    def observation_space(self) -> spaces.Dict:
        """``Dict(robot (5,), humans (max_humans, 4), mask (max_humans,))`` in the robot's body frame."""
        limit = 2.0 * max(self.circle_radius, self.square_width) + 10.0
        v = self.robot_v_pref
        return spaces.Dict(
            {
                "robot": spaces.Box(
                    low=np.array([-limit, -limit, -math.pi, -v, -v], dtype=np.float32),
                    high=np.array([limit, limit, math.pi, v, v], dtype=np.float32),
                    dtype=np.float32,
                ),
                "humans": spaces.Box(low=-limit, high=limit, shape=(self.padding, 4), dtype=np.float32),
                "mask": spaces.Box(low=0.0, high=1.0, shape=(self.padding,), dtype=np.float32),
            }
        )

    @property
    def arena_limit(self) -> float:
        """Largest ``|x|`` or ``|y|`` of a pedestrian's start or goal, m: every relative position then stays
        within the observation space's bound (twice this)."""
        return max(self.circle_radius, self.square_width) + 5.0

    def check_humans(self, humans: object) -> np.ndarray:
        """
        A reset's ``options["humans"]`` rows ``[px, py, gx, gy]``, checked.

        :param humans: ``(n, 4)`` start and goal positions in the world frame, m
        :return: them as a float64 array
        :raises ValueError: for another shape, NaN/inf, or a coordinate outside ``[-arena_limit, arena_limit]``
        """
        given = np.asarray(humans, dtype=np.float64)
        if given.ndim != 2 or given.shape[1] != 4:
            raise ValueError(f"options['humans'] must have shape (n, 4) rows [px, py, gx, gy], got {given.shape}")
        if not np.all(np.isfinite(given)):
            raise ValueError("options['humans'] contains NaN or inf")
        limit = self.arena_limit
        if given.size and np.abs(given).max() > limit:
            row = int(np.argmax(np.abs(given).max(axis=1)))
            raise ValueError(
                f"options['humans']: every start and goal coordinate must lie in [-{limit:g}, {limit:g}] m (the "
                f"observation space covers relative positions up to {2 * limit:g} m), got row {row}: {given[row].tolist()}"
            )
        return given

    def action_space(self) -> spaces.Box:
        """The body-frame velocity command ``[vx, vy]``, m/s, within ``[-robot_v_pref, robot_v_pref]``."""
        return spaces.Box(low=-self.robot_v_pref, high=self.robot_v_pref, shape=(2,), dtype=np.float32)

    # ------------------------------------------------------------------ pedestrians
    def make_human_model(self) -> ORCACrowd | SocialForceCrowd:
        """A fresh pedestrian model (:attr:`human_policy`, :attr:`human_model_kwargs`) stepping at :attr:`time_step`."""
        if self.human_policy == "orca":
            return ORCACrowd(time_step=self.time_step, **self.human_model_kwargs)
        return SocialForceCrowd(time_step=self.time_step, **self.human_model_kwargs)

    # ------------------------------------------------------------------ outcome and reward
    def judge(self, global_time: float, collision: bool, reaching_goal: bool, dmin: float) -> tuple[float, Outcome | None]:
        """
        The reward and outcome of one step (paper Eq. 1; the class docstring gives the order).

        :param global_time: episode time at the *start* of the step, s
        :param collision: the robot touched a pedestrian during the step
        :param reaching_goal: the robot's end position is within ``robot_radius`` of the goal
        :param dmin: the smallest surface-to-surface gap to a pedestrian during the step, m
        :return: ``(reward, outcome)``, the outcome ``None`` while the episode goes on
        """
        if global_time >= self.time_limit - 1:
            return 0.0, "timeout"
        if collision:
            return self.collision_penalty, "collision"
        if reaching_goal:
            return self.success_reward, "success"
        if dmin < self.discomfort_dist:
            return (dmin - self.discomfort_dist) * self.discomfort_penalty_factor * self.time_step, None
        return 0.0, None

    def ends(self, outcome: Outcome | None) -> tuple[bool, bool]:
        """``(terminated, truncated)`` for an outcome: success and collision terminate, a time-out truncates."""
        if outcome == "timeout":
            return self.timeout_terminates, not self.timeout_terminates
        return outcome is not None, False
