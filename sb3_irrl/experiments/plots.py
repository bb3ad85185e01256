"""Figures of a benchmark folder (PNG, matplotlib Agg).

* ``learning_curves.png``: return and success rate on the evaluation cases vs training episodes, every learning
  method, mean and a ±std band over seeds, the SFM base as a dashed line; one column per pedestrian model;
* ``incremental_methods.png``: the paper's figure, return curves of IRRL, SAC-1, TD3-1 and Stream AC(λ), SFM
  pedestrians left, ORCA right;
* ``residual_ablation.png``: IRRL vs IRRL without the residual framework (return and success rate);
* ``trajectories_<human_policy>.png``: IRRL (first seed) and the SFM base on the same test cases, chosen from the
  final evaluations: one where the base fails and IRRL succeeds, one where IRRL arrives earliest relative to the base.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_irrl.experiments.methods import HUMAN_POLICY_LABELS, METHODS, build_envs, load_model

__all__ = ["INCREMENTAL", "make_figures", "pick_trajectory_cases"]

#: The methods of the paper's incremental-methods figure.
INCREMENTAL: tuple[str, ...] = ("irrl", "sac1", "td3_1", "stream_ac")

_COLOURS = {
    "irrl": "tab:red",
    "irrl_no_residual": "tab:purple",
    "sac1": "tab:blue",
    "td3_1": "tab:green",
    "stream_ac": "tab:orange",
    "sac": "tab:cyan",
    "td3": "tab:olive",
    "ppo": "tab:brown",
}
_KEYS = {"return": "return", "success_rate": "success rate"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _value(entry: dict[str, Any], key: str) -> float:
    value = entry.get(key)
    return math.nan if value is None else float(value)


def _curves(records: Sequence[dict[str, Any]], method: str, crowd: str, key: str) -> tuple[np.ndarray, np.ndarray] | None:
    """Episodes and (n_seeds, n_points) values at the curve points every seed has."""
    runs = [r for r in records if r["method"] == method and r["human_policy"] == crowd and r.get("curve")]
    if not runs:
        return None
    common = sorted(set.intersection(*({e["episodes"] for e in r["curve"]} for r in runs)))
    if not common:
        return None
    values = np.array([[_value(next(e for e in r["curve"] if e["episodes"] == x), key) for x in common] for r in runs])
    return np.array(common), values


def _base_value(records: Sequence[dict[str, Any]], crowd: str, key: str) -> float | None:
    for record in records:
        if record["method"] == "sfm" and record["human_policy"] == crowd and "curve_reference" in record:
            return _value(record["curve_reference"], key)
    return None


def _draw(ax: Any, records: Sequence[dict[str, Any]], methods: Sequence[str], crowd: str, key: str) -> int:
    drawn = 0
    for method in methods:
        curves = _curves(records, method, crowd, key)
        if curves is None:
            continue
        episodes, values = curves
        mean = np.nanmean(values, axis=0)
        colour = _COLOURS.get(method)
        label = f"{METHODS[method].label} ({values.shape[0]} seed{'s' if values.shape[0] > 1 else ''})"
        (line,) = ax.plot(episodes, mean, color=colour, label=label, linewidth=1.5)
        if values.shape[0] > 1:
            std = np.nanstd(values, axis=0)
            ax.fill_between(episodes, mean - std, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
        drawn += 1
    base = _base_value(records, crowd, key)
    if base is not None and math.isfinite(base):
        ax.axhline(base, color="black", linestyle="--", linewidth=1.0, label="SFM (base policy)")
    n_cases = sorted({r["config"]["budget"]["eval_episodes"] for r in records if r["human_policy"] == crowd})
    ax.set_xlabel("training episodes")
    ax.set_ylabel(f"{_KEYS[key]} ({'/'.join(map(str, n_cases))} test cases)")
    ax.set_title(HUMAN_POLICY_LABELS[crowd])
    ax.grid(alpha=0.3)
    return drawn


def _crowds(records: Sequence[dict[str, Any]]) -> list[str]:
    return [c for c in HUMAN_POLICY_LABELS if any(r["human_policy"] == c for r in records)]


def _figure(
    records: Sequence[dict[str, Any]], methods: Sequence[str], keys: Sequence[str], path: str, title: str
) -> str | None:
    crowds = _crowds(records)
    if not crowds:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(len(keys), len(crowds), figsize=(5.5 * len(crowds), 3.8 * len(keys)), squeeze=False)
    for row, key in enumerate(keys):
        for col, crowd in enumerate(crowds):
            _draw(axes[row][col], records, methods, crowd, key)
    legend: dict[str, Any] = {}
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    fig.suptitle(title)
    columns = 3 if len(crowds) > 1 else 2
    legend_rows = -(-max(len(legend), 1) // columns)
    height = fig.get_figheight()
    bottom = min(0.4, (0.2 * legend_rows + 0.15) / height)
    if legend:
        fig.legend(list(legend.values()), list(legend), loc="lower center", ncol=columns, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0.0, bottom, 1.0, 1.0))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path  # written even when a method is missing: the legend tells which ones are there


def pick_trajectory_cases(base: dict[str, Any], learner: dict[str, Any], n: int = 2) -> list[int]:
    """Test cases to draw: where the base fails and the learner succeeds, then where the learner arrives earliest
    relative to the base (both succeed), then the first cases.

    :param base: the ``run.json`` record of the base controller
    :param learner: the ``run.json`` record of the learner
    :param n: number of cases
    """
    base_eps = {e["case"]: e for e in base.get("final_episodes", [])}
    learner_eps = {e["case"]: e for e in learner.get("final_episodes", [])}
    common = sorted(set(base_eps) & set(learner_eps))
    picked: list[int] = []
    rescued = [k for k in common if base_eps[k]["outcome"] != "success" and learner_eps[k]["outcome"] == "success"]
    picked.extend(rescued[:1])
    both = [k for k in common if base_eps[k]["outcome"] == "success" and learner_eps[k]["outcome"] == "success"]
    both.sort(key=lambda k: learner_eps[k]["time"] - base_eps[k]["time"])
    picked.extend(k for k in both if k not in picked)
    picked.extend(k for k in common if k not in picked)
    return picked[:n] if picked else list(range(n))


def _trajectory_figure(records: Sequence[dict[str, Any]], crowd: str, path: str, n_cases: int = 2) -> str | None:
    from sb3_irrl.controllers import SocialForcePolicy
    from sb3_irrl.envs.rendering import plot_trajectory
    from sb3_irrl.evaluation import evaluate_navigation

    base = next((r for r in records if r["method"] == "sfm" and r["human_policy"] == crowd), None)
    learners = sorted((r for r in records if r["method"] == "irrl" and r["human_policy"] == crowd), key=lambda r: r["seed"])
    if base is None or not learners:
        return None
    learner = learners[0]
    model_path = os.path.join(learner["_dir"], learner.get("model", "model.zip"))
    if not os.path.isfile(model_path):
        return None
    budget = learner["config"]["budget"]
    model = load_model(METHODS["irrl"], model_path)
    learner_env = build_envs(
        METHODS["irrl"], crowd, config=budget.get("config"), wrapper_overrides=budget.get("wrapper_kwargs") or {}
    )
    base_env = build_envs(METHODS["sfm"], crowd)
    cases = pick_trajectory_cases(base, learner, n_cases)
    plt = _pyplot()
    fig, axes = plt.subplots(len(cases), 2, figsize=(10, 5 * len(cases)), squeeze=False)
    for row, case in enumerate(cases):
        for col, (name, policy, env) in enumerate(
            (("SFM (base policy)", SocialForcePolicy(), base_env), (f"IRRL (seed {learner['seed']})", model, learner_env))
        ):
            result = evaluate_navigation(policy, env, cases=[case])
            record = result.episodes[0]
            title = f"{name}, case {case}: {record.outcome}" + (
                f", {record.time:.2f} s" if record.outcome == "success" else ""
            )
            plot_trajectory(env.unwrapped, ax=axes[row][col], title=title)  # type: ignore[arg-type]
    fig.suptitle(f"Trajectories, {HUMAN_POLICY_LABELS[crowd]} (robot black, pedestrians coloured, dots every second)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def make_figures(records: Sequence[dict[str, Any]], folder: str, trajectories: bool = True) -> list[str]:
    """Write every figure of ``records`` into ``folder``; returns the paths written.

    :param records: finished runs (:func:`sb3_irrl.experiments.report.load_runs`, with their ``_dir``)
    :param folder: output folder
    :param trajectories: also simulate and draw the trajectory comparisons (loads the IRRL model)
    """
    if not records:
        raise ValueError("no finished runs to plot")
    os.makedirs(folder, exist_ok=True)
    learners = [m for m in METHODS if METHODS[m].algo is not None and any(r["method"] == m for r in records)]
    written = []
    for methods, keys, name, title in (
        (learners, ("return", "success_rate"), "learning_curves.png", "Learning curves (mean ± std over seeds)"),
        (INCREMENTAL, ("return",), "incremental_methods.png", "Incremental methods: return during training"),
        (
            ("irrl", "irrl_no_residual"),
            ("return", "success_rate"),
            "residual_ablation.png",
            "IRRL with and without the residual",
        ),
    ):
        path = _figure(records, methods, keys, os.path.join(folder, name), title)
        if path is not None:
            written.append(path)
    if trajectories:
        for crowd in _crowds(records):
            path = _trajectory_figure(records, crowd, os.path.join(folder, f"trajectories_{crowd}.png"))
            if path is not None:
                written.append(path)
    return written
