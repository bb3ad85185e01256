"""Gymnasium wrappers: the residual-action wrapper that lets any SB3 algorithm learn on top of a base controller."""

from sb3_irrl.wrappers.residual import (
    BASE_POLICIES,
    DEFAULT_RESIDUAL_FRACTION,
    ResidualActionWrapper,
    clip_norm,
    make_base_policy,
)

__all__ = ["BASE_POLICIES", "DEFAULT_RESIDUAL_FRACTION", "ResidualActionWrapper", "clip_norm", "make_base_policy"]
