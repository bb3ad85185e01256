"""Policies and network pieces: the GATv2 crowd encoder and the residual-start policies for stock SB3.

IRRL's actor and critic live with IRRL (:mod:`sb3_irrl.algorithms.irrl.actor_critic`).
"""

from sb3_irrl.policies.extractors import CrowdMLPExtractor, GATv2Extractor, NodeTypeEmbedding, check_crowd_space
from sb3_irrl.policies.gatv2 import DenseGATv2Conv
from sb3_irrl.policies.residual_start import (
    GNNActorCriticPolicy,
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
    "GNNActorCriticPolicy",
    "NodeTypeEmbedding",
    "ResidualActorCriticPolicy",
    "ResidualSACPolicy",
    "ResidualTD3Policy",
    "check_crowd_space",
    "last_linear",
    "zero_init_residual",
]
