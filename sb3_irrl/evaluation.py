"""Navigation evaluation: the paper's metrics (Table I) on the CrowdNav test cases.

Success / collision / timeout rates and navigation time are those of CrowdNav's ``explorer.py``
(navigation time = mean time of the successful episodes). ``return`` is the per-step discounted return
``sum_t gamma^t r_t`` with ``gamma = 0.99`` from ``t = 0``, which fits the paper's figures;
``crowdnav_return`` is CrowdNav's own "total reward" ``sum_t 0.9^(t * dt * v_pref) r_t`` (maximum
0.454 in the circle-crossing scenario), reported under its own name.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = [
    "METRIC_NAMES",
    "AggregateMetrics",
    "EpisodeRecord",
    "NavigationMetrics",
    "aggregate_metrics",
    "evaluate_navigation",
    "format_table",
    "summarize_episodes",
]

#: Metric keys of :meth:`NavigationMetrics.as_dict` / :class:`AggregateMetrics`, in table order.
METRIC_NAMES: tuple[str, ...] = ("success_rate", "collision_rate", "timeout_rate", "nav_time", "return", "crowdnav_return")

_OUTCOMES = ("success", "collision", "timeout")

# column key -> (metric key, header, decimals)
_COLUMNS: dict[str, tuple[str, str, int]] = {
    "success": ("success_rate", "Success ↑", 3),
    "collision": ("collision_rate", "Collision ↓", 3),
    "timeout": ("timeout_rate", "Timeout ↓", 3),
    "time": ("nav_time", "Exec. time [s] ↓", 2),
    "return": ("return", "Return ↑", 3),
    "crowdnav_return": ("crowdnav_return", "CrowdNav return ↑", 3),
}
#: The columns of the paper's Table I.
PAPER_COLUMNS: tuple[str, ...] = ("success", "collision", "time", "return")


@dataclass(frozen=True)
class EpisodeRecord:
    """Outcome of one evaluation episode.

    :param case: test case index passed to ``reset(options={"case": case})`` (``None`` if not used)
    :param outcome: ``"success"``, ``"collision"`` or ``"timeout"``
    :param steps: number of env steps
    :param time: episode duration [s] (``info["nav_time"]`` when given, else ``steps * dt``)
    :param rewards: the env reward of every step
    :param discounted_return: ``sum_t gamma^t r_t``
    :param crowdnav_return: ``sum_t crowdnav_gamma^(t * dt * v_pref) r_t``
    :param min_dist: smallest ``info["min_dist"]`` (surface distance to a pedestrian) seen, ``nan`` if absent
    """

    case: int | None
    outcome: str
    steps: int
    time: float
    rewards: tuple[float, ...]
    discounted_return: float
    crowdnav_return: float
    min_dist: float = math.nan

    @classmethod
    def from_rewards(
        cls,
        rewards: Sequence[float],
        outcome: str,
        *,
        case: int | None = None,
        time: float | None = None,
        time_step: float = 0.25,
        v_pref: float = 1.0,
        gamma: float = 0.99,
        crowdnav_gamma: float = 0.9,
        min_dist: float = math.nan,
    ) -> EpisodeRecord:
        """Build a record from the reward sequence, computing both discounted returns.

        :param rewards: rewards ``r_0 .. r_{T-1}``
        :param outcome: ``"success"``, ``"collision"`` or ``"timeout"``
        :param case: test case index
        :param time: duration [s]; ``None`` means ``len(rewards) * time_step``
        :param time_step: control period ``dt`` [s]
        :param v_pref: robot preferred speed (CrowdNav's discount exponent is ``t * dt * v_pref``)
        :param gamma: per-step discount of ``discounted_return``
        :param crowdnav_gamma: CrowdNav's discount base
        :param min_dist: smallest surface distance to a pedestrian
        """
        if outcome not in _OUTCOMES:
            raise ValueError(f"outcome must be one of {_OUTCOMES}, got {outcome!r}")
        rewards_arr = np.asarray(rewards, dtype=np.float64).reshape(-1)
        t = np.arange(rewards_arr.size, dtype=np.float64)
        ret = float(np.sum(gamma**t * rewards_arr))
        cn_ret = float(np.sum(crowdnav_gamma ** (t * time_step * v_pref) * rewards_arr))
        return cls(
            case=case,
            outcome=outcome,
            steps=int(rewards_arr.size),
            time=float(rewards_arr.size * time_step if time is None else time),
            rewards=tuple(float(r) for r in rewards_arr),
            discounted_return=ret,
            crowdnav_return=cn_ret,
            min_dist=float(min_dist),
        )


@dataclass
class NavigationMetrics:
    """Metrics over a set of episodes (one seed / one model).

    :param success_rate: fraction of successful episodes
    :param collision_rate: fraction of episodes ended by a collision
    :param timeout_rate: fraction of episodes that hit the time limit
    :param nav_time: mean duration [s] of the successful episodes (``nan`` if none)
    :param return_: mean of ``sum_t 0.99^t r_t`` (the paper's "Return"); key ``"return"`` in :meth:`as_dict`
    :param crowdnav_return: mean of CrowdNav's ``sum_t 0.9^(t dt v_pref) r_t``
    :param n_episodes: number of episodes
    :param episodes: the per-episode records
    """

    success_rate: float
    collision_rate: float
    timeout_rate: float
    nav_time: float
    return_: float
    crowdnav_return: float
    n_episodes: int
    episodes: list[EpisodeRecord] = field(default_factory=list, repr=False)

    def as_dict(self) -> dict[str, float]:
        """The metrics (without the episodes) keyed by :data:`METRIC_NAMES` plus ``n_episodes``."""
        return {
            "success_rate": self.success_rate,
            "collision_rate": self.collision_rate,
            "timeout_rate": self.timeout_rate,
            "nav_time": self.nav_time,
            "return": self.return_,
            "crowdnav_return": self.crowdnav_return,
            "n_episodes": float(self.n_episodes),
        }

    def episodes_as_dicts(self) -> list[dict[str, Any]]:
        """Per-episode records as plain dicts (JSON-friendly; rewards as a list)."""
        out = []
        for record in self.episodes:
            row = asdict(record)
            row["rewards"] = list(record.rewards)
            out.append(row)
        return out


def summarize_episodes(episodes: Iterable[EpisodeRecord]) -> NavigationMetrics:
    """Compute the navigation metrics of a set of episode records.

    :param episodes: at least one :class:`EpisodeRecord`
    :return: rates, mean time of the successes, mean returns, and the records themselves
    """
    records = list(episodes)
    if not records:
        raise ValueError("summarize_episodes needs at least one episode")
    n = len(records)
    outcomes = [r.outcome for r in records]
    success_times = [r.time for r in records if r.outcome == "success"]
    return NavigationMetrics(
        success_rate=outcomes.count("success") / n,
        collision_rate=outcomes.count("collision") / n,
        timeout_rate=outcomes.count("timeout") / n,
        nav_time=float(np.mean(success_times)) if success_times else math.nan,
        return_=float(np.mean([r.discounted_return for r in records])),
        crowdnav_return=float(np.mean([r.crowdnav_return for r in records])),
        n_episodes=n,
        episodes=records,
    )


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


@dataclass(frozen=True)
class AggregateMetrics:
    """Mean and standard deviation of each metric over several runs (seeds).

    :param mean: metric key (:data:`METRIC_NAMES`) -> mean over runs (NaN runs ignored)
    :param std: metric key -> standard deviation over runs (population std, ``ddof`` as aggregated)
    :param n_runs: number of runs
    :param n_episodes: total number of episodes
    """

    mean: dict[str, float]
    std: dict[str, float]
    n_runs: int
    n_episodes: int


def aggregate_metrics(results: Sequence[NavigationMetrics] | NavigationMetrics, ddof: int = 0) -> AggregateMetrics:
    """Mean +- std of the metrics over several runs (e.g. one per training seed).

    :param results: one :class:`NavigationMetrics` per run (a single one gives std 0)
    :param ddof: delta degrees of freedom of the std (0: population std; 1: sample std, needs 2 runs)
    :return: the aggregate
    """
    runs = [results] if isinstance(results, NavigationMetrics) else list(results)
    if not runs:
        raise ValueError("aggregate_metrics needs at least one result")
    mean: dict[str, float] = {}
    std: dict[str, float] = {}
    for key in METRIC_NAMES:
        values = np.array([run.as_dict()[key] for run in runs], dtype=np.float64)
        finite = values[np.isfinite(values)]
        mean[key] = float(np.mean(finite)) if finite.size else math.nan
        std[key] = float(np.std(finite, ddof=ddof)) if finite.size > ddof else math.nan
    return AggregateMetrics(mean=mean, std=std, n_runs=len(runs), n_episodes=sum(run.n_episodes for run in runs))


ResultLike = NavigationMetrics | AggregateMetrics | Sequence[NavigationMetrics]


def _as_aggregate(value: ResultLike) -> AggregateMetrics:
    if isinstance(value, AggregateMetrics):
        return value
    return aggregate_metrics(value)


def _cell(agg: AggregateMetrics, key: str, decimals: int, plus_minus: str) -> str:
    mean, std = agg.mean[key], agg.std[key]
    if not math.isfinite(mean):
        return "–"
    std_text = f"{std:.{decimals}f}" if math.isfinite(std) else "–"
    return f"{mean:.{decimals}f} {plus_minus} {std_text}"


def format_table(
    rows: Mapping[str, Mapping[str, ResultLike]],
    fmt: str = "markdown",
    columns: Sequence[str] = PAPER_COLUMNS,
    scenarios: Sequence[str] | None = None,
    plus_minus: str = "±",
) -> str:
    """Format results like the paper's Table I.

    :param rows: method name -> scenario name (e.g. ``"SFM pedestrians"``) -> a :class:`NavigationMetrics`,
        a list of them (one per seed, aggregated as mean +- std) or an :class:`AggregateMetrics`
    :param fmt: ``"markdown"`` (``mean ± std`` cells, one column group per scenario) or ``"csv"`` (one line
        per method and scenario, ``<metric>_mean`` / ``<metric>_std`` columns for every metric)
    :param columns: Markdown columns per scenario, from ``success``, ``collision``, ``timeout``, ``time``,
        ``return``, ``crowdnav_return`` (default: the paper's four)
    :param scenarios: scenario order (default: order of first appearance)
    :param plus_minus: separator between mean and std in Markdown
    :return: the table as a string (ends with a newline)
    """
    unknown = [c for c in columns if c not in _COLUMNS]
    if unknown:
        raise ValueError(f"unknown table columns {unknown}; choose from {sorted(_COLUMNS)}")
    if not rows:
        raise ValueError("format_table needs at least one row")
    if scenarios is None:
        order: list[str] = []
        for per_scenario in rows.values():
            order.extend(s for s in per_scenario if s not in order)
        scenarios = order
    aggregated = {method: {s: _as_aggregate(v) for s, v in per.items()} for method, per in rows.items()}

    if fmt == "markdown":
        header = ["Method"] + [f"{scenario}: {_COLUMNS[c][1]}" for scenario in scenarios for c in columns]
        lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + [":-:"] * (len(header) - 1)) + "|"]
        for method, per in aggregated.items():
            cells = [method]
            for scenario in scenarios:
                agg = per.get(scenario)
                for c in columns:
                    key, _, decimals = _COLUMNS[c]
                    cells.append("n/a" if agg is None else _cell(agg, key, decimals, plus_minus))
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"
    if fmt == "csv":
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(
            ["method", "scenario", "n_runs", "n_episodes"] + [f"{k}_{stat}" for k in METRIC_NAMES for stat in ("mean", "std")]
        )
        for method, per in aggregated.items():
            for scenario in scenarios:
                if scenario not in per:
                    continue
                agg = per[scenario]
                stats = [repr(round(getattr(agg, stat)[k], 6)) for k in METRIC_NAMES for stat in ("mean", "std")]
                writer.writerow([method, scenario, agg.n_runs, agg.n_episodes, *stats])
        return buffer.getvalue()
    raise ValueError(f"fmt must be 'markdown' or 'csv', got {fmt!r}")
