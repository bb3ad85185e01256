"""Tables of a benchmark folder in the paper's format (Table I): Markdown, CSV and JSON, mean ± std over seeds.

Rows follow the paper's order (base policy, replay-buffer RL, incremental RL, then the ablation), with an extra
"best on validation" row per method when the runs selected a best model. ``table.md`` also holds the paper's
own Table I for comparison (:data:`PAPER_TABLE_I`).
"""

from __future__ import annotations

import glob
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from sb3_irrl.evaluation import (
    METRIC_NAMES,
    PAPER_COLUMNS,
    AggregateMetrics,
    NavigationMetrics,
    aggregate_metrics,
    format_table,
)
from sb3_irrl.experiments.methods import HUMAN_POLICY_LABELS, METHODS
from sb3_irrl.experiments.runner import RunSpec, read_json, write_json

__all__ = ["PAPER_TABLE_I", "load_runs", "metrics_from_dict", "runs_of", "table_rows", "write_tables"]

#: The paper's Table I (100,000 training episodes, 5 seeds, 500 test episodes): method -> pedestrians ->
#: metric -> (mean, std).
PAPER_TABLE_I: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    method: {
        crowd: dict(zip(("success_rate", "collision_rate", "nav_time", "return"), values))
        for crowd, values in zip(("sfm", "orca"), (row[:4], row[4:]))
    }
    for method, row in {
        "sfm": ((0.806, 0.0), (0.194, 0.0), (10.00, 0.0), (0.466, 0.0), (0.786, 0.0), (0.214, 0.0), (8.71, 0.0), (0.473, 0.0)),
        "sac": (
            (0.999, 0.002),
            (0.001, 0.002),
            (7.79, 0.01),
            (0.690, 0.001),
            (0.998, 0.001),
            (0.002, 0.001),
            (8.11, 0.06),
            (0.675, 0.001),
        ),
        "td3": (
            (1.000, 0.0),
            (0.000, 0.0),
            (7.78, 0.01),
            (0.691, 0.0),
            (0.993, 0.003),
            (0.007, 0.003),
            (8.23, 0.15),
            (0.668, 0.005),
        ),
        "ppo": (
            (0.966, 0.006),
            (0.034, 0.006),
            (8.10, 0.08),
            (0.651, 0.007),
            (0.985, 0.003),
            (0.014, 0.003),
            (8.73, 0.11),
            (0.645, 0.003),
        ),
        "stream_ac": (
            (0.911, 0.041),
            (0.086, 0.041),
            (12.30, 1.04),
            (0.502, 0.013),
            (0.906, 0.084),
            (0.093, 0.085),
            (14.11, 1.73),
            (0.455, 0.038),
        ),
        "sac1": (
            (0.825, 0.092),
            (0.169, 0.085),
            (9.71, 0.83),
            (0.485, 0.064),
            (0.914, 0.069),
            (0.084, 0.070),
            (9.56, 0.97),
            (0.554, 0.040),
        ),
        "td3_1": (
            (0.873, 0.049),
            (0.118, 0.061),
            (10.21, 2.31),
            (0.519, 0.039),
            (0.910, 0.032),
            (0.058, 0.037),
            (15.56, 3.48),
            (0.445, 0.053),
        ),
        "irrl": (
            (0.988, 0.003),
            (0.012, 0.003),
            (8.25, 0.12),
            (0.666, 0.006),
            (0.984, 0.006),
            (0.015, 0.006),
            (9.17, 0.18),
            (0.635, 0.006),
        ),
    }.items()
}


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


def metrics_from_dict(data: Mapping[str, Any]) -> NavigationMetrics:
    """A :class:`~sb3_irrl.evaluation.NavigationMetrics` (without episodes) from a ``run.json`` metrics dict."""
    return NavigationMetrics(
        success_rate=_number(data["success_rate"]),
        collision_rate=_number(data["collision_rate"]),
        timeout_rate=_number(data["timeout_rate"]),
        nav_time=_number(data["nav_time"]),
        return_=_number(data["return"]),
        crowdnav_return=_number(data.get("crowdnav_return")),
        n_episodes=int(_number(data["n_episodes"])),
    )


def load_runs(folder: str) -> list[dict[str, Any]]:
    """Every finished run (``runs/<human_policy>/<method>/seed<k>/run.json``) under ``folder``, in table order."""
    records = []
    for path in glob.glob(os.path.join(folder, "runs", "*", "*", "seed*", "run.json")):
        record = read_json(path)
        record["_dir"] = os.path.dirname(path)
        records.append(record)
    order = {name: i for i, name in enumerate(METHODS)}
    crowd_order = {name: i for i, name in enumerate(HUMAN_POLICY_LABELS)}
    records.sort(key=lambda r: (order.get(r["method"], 99), crowd_order.get(r["human_policy"], 99), r["seed"]))
    return records


def runs_of(records: Iterable[dict[str, Any]], specs: Sequence[RunSpec]) -> list[dict[str, Any]]:
    """The records of the runs in ``specs`` (same method, human_policy and seed)."""
    wanted = {(s.method, s.human_policy, s.seed) for s in specs}
    return [r for r in records if (r["method"], r["human_policy"], r["seed"]) in wanted]


def table_rows(records: Iterable[dict[str, Any]]) -> dict[str, dict[str, list[NavigationMetrics]]]:
    """Row label -> scenario label -> one final-evaluation metrics per seed (plus "best on validation" rows)."""
    rows: dict[str, dict[str, list[NavigationMetrics]]] = {}
    best_rows: dict[str, dict[str, list[NavigationMetrics]]] = {}
    for record in records:
        label = METHODS[record["method"]].label if record["method"] in METHODS else record["method"]
        scenario = HUMAN_POLICY_LABELS.get(record["human_policy"], record["human_policy"])
        rows.setdefault(label, {}).setdefault(scenario, []).append(metrics_from_dict(record["final"]))
        if record.get("best"):
            best_rows.setdefault(label, {}).setdefault(scenario, []).append(metrics_from_dict(record["best"]["final"]))
    ordered: dict[str, dict[str, list[NavigationMetrics]]] = {}
    for label, per in rows.items():
        ordered[label] = per
        if label in best_rows:
            ordered[f"{label}, best on validation"] = best_rows[label]
    return ordered


def _paper_rows() -> dict[str, dict[str, AggregateMetrics]]:
    rows: dict[str, dict[str, AggregateMetrics]] = {}
    for method, per_crowd in PAPER_TABLE_I.items():
        rows[METHODS[method].label] = {}
        for crowd, values in per_crowd.items():
            mean = dict.fromkeys(METRIC_NAMES, math.nan)
            std = dict.fromkeys(METRIC_NAMES, math.nan)
            for key, (m, s) in values.items():
                mean[key], std[key] = m, s
            rows[METHODS[method].label][HUMAN_POLICY_LABELS[crowd]] = AggregateMetrics(
                mean=mean, std=std, n_runs=5, n_episodes=2500
            )
    return rows


def _budget_summary(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    learners = [r for r in records if r["config"].get("algo") is not None]
    budgets = [r["config"]["budget"] for r in learners]

    def values(key: str) -> list[Any]:
        return sorted({b[key] for b in budgets if b.get(key) is not None})

    seeds = sorted({r["seed"] for r in learners})
    return {
        "training_episodes": values("episodes"),
        "eval_every": values("eval_every"),
        "eval_episodes": values("eval_episodes"),
        "final_episodes": sorted({r["config"]["budget"]["final_episodes"] for r in records}),
        "seeds": seeds,
        "steps": {f"{r['method']}/{r['human_policy']}/seed{r['seed']}": r.get("steps") for r in learners},
        "train_s": {
            f"{r['method']}/{r['human_policy']}/seed{r['seed']}": r.get("timing", {}).get("train_s") for r in learners
        },
    }


def _budget_text(summary: Mapping[str, Any]) -> str:
    def join(values: Sequence[Any]) -> str:
        return "/".join(str(v) for v in values) if values else "-"

    return (
        f"Budget: {join(summary['training_episodes'])} training episodes per run, seeds {join(summary['seeds'])}; "
        f"curves every {join(summary['eval_every'])} episodes on {join(summary['eval_episodes'])} test cases; "
        f"final evaluation on {join(summary['final_episodes'])} test cases (CrowdNav test cases from 0). "
        "The base controller is deterministic: one run. Mean ± std over seeds (population std)."
    )


def write_tables(records: Sequence[dict[str, Any]], folder: str, columns: Sequence[str] = PAPER_COLUMNS) -> dict[str, str]:
    """Write ``table.md``, ``table.csv`` and ``table.json`` of ``records`` into ``folder``.

    :param records: finished runs (:func:`load_runs`)
    :param folder: output folder
    :param columns: Markdown columns per pedestrian model (default: the paper's four)
    :return: format -> path
    """
    if not records:
        raise ValueError(f"no finished runs to tabulate in {folder}")
    rows = table_rows(records)
    scenarios = [HUMAN_POLICY_LABELS[c] for c in HUMAN_POLICY_LABELS if any(r["human_policy"] == c for r in records)]
    summary = _budget_summary(records)
    markdown = format_table(rows, fmt="markdown", columns=columns, scenarios=scenarios)
    paper = format_table(_paper_rows(), fmt="markdown", columns=columns, scenarios=list(HUMAN_POLICY_LABELS.values()))
    paths = {
        "md": os.path.join(folder, "table.md"),
        "csv": os.path.join(folder, "table.csv"),
        "json": os.path.join(folder, "table.json"),
    }
    os.makedirs(folder, exist_ok=True)
    with open(paths["md"], "w", encoding="utf-8") as file:
        file.write("## Measured\n\n" + _budget_text(summary) + "\n\n" + markdown)
        file.write("\n## Paper (Table I: 100,000 training episodes, 5 seeds, 500 test episodes)\n\n" + paper)
    with open(paths["csv"], "w", encoding="utf-8") as file:
        file.write(format_table(rows, fmt="csv", scenarios=scenarios))
    json_rows = []
    for label, per in rows.items():
        for scenario, runs in per.items():
            agg = aggregate_metrics(runs)
            json_rows.append(
                {
                    "label": label,
                    "scenario": scenario,
                    "n_runs": agg.n_runs,
                    "n_episodes": agg.n_episodes,
                    "mean": agg.mean,
                    "std": agg.std,
                }
            )
    per_run = [
        {
            "method": r["method"],
            "human_policy": r["human_policy"],
            "seed": r["seed"],
            "episodes": r.get("episodes"),
            "steps": r.get("steps"),
            "final": r["final"],
            "best": None if not r.get("best") else {"episodes": r["best"]["episodes"], "final": r["best"]["final"]},
        }
        for r in records
    ]
    paper_json = {
        m: {c: {k: {"mean": v[0], "std": v[1]} for k, v in per.items()} for c, per in pc.items()}
        for m, pc in PAPER_TABLE_I.items()
    }
    write_json(paths["json"], {"budget": summary, "rows": json_rows, "runs": per_run, "paper": paper_json})
    return paths
