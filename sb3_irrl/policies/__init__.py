"""Policies and network pieces: the GATv2 crowd encoder, residual-start policies for stock SB3, IRRL actor/critic."""

# --- crowd encoder and residual start for stock SB3 (gatv2.py, extractors.py, residual_start.py) ---
from sb3_irrl.policies.extractors import CrowdMLPExtractor, GATv2Extractor, NodeTypeEmbedding, check_crowd_space
from sb3_irrl.policies.gatv2 import DenseGATv2Conv
from sb3_irrl.policies.residual_start import (
    ResidualActorCriticPolicy,
    ResidualSACPolicy,
    ResidualTD3Policy,
    last_linear,
    zero_init_residual,
)

__all__ = [
    "CrowdMLPExtractor",
    "DenseGATv2Conv",
    "GATv2Extractor",
    "NodeTypeEmbedding",
    "ResidualActorCriticPolicy",
    "ResidualSACPolicy",
    "ResidualTD3Policy",
    "check_crowd_space",
    "last_linear",
    "zero_init_residual",
]

# --- IRRL actor/critic pieces (actor_critic.py): re-exported from its own __all__ ---
from sb3_irrl.policies import actor_critic as _actor_critic
from sb3_irrl.policies.actor_critic import *  # noqa: F403

__all__ += list(_actor_critic.__all__)
