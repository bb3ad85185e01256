"""IRRL: Incremental Residual Reinforcement Learning."""

from sb3_irrl.algorithms.irrl.batched import BatchedIRRL
from sb3_irrl.algorithms.irrl.irrl import IRRL
from sb3_irrl.algorithms.irrl.policies import GNNPolicy, IRRLPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["IRRL", "BatchedIRRL", "GNNPolicy", "IRRLPolicy", "MlpPolicy", "MultiInputPolicy"]
