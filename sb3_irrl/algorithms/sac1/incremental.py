"""Old location of :mod:`sb3_irrl.common.incremental` (kept importable)."""

from sb3_irrl.common.incremental import INCREMENTAL_SETTINGS, LatestTransitionMixin

__all__ = ["INCREMENTAL_SETTINGS", "LatestTransitionMixin"]
