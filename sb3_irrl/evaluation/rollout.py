"""Running a model or a controller on the CrowdNav test (or validation) cases: :func:`evaluate_navigation`."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_irrl.evaluation.metrics import EpisodeRecord, NavigationMetrics, summarize_episodes

__all__ = ["evaluate_navigation"]


def _env_constants(env: gym.Env, time_step: float | None, v_pref: float | None) -> tuple[float, float]:
    base = env.unwrapped
    task = getattr(base, "task", None)  # a crowd-navigation environment: its task holds the constants
    if task is not None:
        time_step = float(task.time_step) if time_step is None else time_step
        v_pref = float(task.robot_v_pref) if v_pref is None else v_pref
    if time_step is None:
        for name in ("time_step", "dt"):
            value = getattr(base, name, None)
            if isinstance(value, (int, float)) and value > 0:
                time_step = float(value)
                break
        else:
            raise ValueError("could not read the control period from the env (no 'time_step'/'dt'): pass time_step=")
    if v_pref is None:
        robot_v_pref = getattr(base, "robot_v_pref", getattr(base, "v_pref", None))
        if isinstance(robot_v_pref, (int, float)) and robot_v_pref > 0:
            v_pref = float(robot_v_pref)
        elif isinstance(base.action_space, gym.spaces.Box):
            v_pref = float(np.max(base.action_space.high))
        else:
            raise ValueError("could not read v_pref from the env: pass v_pref=")
    return float(time_step), float(v_pref)


def _outcome(info: Mapping[str, Any], terminated: bool, truncated: bool) -> str | None:
    if info.get("is_success", False):
        return "success"
    if info.get("collision", False):
        return "collision"
    if info.get("timeout", False) or truncated:
        return "timeout"
    if terminated:
        raise ValueError("episode terminated without info['is_success'] or info['collision']: not a navigation env?")
    return None


def evaluate_navigation(
    policy: Any,
    env: gym.Env,
    n_episodes: int = 500,
    *,
    cases: Sequence[int] | None = None,
    first_case: int = 0,
    use_test_cases: bool = True,
    phase: str = "test",
    seed: int | None = None,
    deterministic: bool = True,
    gamma: float = 0.99,
    crowdnav_gamma: float = 0.9,
    time_step: float | None = None,
    v_pref: float | None = None,
    max_steps: int = 100_000,
    callback: Callable[[EpisodeRecord], None] | None = None,
) -> NavigationMetrics:
    """Run a model or a controller on the CrowdNav test cases and compute the paper's metrics.

    :param policy: anything with SB3's ``predict(obs, state, episode_start, deterministic)`` (an SB3 /
        sb3_irrl model or policy), or a callable ``obs -> action`` (a controller)
    :param env: a single (non-vectorised) gymnasium env: ``CrowdNavEnv`` or a wrapper of it (e.g.
        :class:`~sb3_irrl.wrappers.ResidualActionWrapper` for a residual model). Its ``info`` must hold
        ``is_success`` / ``collision`` (and optionally ``timeout``, ``nav_time``, ``min_dist``).
    :param n_episodes: number of episodes (test cases ``first_case .. first_case + n_episodes - 1``)
    :param cases: explicit test case indices (overrides ``n_episodes`` and ``first_case``)
    :param first_case: first test case index
    :param use_test_cases: reset with ``options={"case": k}``; if False, reset with ``seed`` (first
        episode only, then the env's own stream), for envs without test cases
    :param phase: CrowdNav case set of ``options={"case": k, "phase": phase}``: ``"test"`` (the paper's 500
        test cases) or ``"val"`` (validation cases, disjoint from the test cases: for model selection)
    :param seed: seed of the first reset when ``use_test_cases`` is False
    :param deterministic: deterministic actions for models (ignored for controllers)
    :param gamma: per-step discount of the "return" metric (paper: 0.99)
    :param crowdnav_gamma: discount base of CrowdNav's metric (0.9)
    :param time_step: control period [s]; ``None`` reads ``env.unwrapped.time_step`` (or ``dt``)
    :param v_pref: robot preferred speed; ``None`` reads ``env.unwrapped.robot_v_pref`` (or ``v_pref``, or the
        unwrapped action bound)
    :param max_steps: safety cap per episode (counted as a timeout)
    :param callback: called with each finished :class:`EpisodeRecord`
    :return: the metrics and per-episode records
    """
    if cases is None:
        if n_episodes <= 0:
            raise ValueError(f"n_episodes must be positive, got {n_episodes}")
        case_list: list[int | None] = (
            list(range(first_case, first_case + n_episodes)) if use_test_cases else [None] * n_episodes
        )
    else:
        case_list = [int(k) for k in cases]
        if not case_list:
            raise ValueError("cases must not be empty")
    if hasattr(env, "num_envs"):
        raise ValueError("evaluate_navigation needs a single gymnasium env, not a VecEnv")
    dt, speed = _env_constants(env, time_step, v_pref)
    has_predict = callable(getattr(policy, "predict", None))
    if not has_predict and not callable(policy):
        raise ValueError("policy must have a predict() method (SB3 model) or be a callable obs -> action")

    records = []
    for index, case in enumerate(case_list):
        if case is not None:
            obs, _ = env.reset(options={"case": case} if phase == "test" else {"case": case, "phase": phase})
        else:
            obs, _ = env.reset(seed=seed if index == 0 else None)
        if not has_predict:
            reset = getattr(policy, "reset", None)
            if callable(reset):
                reset()
        state = None
        episode_start = np.ones((1,), dtype=bool)
        rewards: list[float] = []
        min_dist = math.inf
        outcome = None
        info: Mapping[str, Any] = {}
        while outcome is None:
            if has_predict:
                action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
                episode_start = np.zeros((1,), dtype=bool)
            else:
                action = policy(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            rewards.append(float(reward))
            if "min_dist" in info:
                min_dist = min(min_dist, float(info["min_dist"]))
            outcome = _outcome(info, bool(terminated), bool(truncated))
            if outcome is None and len(rewards) >= max_steps:
                outcome = "timeout"
            if outcome is not None and not (terminated or truncated) and outcome != "timeout":
                raise ValueError("info reports success/collision but the episode did not end")
        nav_time = info.get("nav_time")
        record = EpisodeRecord.from_rewards(
            rewards,
            outcome,
            case=case,
            time=float(nav_time) if nav_time is not None else None,
            time_step=dt,
            v_pref=speed,
            gamma=gamma,
            crowdnav_gamma=crowdnav_gamma,
            min_dist=min_dist if math.isfinite(min_dist) else math.nan,
        )
        records.append(record)
        if callback is not None:
            callback(record)
    return summarize_episodes(records)
