"""Tables in the format of the paper's Table I (Markdown ``mean ± std`` cells, or CSV)."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence

from sb3_irrl.evaluation.metrics import METRIC_NAMES, AggregateMetrics, NavigationMetrics, aggregate_metrics

__all__ = ["PAPER_COLUMNS", "TABLE_COLUMNS", "format_table"]

#: Table column key -> (metric key, header, decimals).
TABLE_COLUMNS: dict[str, tuple[str, str, int]] = {
    "success": ("success_rate", "Success ↑", 3),
    "collision": ("collision_rate", "Collision ↓", 3),
    "timeout": ("timeout_rate", "Timeout ↓", 3),
    "time": ("nav_time", "Exec. time [s] ↓", 2),
    "return": ("return", "Return ↑", 3),
    "crowdnav_return": ("crowdnav_return", "CrowdNav return ↑", 3),
}
#: The columns of the paper's Table I.
PAPER_COLUMNS: tuple[str, ...] = ("success", "collision", "time", "return")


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
    unknown = [c for c in columns if c not in TABLE_COLUMNS]
    if unknown:
        raise ValueError(f"unknown table columns {unknown}; choose from {sorted(TABLE_COLUMNS)}")
    if not rows:
        raise ValueError("format_table needs at least one row")
    if scenarios is None:
        order: list[str] = []
        for per_scenario in rows.values():
            order.extend(s for s in per_scenario if s not in order)
        scenarios = order
    aggregated = {method: {s: _as_aggregate(v) for s, v in per.items()} for method, per in rows.items()}

    if fmt == "markdown":
        header = ["Method"] + [f"{scenario}: {TABLE_COLUMNS[c][1]}" for scenario in scenarios for c in columns]
        lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + [":-:"] * (len(header) - 1)) + "|"]
        for method, per in aggregated.items():
            cells = [method]
            for scenario in scenarios:
                agg = per.get(scenario)
                for c in columns:
                    key, _, decimals = TABLE_COLUMNS[c]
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
