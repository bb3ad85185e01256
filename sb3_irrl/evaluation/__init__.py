"""Navigation evaluation: the paper's metrics (Table I) on the CrowdNav test cases.

* :mod:`~sb3_irrl.evaluation.metrics`: the metrics of a set of episodes (:func:`summarize_episodes`) and over
  runs (:func:`aggregate_metrics`)
* :mod:`~sb3_irrl.evaluation.rollout`: a model or a controller run on the test cases (:func:`evaluate_navigation`)
* :mod:`~sb3_irrl.evaluation.tables`: tables in the paper's format (:func:`format_table`)
"""

from sb3_irrl.evaluation.metrics import (
    METRIC_NAMES,
    AggregateMetrics,
    EpisodeRecord,
    NavigationMetrics,
    aggregate_metrics,
    summarize_episodes,
)
from sb3_irrl.evaluation.rollout import evaluate_navigation
from sb3_irrl.evaluation.tables import PAPER_COLUMNS, TABLE_COLUMNS, format_table

#: The former private name of :data:`~sb3_irrl.evaluation.tables.TABLE_COLUMNS`, for code that imported it.
_COLUMNS = TABLE_COLUMNS

__all__ = [
    "METRIC_NAMES",
    "PAPER_COLUMNS",
    "TABLE_COLUMNS",
    "AggregateMetrics",
    "EpisodeRecord",
    "NavigationMetrics",
    "aggregate_metrics",
    "evaluate_navigation",
    "format_table",
    "summarize_episodes",
]
