"""A residual policy starts from its base: stock SB3 SAC / TD3 / PPO with a zero-initialised action-mean layer.

Residual policy learning (Silver et al. 2018) zero-initialises the last layer of the residual policy so that an
untrained agent executes exactly its base controller. With the residual-action wrapper
(:class:`sb3_irrl.wrappers.ResidualActionWrapper`, symmetric residual box ``[-s, s]``) this makes the
deterministic residual exactly zero at initialisation:

* SAC: the mean layer outputs 0, ``tanh(0) = 0``, rescaled to the box centre ``0``; stochastic actions are
  still sampled around it (``log_std`` is untouched unless ``log_std_init`` is given);
* TD3: the last ``Linear`` before the ``tanh`` outputs 0 (the target actor is synchronised); exploration noise is
  added by the algorithm as usual;
* PPO: the Gaussian mean (``action_net``) is 0; sampled actions have the policy's ``log_std``.

Without this start a randomly initialised residual can destroy a good base controller at the first step (a
stock SAC on a goal-reaching task with a biased base fell from 0.98 success to 0 and had not recovered after
30,000 steps). Use either the policy classes
(``SAC(ResidualSACPolicy, env, policy_kwargs=...)``) or :func:`zero_init_residual` on a freshly built model.
Both only zero the mean layer; everything else keeps SB3's initialisation, and gradients still reach the zeroed
layer (its input is the non-zero latent).
"""

from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy, MultiInputActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.sac.policies import Actor as SACActor
from stable_baselines3.sac.policies import MultiInputPolicy as SACMultiInputPolicy
from stable_baselines3.sac.policies import SACPolicy
from stable_baselines3.td3.policies import Actor as TD3Actor
from stable_baselines3.td3.policies import MultiInputPolicy as TD3MultiInputPolicy
from stable_baselines3.td3.policies import TD3Policy
from torch import nn

from sb3_irrl.policies.extractors import GATv2Extractor

__all__ = [
    "GNNActorCriticPolicy",
    "ResidualActorCriticPolicy",
    "ResidualSACPolicy",
    "ResidualTD3Policy",
    "last_linear",
    "zero_init_residual",
]


def last_linear(module: nn.Module) -> nn.Linear:
    """
    The last ``nn.Linear`` of ``module`` in registration order (the module itself if it is one).

    :param module: e.g. SAC's ``actor.mu`` or TD3's ``actor.mu`` (``Sequential(..., Linear, Tanh)``).
    """
    if isinstance(module, nn.Linear):
        return module
    linears = [m for m in module.modules() if isinstance(m, nn.Linear)]
    if not linears:
        raise ValueError(f"no nn.Linear layer found in {type(module).__name__}")
    return linears[-1]


@torch.no_grad()
def _zero_linear(layer: nn.Linear) -> None:
    layer.weight.zero_()
    if layer.bias is not None:
        layer.bias.zero_()


@torch.no_grad()
def _zero_sac_actor(actor: SACActor, log_std_init: float | None = None) -> None:
    _zero_linear(last_linear(actor.mu))
    if log_std_init is not None:
        if isinstance(actor.log_std, nn.Linear):
            actor.log_std.weight.zero_()
            actor.log_std.bias.fill_(log_std_init)
        else:  # gSDE: log_std is a parameter
            actor.log_std.fill_(log_std_init)


def zero_init_residual(model: Any, log_std_init: float | None = None) -> None:
    """
    Zero-initialise the action-mean layer of an SB3 SAC / TD3 / PPO model (or of its policy), in place.

    Call it right after constructing the model, before learning (optimizer states are not touched).

    :param model: An SB3 algorithm (``model.policy`` is used) or a ``SACPolicy`` / ``TD3Policy`` /
        ``ActorCriticPolicy``.
    :param log_std_init: Optionally also start the exploration noise at ``std = exp(log_std_init)``: SAC's
        state-dependent ``log_std`` layer becomes the constant ``log_std_init``; PPO's ``log_std`` parameter is
        filled with it. Not used by TD3 (its noise is set by the algorithm's ``action_noise``).
    """
    policy = getattr(model, "policy", model)
    if isinstance(policy, SACPolicy):
        _zero_sac_actor(policy.actor, log_std_init)
    elif isinstance(policy, TD3Policy):
        _zero_linear(last_linear(policy.actor.mu))
        policy.actor_target.load_state_dict(policy.actor.state_dict())
    elif isinstance(policy, ActorCriticPolicy):
        if not isinstance(policy.action_net, nn.Linear):
            raise ValueError("zero_init_residual supports ActorCriticPolicy with a Linear action_net (Box actions)")
        _zero_linear(policy.action_net)
        if log_std_init is not None:
            with torch.no_grad():
                policy.log_std.fill_(log_std_init)
    else:
        raise ValueError(f"zero_init_residual supports SAC, TD3 and PPO/A2C policies, got {type(policy).__name__}")


class ResidualSACPolicy(SACMultiInputPolicy):
    """SAC ``MultiInputPolicy`` whose actor mean layer starts at zero (deterministic residual exactly 0)."""

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> SACActor:
        actor = super().make_actor(features_extractor)
        _zero_sac_actor(actor)
        return actor


class ResidualTD3Policy(TD3MultiInputPolicy):
    """TD3 ``MultiInputPolicy`` whose actor (and target actor) output layer starts at zero."""

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> TD3Actor:
        actor = super().make_actor(features_extractor)
        _zero_linear(last_linear(actor.mu))
        return actor


class ResidualActorCriticPolicy(MultiInputActorCriticPolicy):
    """PPO/A2C ``MultiInputPolicy`` whose Gaussian mean layer (``action_net``) starts at zero (after ortho init)."""

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        if not isinstance(self.action_net, nn.Linear):
            raise ValueError("ResidualActorCriticPolicy needs a Box action space (Gaussian action_net)")
        _zero_linear(self.action_net)


class GNNActorCriticPolicy(ResidualActorCriticPolicy):
    """
    PPO/A2C policy for the residual crowd environment: :class:`ResidualActorCriticPolicy`
    (Gaussian mean layer zeroed, so the deterministic residual starts at exactly 0) with the GATv2 crowd encoder
    (:class:`sb3_irrl.policies.GATv2Extractor`, features = crowd feature + base action) as the default features
    extractor. All other parameters are those of SB3's ``MultiInputActorCriticPolicy``, passed by keyword.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        **kwargs: Any,
    ) -> None:
        kwargs.setdefault("features_extractor_class", GATv2Extractor)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)
