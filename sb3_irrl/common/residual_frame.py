"""The frame a 2-D residual velocity is expressed in: the world's axes, or along and across the base action.

In the ``"base"`` frame the residual's first component runs along the base action and its second across it
(90 degrees counter-clockwise): ``r_world = r_along e + r_across e_perp`` with ``e = base / sqrt(|base|^2 +
eps^2)``, ``eps = BASE_FRAME_SOFTENING * v_pref``. One constant residual is then the same correction in every
state (``(-0.1, 0)`` is "10 cm/s slower than the base, whichever way it heads"), where in the world frame the
same correction must be learned anew for every heading. The softening keeps the frame smooth (and the critic's
action gradient finite) as the base slows to a stop, where the residual fades with it: it scales the base's
motion rather than adding one of its own. The wrapper (numpy) and the IRRL critic (torch) share these formulas.
"""

import math

import torch as th

__all__ = ["BASE_FRAME_SOFTENING", "RESIDUAL_FRAMES", "base_frame_to_world", "base_frame_to_world_torch", "check_frame"]

#: The residual frames: the world's axes, or along and across the base action.
RESIDUAL_FRAMES = ("world", "base")

#: ``eps / v_pref`` of the base frame: below about this speed the frame shrinks with the base action.
BASE_FRAME_SOFTENING = 0.05


def check_frame(residual_frame: str) -> str:
    """
    :param residual_frame: ``"world"`` or ``"base"``
    :return: it, checked
    :raises ValueError: for another value
    """
    if residual_frame not in RESIDUAL_FRAMES:
        raise ValueError(f"residual_frame must be one of {RESIDUAL_FRAMES}, got {residual_frame!r}")
    return residual_frame


def base_frame_to_world(along: float, across: float, base_x: float, base_y: float, v_pref: float) -> tuple[float, float]:
    """
    One residual from the base frame to the world frame (plain floats: the wrapper's per-step path).

    :return: the residual's world components ``(x, y)``
    """
    eps = BASE_FRAME_SOFTENING * v_pref
    inv = 1.0 / math.sqrt(base_x * base_x + base_y * base_y + eps * eps)
    ex, ey = base_x * inv, base_y * inv
    return along * ex - across * ey, along * ey + across * ex


def base_frame_to_world_torch(residual: th.Tensor, base: th.Tensor, v_pref: float) -> th.Tensor:
    """
    Residuals from the base frame to the world frame, differentiable in the residual (the critic's action input).

    :param residual: ``(..., 2)``: along, across
    :param base: ``(..., 2)``: the base actions
    :return: ``(..., 2)``: the residuals' world components
    """
    eps = BASE_FRAME_SOFTENING * v_pref
    e = base * th.rsqrt(base.square().sum(-1, keepdim=True) + eps * eps)
    ex, ey = e[..., 0:1], e[..., 1:2]
    along, across = residual[..., 0:1], residual[..., 1:2]
    return th.cat((along * ex - across * ey, along * ey + across * ex), dim=-1)
