"""The policy's holonomic command on the robot's base: as it is (omnidirectional) or as ``(v, omega)`` (differential).

The policy asks for a planar body velocity ``(vx, vy)``. A Mecanum or omni base executes it directly; a
differential-drive (unicycle) base cannot move sideways and would silently drop ``vy``. In ``"differential"``
mode the command is the velocity of a point ``P`` a distance ``b`` (``drive.lookahead``) ahead of the wheel axle
instead: ``P`` moves exactly as the policy asks when

    v = vx,    omega = vy / b

(the velocity of ``P = (b, 0)`` in the body frame is ``(v, b * omega)``). This is the input/output
(feedback) linearization of the unicycle about a point off the wheel axis, B. Siciliano, L. Sciavicco, L. Villani,
G. Oriolo, *Robotics: Modelling, Planning and Control*, Springer 2009, Sec. 11.6 (motion control of wheeled
mobile robots, input/output linearization); A. De Luca, G. Oriolo, M. Vendittelli, "Control of wheeled mobile
robots: an experimental overview", in *RAMSETE*, LNCIS 270, Springer 2001. When ``|omega|`` exceeds the limit,
``v`` and ``omega`` are scaled together, so that ``P`` keeps its direction and only slows down.

The mode is a setting (``drive.mode``) beside the robot's declared kinematics (``drive.kinematics``);
:meth:`~sb3_irrl.robot.settings.RobotConfig.validate` refuses a configuration where they disagree.
"""

from __future__ import annotations

import math
from typing import Literal

__all__ = ["MODE_FOR_KINEMATICS", "DriveMode", "Kinematics", "base_command"]

DriveMode = Literal["holonomic", "differential"]
Kinematics = Literal["omnidirectional", "differential"]
#: the only mode that drives a base of each kind correctly
MODE_FOR_KINEMATICS: dict[str, str] = {"omnidirectional": "holonomic", "differential": "differential"}


def base_command(
    vx: float, vy: float, wz: float, mode: DriveMode, lookahead: float, max_angular: float
) -> tuple[float, float, float]:
    """The base command ``(vx, vy, wz)`` for the holonomic request ``(vx, vy)`` plus the yaw rate ``wz``.

    :param vx: requested forward velocity (of the look-ahead point in ``"differential"`` mode), m/s
    :param vy: requested leftward velocity, m/s
    :param wz: requested yaw rate on top, rad/s (the reset's turns; 0 in an episode's step in differential mode)
    :param mode: ``"holonomic"`` (returned unchanged) or ``"differential"`` (``(v, 0, omega)``, see the module)
    :param lookahead: ``b``, the distance of the controlled point ahead of the wheel axle, m (> 0)
    :param max_angular: limit of ``|omega|``, rad/s; ``v`` and ``omega`` are scaled together beyond it
    :return: ``(vx, vy, wz)`` for the base; ``vy`` is 0 in differential mode
    """
    if mode == "holonomic":
        return vx, vy, wz
    if mode != "differential":
        raise ValueError(f"mode must be 'holonomic' or 'differential', got {mode!r}")
    if not lookahead > 0:
        raise ValueError(f"lookahead must be > 0, got {lookahead!r}")
    v, omega = vx, vy / lookahead + wz
    if not (math.isfinite(v) and math.isfinite(omega)):
        return math.nan, math.nan, math.nan  # passed on: the gate stops at once on a non-finite request
    if abs(omega) > max_angular:
        scale = max_angular / abs(omega)
        v, omega = v * scale, omega * scale
    return v, 0.0, omega
