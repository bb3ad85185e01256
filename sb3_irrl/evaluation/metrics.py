"""Navigation metrics: the paper's metrics (Table I) of a set of episodes, and their mean and spread over runs.

Success / collision / timeout rates and navigation time are those of CrowdNav's ``explorer.py``
(navigation time = mean time of the successful episodes). ``return`` is the per-step discounted return
``sum_t gamma^t r_t`` with ``gamma = 0.99`` from ``t = 0``, which fits the paper's figures;
``crowdnav_return`` is CrowdNav's own "total reward" ``sum_t 0.9^(t * dt * v_pref) r_t`` (maximum
0.454 in the circle-crossing scenario), reported under its own name.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "METRIC_NAMES",
    "AggregateMetrics",
    "EpisodeRecord",
    "NavigationMetrics",
    "aggregate_metrics",
    "summarize_episodes",
]

#: Metric keys of :meth:`NavigationMetrics.as_dict` / :class:`AggregateMetrics`, in table order.
METRIC_NAMES: tuple[str, ...] = ("success_rate", "collision_rate", "timeout_rate", "nav_time", "return", "crowdnav_return")
_OUTCOMES = ("success", "collision", "timeout")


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
