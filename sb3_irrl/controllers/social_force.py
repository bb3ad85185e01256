"""Social force model (SFM) robot controller: the base policy of IRRL.

The robot is steered like a pedestrian of the social force model: a driving force that relaxes its
velocity towards the preferred velocity pointing at the goal, plus an exponential repulsive force from
every observed pedestrian (Helbing & Molnar 1995; the circular form of Helbing, Farkas & Vicsek 2000).
Everything is computed from the observation alone (what a robot knows), in the robot body frame.

References:

- D. Helbing and P. Molnar, "Social force model for pedestrian dynamics", Phys. Rev. E 51, 4282 (1995):
  driving term ``(v0 e - v) / tau``, exponential repulsion, field of view ``2 phi = 200 deg`` with
  weight ``c = 0.5`` outside it.
- D. Helbing, I. Farkas and T. Vicsek, "Simulating dynamical features of escape panic", Nature 407,
  487 (2000): circular repulsion ``A exp((r_ij - d_ij) / B) n_ij`` (there ``A = 2000 N``, ``B = 0.08 m``
  for 80 kg pedestrians, i.e. ``A = 25 m/s^2``), ``tau = 0.5 s``.
- D. Helbing, L. Buzna, A. Johansson and T. Werner, "Self-organized pedestrian crowd dynamics",
  Transportation Science 39 (2005) and A. Johansson, D. Helbing and P. K. Shukla, Advances in Complex
  Systems 10 (2007): the smooth anisotropy ``w = lambda + (1 - lambda) (1 + cos phi) / 2``.
- F. Zanlungo, T. Ikeda and T. Kanda, "Social force model with explicit collision prediction", EPL 93,
  68005 (2011): the repulsion acts from the predicted point of closest approach (``lookahead``).
- Crowd-navigation follow-ups of CrowdNav use very different constants for the same model (see the
  class docstring): CrowdNav++ ``A = 2``, ``B = 1``; RelationalGraphLearning the elliptical
  Helbing-Molnar potential with ``V0 = 10``, ``sigma = 0.3``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from sb3_irrl.common.clipping import clip_norm

__all__ = ["SocialForcePolicy"]

_EPS = 1e-8
_DIR_EPS = 1e-6


class SocialForcePolicy:
    """Social force model robot controller (callable ``obs -> action``).

    For the observation contract of :class:`sb3_irrl.envs.CrowdNavEnv` (``robot = [gx, gy, goal_angle,
    vx, vy]``, ``humans`` rows ``[px, py, vx, vy]`` relative to the robot, ``mask``), all in the robot
    body frame, the force on the robot is

    .. math::

        F = \\frac{v_{pref}\\, e_g - v}{\\tau}
            + \\sum_{i:\\ mask_i = 1} w_i\\, A\\, e^{(r_{sum} - d_i) / B}\\, n_i ,

    with ``e_g`` the unit vector to the goal, ``v`` the robot velocity, ``p_i`` the pedestrian's relative
    position at the predicted closest approach within ``lookahead`` seconds (its current relative position
    when ``lookahead = 0``), ``d_i = |p_i|``, ``n_i = -p_i / d_i`` the unit vector from it to the robot and
    ``r_sum = robot_radius + human_radius``. The anisotropy weight is
    ``w_i = lambda + (1 - lambda) (1 + cos phi_i) / 2``, times ``fov_weight`` when the pedestrian is
    outside the field of view ``|phi_i| > fov / 2``, where ``phi_i`` is the angle between the desired
    direction ``e_g`` and the direction to the pedestrian. The action is one explicit Euler step of the
    velocity, ``v' = v + F dt``, clipped to ``|v'| <= v_pref`` (float32, shape ``(2,)``, body frame).

    Leading batch dimensions are supported: ``robot`` ``(..., 5)``, ``humans`` ``(..., M, 4)``, ``mask``
    ``(..., M)`` give actions ``(..., 2)``.

    How the defaults were chosen. The paper's SFM parameters are not published, and the constants of
    the SFM follow-ups listed in the module docstring do not reproduce its base row (see the project
    notes). The defaults come from a grid search (``benchmarks/calibrate_social_force.py``, every point on
    all 500 CrowdNav test cases with cooperative, robot-visible SFM and ORCA pedestrians) against the
    paper's SFM row (success 0.806 / collision 0.194 / 10.00 s / return 0.466 with SFM pedestrians,
    0.786 / 0.214 / 8.71 s / 0.473 with ORCA pedestrians); the score summed, over both crowds, the
    success gap, the time gap / 10 s, the return gap and the timeout rate. About 120 points:
    ``A`` in {0.3 .. 10}, ``B`` in {0.1 .. 0.5}, ``lookahead`` in {0, 0.75, 1, 1.5, 2}, ``tau`` in
    {0.25, 0.5}, plus anisotropy ``lambda`` in {0, 0.2, 0.5} and a 200 deg field of view. Findings:

    * The classic model (``lookahead = 0``) cannot match both crowds: ORCA pedestrians pass the robot with
      centimetres to spare, and a radial push from a crossing pedestrian steers the robot into its path,
      so a repulsion strong enough for the SFM crowd (``A = 2``, ``B = 0.3``: 0.79 success) collides with
      the ORCA crowd half the time (0.49 success); ``A = 5``, ``B = 0.3`` (0.97 / 0.59) is slow (12.4 s).
    * Repelling from the predicted closest approach (``lookahead = 1 s``) fixes that; a weak repulsion
      ``A = 0.5 m/s^2``, ``B = 0.3 m`` then gives 0.812 / 0.188 / 0.000, 9.03 s, return 0.503 (SFM
      pedestrians) and 0.792 / 0.208 / 0.000, 8.10 s, return 0.446 (ORCA pedestrians): success and
      collision rates within 0.01 of the paper, all failures collisions, navigation about 1 s (SFM) and
      0.6 s (ORCA) faster than the paper. Neighbouring points stay within about 0.1 in success rate.
    * Anisotropy (``lambda`` 0.5 or 0.2) and a 200 deg field of view only lowered the ORCA-crowd success
      (0.76, 0.73, 0.69), so the defaults are isotropic; ``tau = 0.25`` (instant relaxation) made the
      robot nearly straight-line (0.62 success with SFM pedestrians). Helbing's ``tau = 0.5 s`` is kept.

    :param v_pref: preferred (and maximum) speed of the robot [m/s] (CrowdNav: 1.0)
    :param tau: relaxation time of the driving force [s] (Helbing & Molnar 1995, Helbing et al. 2000: 0.5)
    :param repulsion_strength: ``A`` [m/s^2], magnitude of the pedestrian repulsion at contact (calibrated;
        Helbing et al. 2000: 25 m/s^2 for physical contact dynamics, CrowdNav++: 2)
    :param repulsion_range: ``B`` [m], decay length of the pedestrian repulsion (calibrated; Helbing et al.
        2000: 0.08, Helbing & Molnar's sigma: 0.3, CrowdNav++: 1)
    :param anisotropy: ``lambda`` in [0, 1]; 1 means isotropic (Johansson et al. 2007 fit about 0.16-0.35)
    :param fov: field of view [rad] within which pedestrians get the full weight (Helbing & Molnar:
        200 deg); ``2 pi`` disables it
    :param fov_weight: weight ``c`` of pedestrians outside the field of view (Helbing & Molnar: 0.5)
    :param robot_radius: robot radius [m] (CrowdNav: 0.3)
    :param human_radius: pedestrian radius [m] (CrowdNav: 0.3); not observed, so assumed
    :param time_step: integration step ``dt`` [s], the control period (CrowdNav: 0.25)
    :param lookahead: prediction horizon ``T`` [s] of the repulsion. 0 is the classic model (repulsion from
        the current position). With ``T > 0`` the repulsion acts from the point of closest approach within
        ``[0, T]`` assuming both keep their velocities, ``p* = p + v_rel s*``, ``s* = clip(-p.v_rel / |v_rel|^2,
        0, T)`` (the collision-prediction SFM of Zanlungo, Ikeda & Kanda, EPL 93, 68005, 2011). Calibrated: 1 s
    """

    def __init__(
        self,
        v_pref: float = 1.0,
        tau: float = 0.5,
        repulsion_strength: float = 0.5,
        repulsion_range: float = 0.3,
        anisotropy: float = 1.0,
        fov: float = 2.0 * np.pi,
        fov_weight: float = 1.0,
        robot_radius: float = 0.3,
        human_radius: float = 0.3,
        time_step: float = 0.25,
        lookahead: float = 1.0,
    ) -> None:
        for name, value in (("v_pref", v_pref), ("tau", tau), ("repulsion_range", repulsion_range), ("time_step", time_step)):
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        if not np.isfinite(repulsion_strength) or repulsion_strength < 0:
            raise ValueError(f"repulsion_strength must be >= 0, got {repulsion_strength!r}")
        if not 0.0 <= anisotropy <= 1.0:
            raise ValueError(f"anisotropy (lambda) must lie in [0, 1], got {anisotropy!r}")
        if not 0.0 < fov <= 2.0 * np.pi + 1e-12:
            raise ValueError(f"fov must lie in (0, 2 pi] radians, got {fov!r}")
        if not 0.0 <= fov_weight <= 1.0:
            raise ValueError(f"fov_weight must lie in [0, 1], got {fov_weight!r}")
        if robot_radius < 0 or human_radius < 0:
            raise ValueError(f"radii must be >= 0, got robot_radius={robot_radius!r}, human_radius={human_radius!r}")
        self.v_pref = float(v_pref)
        self.tau = float(tau)
        self.repulsion_strength = float(repulsion_strength)
        self.repulsion_range = float(repulsion_range)
        self.anisotropy = float(anisotropy)
        self.fov = float(fov)
        self.fov_weight = float(fov_weight)
        self.robot_radius = float(robot_radius)
        self.human_radius = float(human_radius)
        self.time_step = float(time_step)
        if not np.isfinite(lookahead) or lookahead < 0:
            raise ValueError(f"lookahead must be >= 0, got {lookahead!r}")
        self.lookahead = float(lookahead)
        self._cos_half_fov = float(np.cos(self.fov / 2.0)) if self.fov < 2.0 * np.pi else -2.0

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(v_pref={self.v_pref}, tau={self.tau}, repulsion_strength={self.repulsion_strength}, "
            f"repulsion_range={self.repulsion_range}, anisotropy={self.anisotropy}, fov={self.fov:.4f}, "
            f"fov_weight={self.fov_weight}, robot_radius={self.robot_radius}, human_radius={self.human_radius}, "
            f"time_step={self.time_step}, lookahead={self.lookahead})"
        )

    @staticmethod
    def _unpack(obs: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        try:
            robot = np.asarray(obs["robot"], dtype=np.float64)
            humans = np.asarray(obs["humans"], dtype=np.float64)
            mask = np.asarray(obs["mask"], dtype=np.float64)
        except (KeyError, TypeError, IndexError) as error:
            raise ValueError(f"observation must be a mapping with keys 'robot', 'humans' and 'mask' ({error!r})") from None
        if robot.shape[-1:] != (5,):
            raise ValueError(f"obs['robot'] must have a last dimension of 5, got shape {robot.shape}")
        if humans.ndim < 2 or humans.shape[-1] != 4:
            raise ValueError(f"obs['humans'] must have shape (..., max_humans, 4), got {humans.shape}")
        if mask.shape != humans.shape[:-1] or robot.shape[:-1] != humans.shape[:-2]:
            raise ValueError(f"inconsistent observation shapes: robot {robot.shape}, humans {humans.shape}, mask {mask.shape}")
        return robot, humans, mask

    def forces(self, obs: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """Driving and total repulsive force (float64, ``(..., 2)`` each) for an observation.

        :param obs: observation with keys ``robot``, ``humans`` and ``mask``
        :return: ``(driving_force, repulsive_force)`` in m/s^2, body frame
        """
        _, driving, repulsive = self._terms(obs)
        return driving, repulsive

    def _terms(self, obs: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        robot, humans, mask = self._unpack(obs)
        goal = robot[..., 0:2]
        velocity = robot[..., 3:5]
        goal_dist = np.sqrt(np.sum(goal * goal, axis=-1, keepdims=True))
        e_goal = goal / np.maximum(goal_dist, _EPS)
        driving = (self.v_pref * e_goal - velocity) / self.tau

        now = humans[..., 0:2]  # p_h - p_r
        rel = now
        if self.lookahead > 0.0:
            rel_v = humans[..., 2:4]
            speed_sq = np.sum(rel_v * rel_v, axis=-1)
            approach = -np.sum(now * rel_v, axis=-1) / np.maximum(speed_sq, _EPS)
            rel = now + rel_v * np.clip(approach, 0.0, self.lookahead)[..., None]
        dist = np.sqrt(np.sum(rel * rel, axis=-1))  # (..., M)
        real = mask > 0.5
        # Unit vector robot -> (predicted) pedestrian; a predicted dead-centre hit falls back to the current bearing.
        bearing = np.where((dist > _DIR_EPS)[..., None], rel, now)
        bearing_norm = np.sqrt(np.sum(bearing * bearing, axis=-1))
        to_human = bearing / np.where(real, np.maximum(bearing_norm, _EPS), 1.0)[..., None]
        exponent = np.where(real, (self.robot_radius + self.human_radius - dist) / self.repulsion_range, -np.inf)
        magnitude = self.repulsion_strength * np.exp(np.minimum(exponent, 700.0))
        if self.anisotropy < 1.0 or self._cos_half_fov > -1.0:
            cos_phi = np.sum(e_goal[..., None, :] * to_human, axis=-1)
            weight = self.anisotropy + (1.0 - self.anisotropy) * 0.5 * (1.0 + cos_phi)
            if self._cos_half_fov > -1.0:
                weight = np.where(cos_phi >= self._cos_half_fov, weight, self.fov_weight * weight)
            magnitude = magnitude * weight
        repulsive = -np.sum(magnitude[..., None] * to_human, axis=-2)
        return velocity, driving, repulsive

    def force(self, obs: Mapping[str, Any]) -> np.ndarray:
        """Total social force on the robot (float64, ``(..., 2)``, m/s^2, body frame).

        :param obs: observation with keys ``robot``, ``humans`` and ``mask``
        :return: driving force plus the repulsion of every real pedestrian
        """
        driving, repulsive = self.forces(obs)
        return driving + repulsive

    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        """Velocity command for an observation: ``clip_norm(v + F dt, v_pref)``.

        :param obs: observation with keys ``robot``, ``humans`` and ``mask`` (optionally batched)
        :return: float32 action ``[vx, vy]`` in the body frame, ``(2,)`` or ``(..., 2)``
        """
        robot = obs["robot"] if isinstance(obs, Mapping) and "robot" in obs else None
        if isinstance(robot, np.ndarray) and robot.shape == (5,):
            return self._single(obs)
        velocity, driving, repulsive = self._terms(obs)
        command = velocity + (driving + repulsive) * self.time_step
        return clip_norm(command, self.v_pref)

    def _single(self, obs: Mapping[str, Any]) -> np.ndarray:
        """Same computation as the vectorised path for one observation, in plain floats (about 10x faster)."""
        robot, humans, mask = self._unpack(obs)
        gx, gy, _, vx, vy = robot.tolist()
        goal_dist = max(math.sqrt(gx * gx + gy * gy), _EPS)
        ex, ey = gx / goal_dist, gy / goal_dist
        fx = (self.v_pref * ex - vx) / self.tau
        fy = (self.v_pref * ey - vy) / self.tau
        r_sum = self.robot_radius + self.human_radius
        shaped = self.anisotropy < 1.0 or self._cos_half_fov > -1.0
        lookahead = self.lookahead
        for (px, py, rvx, rvy), real in zip(humans.tolist(), mask.tolist(), strict=True):
            if real <= 0.5:
                continue
            qx, qy = px, py
            if lookahead > 0.0:
                approach = -(px * rvx + py * rvy) / max(rvx * rvx + rvy * rvy, _EPS)
                approach = min(max(approach, 0.0), lookahead)
                qx, qy = px + rvx * approach, py + rvy * approach
            dist = math.sqrt(qx * qx + qy * qy)
            if dist > _DIR_EPS:
                ux, uy = qx / dist, qy / dist
            else:
                now = max(math.sqrt(px * px + py * py), _EPS)
                ux, uy = px / now, py / now
            magnitude = self.repulsion_strength * math.exp(min((r_sum - dist) / self.repulsion_range, 700.0))
            if shaped:
                cos_phi = ex * ux + ey * uy
                weight = self.anisotropy + (1.0 - self.anisotropy) * 0.5 * (1.0 + cos_phi)
                if cos_phi < self._cos_half_fov:
                    weight *= self.fov_weight
                magnitude *= weight
            fx -= magnitude * ux
            fy -= magnitude * uy
        cx = vx + fx * self.time_step
        cy = vy + fy * self.time_step
        speed = math.sqrt(cx * cx + cy * cy)
        if speed > self.v_pref:
            cx, cy = cx * self.v_pref / speed, cy * self.v_pref / speed
        action = np.array((cx, cy), dtype=np.float32)
        if math.hypot(float(action[0]), float(action[1])) > self.v_pref:  # float32 rounding: stay inside the disc
            return clip_norm(action, self.v_pref)
        return action

    def reset(self) -> None:
        """No internal state; present so wrappers can call ``reset()`` on any base policy."""
