"""The files of the online-learning workflow (:mod:`sb3_irrl.experiments.online`): ``episodes.csv`` rows, atomic
writes and checkpoints, and the paper's Table II."""

from __future__ import annotations

import csv
import math
import os
import tempfile
import time
from typing import Any

import numpy as np

from sb3_irrl.evaluation import EpisodeRecord, NavigationMetrics

__all__ = [
    "CSV_FIELDS",
    "PHASES",
    "EpisodeLog",
    "atomic_write",
    "format_table_ii",
    "read_rows",
    "record_from_row",
    "save_model_atomically",
    "write_rows",
]

#: columns of ``episodes.csv``
CSV_FIELDS = (
    "phase",
    "index",
    "outcome",
    "counted",
    "steps",
    "nav_time",
    "return",
    "sum_reward",
    "min_dist",
    "collided_with",
    "latency_p50_ms",
    "latency_p99_ms",
    "latency_max_ms",
    "late_steps",
    "invalid_actions",
    "max_detected",
    "max_dropped",
    "wall_seconds",
    "timesteps",
    "bag",
)
PHASES = ("before", "learn", "after")


# ---------------------------------------------------------------------------------------------- files
def atomic_write(path: str, text: str) -> None:
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp_")
    with os.fdopen(fd, "w", encoding="utf-8") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    fsync_dir(directory)


def fsync_dir(directory: str) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def save_model_atomically(model: Any, path: str) -> None:
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp_", suffix=".zip")
    os.close(fd)
    model.save(tmp)
    with open(tmp, "rb") as handle:
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    fsync_dir(directory)


def read_rows(path: str) -> list[dict[str, str]]:
    if not os.path.exists(path):
        return []
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def write_rows(path: str, rows: list[dict[str, Any]]) -> None:
    from io import StringIO

    buffer = StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(CSV_FIELDS), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: row.get(k, "") for k in CSV_FIELDS})
    atomic_write(path, buffer.getvalue())


# ---------------------------------------------------------------------------------------------- episodes
class EpisodeLog:
    """Per-step bookkeeping of one episode (from the env's ``info``)."""

    def __init__(self, env: Any) -> None:
        self.env = env
        self.rewards: list[float] = []
        self.min_dist = math.inf
        self.outcome: str | None = None
        self.nav_time = math.nan
        self.collided_with = ""
        self.max_detected = 0
        self.max_dropped = 0
        self.invalid = 0
        self.late = 0
        self.latencies: list[float] = []
        self.started = time.monotonic()

    def add(self, reward: float, info: dict[str, Any]) -> None:
        self.rewards.append(float(reward))
        self.min_dist = min(self.min_dist, float(info.get("min_dist", math.inf)))
        self.max_detected = max(self.max_detected, int(info.get("n_detected", 0)))
        self.max_dropped = max(self.max_dropped, int(info.get("n_humans_dropped", 0)))
        self.invalid += int(bool(info.get("invalid_action", False)))
        self.late += int(bool(info.get("late", False)))
        if "control_latency" in info:
            self.latencies.append(float(info["control_latency"]))
        if info.get("outcome") is not None:
            self.outcome = str(info["outcome"])
            self.nav_time = float(info.get("nav_time", math.nan))
            self.collided_with = str(info.get("collided_with", ""))

    def row(self, phase: str, index: int, timesteps: int, bag: str) -> dict[str, Any]:
        lat = np.asarray(self.latencies) * 1e3 if self.latencies else np.array([math.nan])
        counted = self.outcome in ("success", "collision", "timeout")
        record = self.record() if counted else None
        return {
            "phase": phase,
            "index": index,
            "outcome": self.outcome or "unfinished",
            "counted": int(counted),
            "steps": len(self.rewards),
            "nav_time": f"{self.nav_time:.3f}",
            "return": f"{record.discounted_return:.6f}" if record else "",
            "sum_reward": f"{sum(self.rewards):.6f}",
            "min_dist": f"{self.min_dist:.4f}",
            "collided_with": self.collided_with,
            "latency_p50_ms": f"{np.percentile(lat, 50):.3f}",
            "latency_p99_ms": f"{np.percentile(lat, 99):.3f}",
            "latency_max_ms": f"{np.max(lat):.3f}",
            "late_steps": self.late,
            "invalid_actions": self.invalid,
            "max_detected": self.max_detected,
            "max_dropped": self.max_dropped,
            "wall_seconds": f"{time.monotonic() - self.started:.2f}",
            "timesteps": timesteps,
            "bag": bag,
        }

    def record(self) -> EpisodeRecord:
        assert self.outcome is not None
        return EpisodeRecord.from_rewards(
            self.rewards,
            self.outcome,
            time=self.nav_time,
            time_step=self.env.time_step,
            v_pref=self.env.v_pref,
            min_dist=self.min_dist,
        )


def record_from_row(row: dict[str, str], time_step: float, v_pref: float) -> EpisodeRecord | None:
    """Rebuild the metrics record of a counted CSV row (rewards are not stored: the return is)."""
    if str(row.get("counted")) != "1":
        return None
    steps = int(row["steps"])
    return EpisodeRecord(
        case=None,
        outcome=row["outcome"],
        steps=steps,
        time=float(row["nav_time"]),
        rewards=(),
        discounted_return=float(row["return"]),
        crowdnav_return=math.nan,
        min_dist=float(row["min_dist"]),
    )


def format_table_ii(results: dict[str, NavigationMetrics], environment: str, fmt: str = "markdown") -> str:
    """The paper's Table II: rows ``Before``/``After``, columns success, collision, exec. time, return.

    :param results: ``{"Before": metrics, "After": metrics}`` (either may be missing)
    :param environment: the environment label (``"virtual pedestrians"``)
    :param fmt: ``"markdown"`` or ``"csv"``
    """
    header = ["Environment", "Method", "Success ↑", "Collision ↓", "Exec. time [s] ↓", "Return ↑"]
    rows = []
    for i, (method, m) in enumerate(results.items()):
        label = f"{environment}, {m.n_episodes} trials" if i == 0 else ""
        rows.append(
            [label, method, f"{m.success_rate:.3f}", f"{m.collision_rate:.3f}", f"{m.nav_time:.2f}", f"{m.return_:.3f}"]
        )
    if fmt == "csv":
        lines = ["environment,method,n_episodes,success_rate,collision_rate,nav_time,return"]
        for method, m in results.items():
            lines.append(
                f"{environment},{method},{m.n_episodes},{m.success_rate:.6f},{m.collision_rate:.6f},{m.nav_time:.6f},{m.return_:.6f}"
            )
        return "\n".join(lines) + "\n"
    out = ["| " + " | ".join(header) + " |", "|---|---|:-:|:-:|:-:|:-:|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out) + "\n"
