"""Stock SB3 SAC, TD3 and PPO that also know the ``"GNNPolicy"`` alias (rl-zoo3 cannot name a class in YAML).

Nothing else differs from SB3: a model they save is a plain SB3 zip that ``stable_baselines3.SAC.load`` (etc.)
loads, the policy class being stored by reference (``sb3_irrl`` must be importable).
"""

from typing import ClassVar

from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy

from sb3_irrl.algorithms.irrl import IRRL
from sb3_irrl.algorithms.sac1 import SAC1
from sb3_irrl.algorithms.sac1 import GNNPolicy as SACGNNPolicy
from sb3_irrl.algorithms.stream_ac import StreamAC
from sb3_irrl.algorithms.td3_1 import TD3_1
from sb3_irrl.algorithms.td3_1 import GNNPolicy as TD3GNNPolicy
from sb3_irrl.policies.residual_start import GNNActorCriticPolicy

__all__ = ["ALGORITHMS", "ZooPPO", "ZooSAC", "ZooTD3"]


class ZooSAC(SAC):
    """
    Stock SB3 :class:`~stable_baselines3.SAC` that also knows ``"GNNPolicy"`` (the residual-start SAC policy with
    the GATv2 extractor, :class:`sb3_irrl.algorithms.sac1.policies.GNNPolicy`), because rl-zoo3 cannot name a
    class in YAML. Nothing else differs: a model it saves is a plain SAC zip, ``stable_baselines3.SAC.load``
    loads it (the policy class is stored by reference, ``sb3_irrl`` must be importable).
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {**SAC.policy_aliases, "GNNPolicy": SACGNNPolicy}


class ZooTD3(TD3):
    """
    Stock SB3 :class:`~stable_baselines3.TD3` that also knows ``"GNNPolicy"``
    (:class:`sb3_irrl.algorithms.td3_1.policies.GNNPolicy`). A saved model loads with ``stable_baselines3.TD3.load``.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {**TD3.policy_aliases, "GNNPolicy": TD3GNNPolicy}


class ZooPPO(PPO):
    """
    Stock SB3 :class:`~stable_baselines3.PPO` that also knows ``"GNNPolicy"``
    (:class:`sb3_irrl.policies.GNNActorCriticPolicy`). A saved model loads with ``stable_baselines3.PPO.load``.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {**PPO.policy_aliases, "GNNPolicy": GNNActorCriticPolicy}


#: The algorithms of the zoo configs and the experiments (``--algo`` name -> class); sac/td3/ppo replace rl-zoo3's stock
#: entries by subclasses that only add the ``"GNNPolicy"`` alias.
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {
    "irrl": IRRL,
    "sac1": SAC1,
    "td3_1": TD3_1,
    "stream_ac": StreamAC,
    "sac": ZooSAC,
    "td3": ZooTD3,
    "ppo": ZooPPO,
}
