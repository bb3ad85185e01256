"""Residual-action wrapper: any SB3 algorithm learns a correction on top of a base controller.

Residual policy learning (Silver et al. 2018, "Residual Policy Learning", arXiv:1812.06298; Johannink et
al. 2019, "Residual reinforcement learning for robot control", ICRA) executes ``u = base(s) + residual``.
The wrapper computes the base action, shows it to the agent as ``obs["base_action"]``, and turns the
agent's action into the residual.
"""

from __future__ import annotations

import importlib
import inspect
import math
from collections.abc import Callable, Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_irrl.common.clipping import clip_norm
from sb3_irrl.common.residual_frame import base_frame_to_world, check_frame

__all__ = ["BASE_POLICIES", "DEFAULT_RESIDUAL_FRACTION", "ResidualActionWrapper", "clip_norm", "make_base_policy"]

BasePolicy = Callable[[Mapping[str, Any]], Any]

#: Names accepted for ``base_policy`` (handy in YAML / rl-zoo3 ``env_wrapper`` entries): name -> "module:Class".
BASE_POLICIES: dict[str, str] = {
    "sfm": "sb3_irrl.controllers.social_force:SocialForcePolicy",
    "social_force": "sb3_irrl.controllers.social_force:SocialForcePolicy",
    "orca": "sb3_irrl.controllers.orca:ORCAPolicy",
    "linear": "sb3_irrl.controllers.linear:LinearPolicy",
}


def make_base_policy(
    base_policy: str | BasePolicy, *, env_defaults: Mapping[str, Any] | None = None, **kwargs: Any
) -> BasePolicy:
    """Turn a name (``"sfm"``, ``"orca"``, ``"linear"``) or a ``"package.module:Class"`` path into a controller.

    :param base_policy: a callable (returned unchanged; ``kwargs`` must then be empty), a key of
        :data:`BASE_POLICIES` or a ``module:attribute`` path to a class / factory
    :param env_defaults: the environment's settings (e.g. ``{"time_step": 0.25}``), given to the controller for
        every one of its constructor parameters of that name that ``kwargs`` leaves unset
    :param kwargs: constructor arguments of the named controller
    :return: a callable ``obs -> action``
    """
    if callable(base_policy):
        if kwargs:
            raise ValueError("base_policy_kwargs can only be used with a base_policy given by name")
        return base_policy
    if not isinstance(base_policy, str):
        raise ValueError(f"base_policy must be a callable or a name, got {type(base_policy).__name__}")
    path = BASE_POLICIES.get(base_policy.lower(), base_policy)
    if ":" not in path:
        raise ValueError(f"unknown base_policy {base_policy!r}: use one of {sorted(BASE_POLICIES)} or 'module:Class'")
    module_name, attribute = path.split(":", 1)
    factory = getattr(importlib.import_module(module_name), attribute)
    if env_defaults:
        try:
            parameters = inspect.signature(factory).parameters
        except (TypeError, ValueError):  # pragma: no cover - a builtin without a signature
            parameters = {}  # type: ignore[assignment]
        kwargs = {**{k: v for k, v in env_defaults.items() if k in parameters}, **kwargs}
    policy = factory(**kwargs)
    if not callable(policy):
        raise ValueError(f"base_policy {base_policy!r} did not produce a callable controller")
    return policy


#: The default residual bound as a fraction of ``v_pref`` (the residual crowd task's setting).
DEFAULT_RESIDUAL_FRACTION = 0.3


class ResidualActionWrapper(gym.Wrapper):
    """Make the agent's action a residual on top of a base controller.

    The observation gains ``"base_action"``: the base controller's action for the current observation,
    clipped to ``|a| <= v_pref``, in env units (so ``observation_space["base_action"].high[0] == v_pref``).
    The action space becomes the residual ``Box(-residual_scale, residual_scale, (2,), float32)``.
    The executed action is ``u = clip_norm(base + clip(residual, -residual_scale, residual_scale), v_pref)``,
    the residual's components read in ``residual_frame``: the world's axes, or along and across the base action
    (:mod:`sb3_irrl.common.residual_frame`).
    ``info`` of every step gets ``"base_action"``, ``"residual_action"`` and ``"executed_action"``; that of
    ``reset`` gets ``"base_action"``.

    Works with any environment whose observation space is a :class:`gymnasium.spaces.Dict` (the
    CrowdNav contract: ``robot``, ``humans``, ``mask``; the base policy sees that observation unchanged)
    and whose action space is a symmetric ``Box`` of shape ``(2,)``: the simulator now, the robot later.

    Residual scale: the default ``residual_scale = 0.3 v_pref`` (:data:`DEFAULT_RESIDUAL_FRACTION`) is the
    residual crowd task's setting: the residual corrects the base but cannot cancel it, so a learner cannot fall
    into the stop-and-time-out optimum that a residual as large as the base allows (measured: with
    ``residual_scale = v_pref`` IRRL's success fell to 0 within 300 episodes, every episode a time-out, docs/results.md).
    Pass ``residual_scale=v_pref`` to reach any command in the disc.

    :param env: environment with a Dict observation space and a symmetric Box action space ``(2,)``
    :param base_policy: callable ``obs -> action`` (``SocialForcePolicy``, ``ORCAPolicy``,
        ``LinearPolicy``, or a user's own), or a name / ``module:Class`` path, see :func:`make_base_policy`.
        If it has a ``reset()`` method, it is called on every ``env.reset``. A controller given by name gets the
        environment's control period (``env.unwrapped.time_step``) as its ``time_step`` unless
        ``base_policy_kwargs`` sets one.
    :param residual_scale: bound of each residual component, in the action's units; ``None`` means
        ``DEFAULT_RESIDUAL_FRACTION * v_pref``
    :param v_pref: maximum speed of the executed action; ``None`` reads it from ``env.action_space.high[0]``
    :param base_policy_kwargs: constructor arguments when ``base_policy`` is given by name
    :param residual_frame: ``"world"`` (the residual's components are the world's x and y) or ``"base"`` (along and
        across the base action, so that one constant residual, such as "slower than the base", is the same
        correction in every state; the components are clipped to ``residual_scale`` before the rotation). IRRL's
        critic reads the executed action and takes the frame from this wrapper.
    """

    def __init__(
        self,
        env: gym.Env,
        base_policy: str | BasePolicy = "sfm",
        residual_scale: float | None = None,
        v_pref: float | None = None,
        base_policy_kwargs: dict[str, Any] | None = None,
        residual_frame: str = "world",
    ) -> None:
        super().__init__(env)
        self.residual_frame = check_frame(residual_frame)
        obs_space = env.observation_space
        if not isinstance(obs_space, spaces.Dict):
            raise ValueError(f"ResidualActionWrapper needs a Dict observation space, got {type(obs_space).__name__}")
        if "base_action" in obs_space.spaces:
            raise ValueError("the observation space already has a 'base_action' key (wrapped twice?)")
        act_space = env.action_space
        if not isinstance(act_space, spaces.Box) or act_space.shape != (2,):
            raise ValueError(f"ResidualActionWrapper needs a Box action space of shape (2,), got {act_space}")
        if not np.allclose(act_space.low, -act_space.high) or not np.allclose(act_space.high, act_space.high[0]):
            raise ValueError(f"the env's action space must be symmetric and equal on both axes, got {act_space}")
        if v_pref is None:
            v_pref = float(act_space.high[0])
        if not np.isfinite(v_pref) or v_pref <= 0:
            raise ValueError(f"v_pref must be a positive finite number, got {v_pref!r}")
        if residual_scale is None:
            residual_scale = DEFAULT_RESIDUAL_FRACTION * v_pref
        if not np.isfinite(residual_scale) or residual_scale <= 0:
            raise ValueError(f"residual_scale must be a positive finite number, got {residual_scale!r}")
        self.v_pref = float(v_pref)
        self.residual_scale = float(residual_scale)
        time_step = getattr(env.unwrapped, "time_step", None)
        env_defaults = {"time_step": float(time_step)} if isinstance(time_step, (int, float)) else None
        self.base_policy = make_base_policy(base_policy, env_defaults=env_defaults, **(base_policy_kwargs or {}))

        self.observation_space = spaces.Dict(
            {
                **obs_space.spaces,
                "base_action": spaces.Box(-self.v_pref, self.v_pref, shape=(2,), dtype=np.float32),
            }
        )
        self.action_space = spaces.Box(-self.residual_scale, self.residual_scale, shape=(2,), dtype=np.float32)
        self._base_action = np.zeros(2, dtype=np.float32)

    def _augment(self, obs: Mapping[str, Any]) -> dict[str, Any]:
        base = np.asarray(self.base_policy(obs), dtype=np.float64)
        if base.shape != (2,) or not (math.isfinite(base[0]) and math.isfinite(base[1])):
            raise ValueError(f"base_policy must return a finite action of shape (2,), got {base!r}")
        self._base_action = clip_norm(base, self.v_pref)
        return {**obs, "base_action": self._base_action.copy()}

    @property
    def base_action(self) -> np.ndarray:
        """Base action for the latest observation (clipped to ``v_pref``)."""
        return self._base_action.copy()

    def executed_action(self, residual: np.ndarray) -> np.ndarray:
        """Command executed for ``residual`` on top of the current base action.

        :param residual: residual action ``(2,)``; clipped to ``[-residual_scale, residual_scale]``
        :return: ``clip_norm(base + residual, v_pref)`` (the residual in world components), float32
        """
        rx, ry = np.asarray(residual, dtype=np.float64).reshape(2).tolist()
        bound = self.residual_scale
        rx, ry = min(max(rx, -bound), bound), min(max(ry, -bound), bound)
        bx, by = self._base_action.tolist()
        if self.residual_frame == "base":
            rx, ry = base_frame_to_world(rx, ry, bx, by, self.v_pref)
        return clip_norm(np.array((bx + rx, by + ry)), self.v_pref)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        reset = getattr(self.base_policy, "reset", None)
        if callable(reset):
            reset()
        augmented = self._augment(obs)
        info = dict(info)
        info["base_action"] = self._base_action.copy()
        return augmented, info

    def step(self, action: Any) -> tuple[dict[str, Any], SupportsFloat, bool, bool, dict[str, Any]]:
        residual = np.asarray(action, dtype=np.float32).reshape(-1)
        if residual.shape != (2,):
            raise ValueError(f"the residual action must have 2 components, got shape {np.shape(action)}")
        base = self._base_action.copy()
        executed = self.executed_action(residual)
        obs, reward, terminated, truncated, info = self.env.step(executed)
        info = dict(info)
        info["base_action"] = base
        info["residual_action"] = np.clip(residual, -self.residual_scale, self.residual_scale).astype(np.float32)
        info["executed_action"] = executed
        return self._augment(obs), reward, terminated, truncated, info
