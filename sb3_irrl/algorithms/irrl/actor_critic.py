"""Actor and critic networks for incremental (batch-of-one) actor-critic learning, as used by IRRL.

* :class:`SquashedGaussianActor`: tanh-squashed diagonal Gaussian (SAC-style), penultimate normalization
  (Bjorck et al. 2022: the last hidden feature vector is divided by its L2 norm), orthogonal initialisation
  with zero biases (as AVG), and a **zero-initialised mean head**: an untrained actor's deterministic action
  is exactly ``tanh(0) = 0``, so a residual policy starts as its base controller.
* :class:`QCritic`: one action-value network ``Q(s, a)`` with penultimate normalization, no target network.

Both take an SB3 features extractor. With ``base_action_key`` set (the residual framework of IRRL), the actor
reads ``features(s) ++ obs[base_action_key]`` and the critic reads ``features(s) ++ u`` with the executed action
``u = clip_norm(base + residual, v_pref)``; the residual in environment units is the ``[-1, 1]`` squashed action
rescaled to the action space, as SB3 stores it in its buffers.

The log-probability of the squashed Gaussian is written by hand (a few ops; ``torch.distributions`` costs
about 0.4 ms per update on CPU at batch size one) using the exact identity
``log(1 - tanh(x)^2) = 2 (log 2 - x - softplus(-2 x))``.
"""

import math
from typing import Any

import torch as th
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3.common.policies import BaseModel, BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import nn

from sb3_irrl.common.normalization import InputNormalizer
from sb3_irrl.common.residual_frame import base_frame_to_world_torch, check_frame

__all__ = [
    "QCritic",
    "SquashedGaussianActor",
    "clip_norm_torch",
    "penultimate_normalize",
    "squashed_gaussian_log_prob",
]

#: the ways :class:`SquashedGaussianActor` keeps its log-std within bounds
LOG_STD_BOUNDS = ("clamp", "tanh")
_LOG2 = math.log(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
#: Smallest L2 norm used by the penultimate normalization (AVG uses none; only hit by an all-zero feature).
PENULTIMATE_EPS = 1e-12


def penultimate_normalize(latent: th.Tensor) -> th.Tensor:
    """
    Penultimate normalization ``psi / ||psi||_2`` over the last axis (Bjorck et al. 2022).

    Identical to AVG's ``phi / norm(phi)`` whenever ``||psi|| > 1e-12``; the bound only avoids a division by zero.

    :param latent: feature tensor ``(..., d)``
    :return: the tensor divided by its L2 norm
    """
    return F.normalize(latent, p=2.0, dim=-1, eps=PENULTIMATE_EPS)


def squashed_gaussian_log_prob(pre_tanh: th.Tensor, noise: th.Tensor, log_std: th.Tensor) -> th.Tensor:
    """
    Log-density of ``a = tanh(x)``, ``x = mean + exp(log_std) * noise``, ``noise ~ N(0, I)``.

    ``log N(x; mean, std) = -noise^2 / 2 - log_std - log(2 pi) / 2`` (``(x - mean) / std`` is ``noise``, a constant,
    so the reparameterised gradients are those of ``torch.distributions``), minus the tanh Jacobian
    ``log(1 - tanh(x)^2) = 2 (log 2 - x - softplus(-2 x))``, summed over the action dimensions.

    :param pre_tanh: ``x``, shape ``(batch, d)``
    :param noise: the standard normal sample, shape ``(batch, d)``
    :param log_std: shape ``(batch, d)``
    :return: log-probability, shape ``(batch,)``
    """
    dim = pre_tanh.shape[-1]
    const = noise.square().sum(-1).mul(-0.5) - dim * (_HALF_LOG_2PI + 2.0 * _LOG2)
    return (2.0 * (pre_tanh + F.softplus(-2.0 * pre_tanh)) - log_std).sum(-1) + const


def score_parts(mean: th.Tensor, log_std: th.Tensor, noise: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """
    :return: the score surrogate ``sum_i (eps_i / sigma_i) mu_i`` (``eps / sigma`` detached; its gradient is
        ``d log pi(a|s) / d theta`` through the mean at the sample ``tanh(mu + sigma eps)``) and ``tanh(mu)`` (detached)
    """
    return ((noise * th.exp(-log_std)).detach() * mean).sum(-1), th.tanh(mean.detach())


def clip_norm_torch(vector: th.Tensor, max_norm: float) -> th.Tensor:
    """
    Scale ``vector`` (last axis) down so that its L2 norm is at most ``max_norm`` (differentiable everywhere).

    :param vector: ``(..., d)``
    :param max_norm: radius of the ball (> 0)
    :return: ``vector * min(1, max_norm / ||vector||)``
    """
    # Inside the ball the factor is max_norm / sqrt(max_norm^2) = 1 exactly; the clamp keeps the gradient finite at 0.
    sq_norm = vector.square().sum(-1, keepdim=True)
    return vector * (max_norm / sq_norm.clamp_min(max_norm * max_norm).sqrt())


def _orthogonal_init(module: nn.Module) -> None:
    if isinstance(module, nn.Linear):
        nn.init.orthogonal_(module.weight)
        if module.bias is not None:
            nn.init.zeros_(module.bias)


def _make_latent(in_dim: int, net_arch: list[int], activation_fn: type[nn.Module]) -> tuple[nn.Sequential, int]:
    layers: list[nn.Module] = []
    last = in_dim
    for width in net_arch:
        layers += [nn.Linear(last, width), activation_fn()]
        last = width
    return nn.Sequential(*layers), last


def _check_base_action_key(observation_space: spaces.Space, base_action_key: str | None, action_dim: int) -> int:
    if base_action_key is None:
        return 0
    if not isinstance(observation_space, spaces.Dict) or base_action_key not in observation_space.spaces:
        raise ValueError(
            f"The residual policy reads the base action from observation key {base_action_key!r}, but the observation "
            f"space has no such key: {observation_space}. Wrap the environment with "
            "sb3_irrl.wrappers.ResidualActionWrapper, or use MlpPolicy / MultiInputPolicy (no base action)."
        )
    space = observation_space.spaces[base_action_key]
    if not isinstance(space, spaces.Box) or space.shape != (action_dim,):
        raise ValueError(f"observation_space[{base_action_key!r}] must be a Box of shape ({action_dim},), got {space}")
    return action_dim


class SquashedGaussianActor(BasePolicy):
    """
    Tanh-squashed diagonal Gaussian actor with penultimate normalization.

    ``latent = normalize(MLP(input))``, ``mean = W_mu latent + b_mu`` (zero-initialised), ``log_std =
    clamp(W_s latent + b_s, log_std_min, log_std_max)`` (``b_s = log_std_init``). Actions are in ``[-1, 1]``
    (SB3's "scaled" actions); :meth:`~stable_baselines3.common.policies.BasePolicy.predict` rescales them (a
    policy of its own, as SB3's SAC and TD3 actors: ``actor.predict(obs)`` works).

    :param observation_space: observation space
    :param action_space: action space (Box)
    :param net_arch: hidden layer widths (the last one is the penultimate layer that is normalised)
    :param features_extractor: SB3 features extractor applied to the observation
    :param features_dim: its output size
    :param activation_fn: activation after each hidden layer
    :param base_action_key: observation key of the base action to concatenate to the features (residual
        framework), or ``None``
    :param log_std_init: initial log-std (the bias of the log-std head gives it)
    :param log_std_min: lower bound of the log-std
    :param log_std_max: upper bound of the log-std
    :param penultimate_normalization: divide the last hidden features by their L2 norm
    :param normalize_images: SB3 image normalization flag
    :param log_std_bound: how the log-std is kept in ``[log_std_min, log_std_max]``: ``"clamp"`` (a hard clamp,
        which passes no gradient outside the bounds) or ``"tanh"`` (``min + (max - min) (tanh(x) + 1) / 2``, a soft
        bound with gradient everywhere, as SB3's gSDE and many SAC implementations do)
    """

    action_space: spaces.Box
    features_extractor: BaseFeaturesExtractor
    #: online input normalization shared with the critic (set by the policy), or None
    obs_normalizer: InputNormalizer | None

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.LeakyReLU,
        base_action_key: str | None = None,
        log_std_init: float = 0.0,
        log_std_min: float = -20.0,
        log_std_max: float = 2.0,
        penultimate_normalization: bool = True,
        normalize_images: bool = True,
        log_std_bound: str = "clamp",
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
            squash_output=True,  # actions in [-1, 1]: predict() rescales them to the action space, as SB3's actors
        )
        if not log_std_min < log_std_max:
            raise ValueError(f"log_std_min ({log_std_min}) must be < log_std_max ({log_std_max})")
        if log_std_bound not in LOG_STD_BOUNDS:
            raise ValueError(f"log_std_bound must be one of {LOG_STD_BOUNDS}, got {log_std_bound!r}")
        if log_std_bound == "tanh" and not log_std_min < log_std_init < log_std_max:
            raise ValueError(
                f"with log_std_bound='tanh' log_std_init ({log_std_init}) must lie strictly between log_std_min "
                f"({log_std_min}) and log_std_max ({log_std_max})"
            )
        self.log_std_bound = log_std_bound
        self.obs_normalizer = None
        action_dim = get_action_dim(action_space)
        extra = _check_base_action_key(observation_space, base_action_key, action_dim)
        self.net_arch = list(net_arch)
        self.features_dim = features_dim
        self.activation_fn = activation_fn
        self.base_action_key = base_action_key
        self.log_std_init = float(log_std_init)
        self.log_std_min = float(log_std_min)
        self.log_std_max = float(log_std_max)
        self.penultimate_normalization = penultimate_normalization

        self.latent_pi, last_dim = _make_latent(features_dim + extra, self.net_arch, activation_fn)
        self.mu = nn.Linear(last_dim, action_dim)
        self.log_std = nn.Linear(last_dim, action_dim)
        self.latent_pi.apply(_orthogonal_init)
        _orthogonal_init(self.log_std)
        bias = self.log_std_init
        if log_std_bound == "tanh":  # the pre-activation whose soft-bounded value is log_std_init
            bias = math.atanh(2.0 * (log_std_init - log_std_min) / (log_std_max - log_std_min) - 1.0)
        nn.init.constant_(self.log_std.bias, bias)
        # Zero mean head: the untrained deterministic action is exactly 0 (the residual starts as "do nothing").
        nn.init.zeros_(self.mu.weight)
        nn.init.zeros_(self.mu.bias)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            {
                "net_arch": self.net_arch,
                "features_extractor": self.features_extractor,
                "features_dim": self.features_dim,
                "activation_fn": self.activation_fn,
                "base_action_key": self.base_action_key,
                "log_std_init": self.log_std_init,
                "log_std_min": self.log_std_min,
                "log_std_max": self.log_std_max,
                "penultimate_normalization": self.penultimate_normalization,
                "log_std_bound": self.log_std_bound,
            }
        )
        return data

    def bounded_log_std(self, raw: th.Tensor) -> th.Tensor:
        """
        :param raw: the log-std head's output
        :return: the log-std, kept in ``[log_std_min, log_std_max]`` by ``log_std_bound``
        """
        if self.log_std_bound == "tanh":
            half_range = 0.5 * (self.log_std_max - self.log_std_min)
            return th.tanh(raw).add(1.0).mul(half_range).add(self.log_std_min)
        return raw.clamp(self.log_std_min, self.log_std_max)

    def dist_params(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """
        :param obs: (batched) observation tensor(s)
        :return: pre-tanh mean and bounded log-std, each ``(batch, action_dim)``
        """
        encoder_obs = obs if self.obs_normalizer is None else self.obs_normalizer(obs)
        features = self.extract_features(encoder_obs, self.features_extractor)
        if self.base_action_key is not None:
            assert isinstance(obs, dict)
            features = th.cat((features, obs[self.base_action_key]), dim=-1)
        latent = self.latent_pi(features)
        if self.penultimate_normalization:
            latent = penultimate_normalize(latent)
        return self.mu(latent), self.bounded_log_std(self.log_std(latent))

    def sample(self, obs: PyTorchObs, noise: th.Tensor | None = None) -> tuple[th.Tensor, th.Tensor]:
        """
        Reparameterised sample and its log-probability.

        :param obs: (batched) observation tensor(s)
        :param noise: optional standard normal noise ``(batch, action_dim)``; drawn from the global generator if None
        :return: action in ``[-1, 1]`` ``(batch, action_dim)`` and log-probability ``(batch,)``
        """
        mean, log_std = self.dist_params(obs)
        if noise is None:
            noise = th.randn_like(mean)
        pre_tanh = mean + log_std.exp() * noise
        return th.tanh(pre_tanh), squashed_gaussian_log_prob(pre_tanh, noise, log_std)

    def sample_with_score(self, obs: PyTorchObs, noise: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
        """
        :meth:`sample`, with what the likelihood-ratio actor term needs from the same forward pass.

        :param obs: (batched) observation tensor(s)
        :param noise: standard normal noise ``(batch, action_dim)``
        :return: action, log-probability, the score surrogate ``sum_i (eps_i / sigma_i) mu_i`` (``(batch,)``,
            ``eps / sigma`` detached: its gradient is ``d log pi(a|s) / d theta`` at the sampled action, through the
            mean, since ``d log N(u; mu, sigma) / d mu = (u - mu) / sigma^2 = eps / sigma`` and the tanh Jacobian
            does not depend on ``theta`` for a fixed action) and the deterministic action ``tanh(mu)`` (detached)
        """
        mean, log_std = self.dist_params(obs)
        pre_tanh = mean + log_std.exp() * noise
        log_prob = squashed_gaussian_log_prob(pre_tanh, noise, log_std)
        return th.tanh(pre_tanh), log_prob, *score_parts(mean, log_std, noise)

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        if deterministic:
            mean, _ = self.dist_params(obs)
            return th.tanh(mean)
        return self.sample(obs)[0]

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self(observation, deterministic)


class QCritic(BaseModel):
    """
    One action-value network ``Q(s, a)`` with penultimate normalization (no twin, no target).

    Input: ``features(s) ++ a`` where ``a`` is the ``[-1, 1]`` action; with ``base_action_key`` set it is
    ``features(s) ++ u``, ``u = clip_norm(obs[base_action_key] + residual, v_pref)``, ``residual`` being ``a``
    rescaled to the action space and ``v_pref = observation_space[base_action_key].high[0]``.

    :param observation_space: observation space
    :param action_space: action space (Box)
    :param net_arch: hidden layer widths
    :param features_extractor: SB3 features extractor
    :param features_dim: its output size
    :param activation_fn: activation after each hidden layer
    :param base_action_key: observation key of the base action (residual framework), or ``None``
    :param penultimate_normalization: divide the last hidden features by their L2 norm
    :param normalize_images: SB3 image normalization flag
    :param lookahead_dt: one-step lookahead (needs ``base_action_key`` and the crowd observation of
        :class:`~sb3_irrl.envs.CrowdNavEnv`): before encoding, the state is propagated by the executed action
        ``u`` for ``lookahead_dt`` seconds, the robot moving with ``u`` and the pedestrians keeping their
        velocities (``robot -> [g - u dt, angle(g - u dt), u]``, pedestrian ``[p, v_rel] -> [p + w dt, w]`` with
        ``w = v_rel + v_robot - u``), the way CrowdNav's value networks score the propagated state (Chen et al.
        2019). The encoder then sees ``u`` per pedestrian, so ``dQ/du`` carries the action's geometric effect on
        each of them; ``u`` is still appended after the encoder. None: the paper's critic.
    :param clip_action: with ``base_action_key``, read the executed action ``clip_norm(base + residual, v_pref)``
        (True) or the paper's literal sum ``base + residual`` (False): where the sum is beyond the speed limit the
        clipped action has no gradient along the speed direction, the sum keeps one
    :param residual_input: with ``base_action_key``, append the residual itself (the ``[-1, 1]`` action) instead
        of ``u``, after the base action (input ``features(s) ++ base ++ a``, as the actor reads the base). The
        same information (``u`` is the base plus the residual), but the action input then varies only with the
        residual: ``u`` follows the base action of the state within the few cm/s of exploration, so ``dQ/du``
        mixes the value of states in which the base commands a velocity with the effect of commanding it. The
        lookahead, if any, still propagates ``u``
    :param residual_frame: with ``base_action_key``, the frame of the residual's components, as the
        :class:`~sb3_irrl.wrappers.ResidualActionWrapper` that executes it: ``"world"`` or ``"base"`` (along and
        across the base action, rotated to the world frame before the sum, :mod:`sb3_irrl.common.residual_frame`)
    """

    action_space: spaces.Box
    features_extractor: BaseFeaturesExtractor
    action_scale: th.Tensor
    action_bias: th.Tensor
    #: online input normalization shared with the actor (set by the policy), or None
    obs_normalizer: InputNormalizer | None

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.LeakyReLU,
        base_action_key: str | None = None,
        penultimate_normalization: bool = True,
        normalize_images: bool = True,
        lookahead_dt: float | None = None,
        clip_action: bool = True,
        residual_input: bool = False,
        residual_frame: str = "world",
    ):
        super().__init__(
            observation_space, action_space, features_extractor=features_extractor, normalize_images=normalize_images
        )
        action_dim = get_action_dim(action_space)
        self.residual_frame = check_frame(residual_frame)
        if self.residual_frame != "world" and (base_action_key is None or action_dim != 2):
            raise ValueError(
                f"residual_frame={residual_frame!r} needs the residual framework (base_action_key) and a 2-D action"
            )
        _check_base_action_key(observation_space, base_action_key, action_dim)
        self.clip_action = bool(clip_action)
        if residual_input and base_action_key is None:
            raise ValueError("residual_input needs the residual framework (base_action_key)")
        self.residual_input = bool(residual_input)
        self.obs_normalizer = None
        if lookahead_dt is not None:
            if not lookahead_dt > 0:
                raise ValueError(f"lookahead_dt must be > 0 seconds, got {lookahead_dt}")
            if base_action_key is None or action_dim != 2:
                raise ValueError("lookahead_dt needs the residual framework (base_action_key) and a 2-D velocity action")
            assert isinstance(observation_space, spaces.Dict)
            robot_space, humans_space = observation_space.spaces.get("robot"), observation_space.spaces.get("humans")
            if (
                robot_space is None
                or humans_space is None
                or robot_space.shape != (5,)
                or tuple(humans_space.shape or ())[-1:] != (4,)
            ):
                raise ValueError(
                    "lookahead_dt needs CrowdNavEnv's observation: 'robot' (5,) [goal_x, goal_y, goal_angle, vx, vy] "
                    f"and 'humans' (M, 4) [px, py, vx, vy]; got {robot_space} and {humans_space}"
                )
        self.lookahead_dt = lookahead_dt
        self.net_arch = list(net_arch)
        self.features_dim = features_dim
        self.activation_fn = activation_fn
        self.base_action_key = base_action_key
        self.penultimate_normalization = penultimate_normalization
        self.v_pref = 0.0
        if base_action_key is not None:
            assert isinstance(observation_space, spaces.Dict)
            self.v_pref = float(observation_space.spaces[base_action_key].high[0])  # type: ignore[attr-defined]
        low = th.as_tensor(action_space.low, dtype=th.float32)
        high = th.as_tensor(action_space.high, dtype=th.float32)
        # residual (env units) = scaled * action_scale + action_bias, as SB3's unscale_action
        self.register_buffer("action_scale", (high - low) / 2.0, persistent=False)
        self.register_buffer("action_bias", (high + low) / 2.0, persistent=False)

        input_dim = features_dim + action_dim * (2 if self.residual_input else 1)
        self.latent_q, last_dim = _make_latent(input_dim, self.net_arch, activation_fn)
        self.q = nn.Linear(last_dim, 1)
        self.apply(_orthogonal_init)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            {
                "net_arch": self.net_arch,
                "features_extractor": self.features_extractor,
                "features_dim": self.features_dim,
                "activation_fn": self.activation_fn,
                "base_action_key": self.base_action_key,
                "penultimate_normalization": self.penultimate_normalization,
                "lookahead_dt": self.lookahead_dt,
                "clip_action": self.clip_action,
                "residual_input": self.residual_input,
                "residual_frame": self.residual_frame,
            }
        )
        return data

    def propagate(self, obs: dict[str, th.Tensor], executed: th.Tensor) -> dict[str, th.Tensor]:
        """
        The observation one ``lookahead_dt`` later if the robot executes ``executed`` and the pedestrians keep
        their velocities (see the class docstring); differentiable in ``executed``.
        """
        dt = float(self.lookahead_dt)  # type: ignore[arg-type]
        robot, humans = obs["robot"], obs["humans"]
        goal = robot[:, :2] - executed * dt
        angle = th.atan2(goal[:, 1:2], goal[:, 0:1])
        relative_velocity = humans[..., 2:] + (robot[:, None, 3:5] - executed[:, None, :])
        position = humans[..., :2] + relative_velocity * dt
        return dict(obs, robot=th.cat((goal, angle, executed), dim=1), humans=th.cat((position, relative_velocity), dim=-1))

    def action_input(self, obs: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """
        The action part of the critic's input.

        :param obs: (batched) observation tensor(s)
        :param actions: ``[-1, 1]`` actions ``(batch, action_dim)``
        :return: ``actions``, or the executed action ``u`` in the residual framework (``base + residual`` unclipped
            with ``clip_action=False``)
        """
        if self.base_action_key is None:
            return actions
        total = self._base_plus_residual(obs, actions)
        return clip_norm_torch(total, self.v_pref) if self.clip_action else total

    def _base_plus_residual(self, obs: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """``base + residual`` in environment units and the world's frame, unclipped (residual framework)."""
        assert isinstance(obs, dict) and self.base_action_key is not None
        base = obs[self.base_action_key]
        residual = actions * self.action_scale + self.action_bias
        if self.residual_frame == "base":
            residual = base_frame_to_world_torch(residual, base, self.v_pref)
        return base + residual

    def speed_excess(self, obs: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """
        The part of ``base + residual`` beyond the speed limit, which the executed action drops:
        ``(base + residual) - clip_norm(base + residual, v_pref)`` (zero inside the limit). Where it is nonzero the
        executed action does not depend on the residual along the speed direction, so neither the critic's action
        gradient nor an exploratory offset there says anything about it; a penalty on its square gives the residual
        a way back (residual framework only; differentiable in ``actions``).

        :param obs: (batched) observation tensor(s) with the base action
        :param actions: ``[-1, 1]`` actions ``(..., action_dim)``
        :return: the excess velocity in environment units, shaped as ``actions``
        """
        if self.base_action_key is None:
            raise ValueError("speed_excess needs the residual framework (base_action_key)")
        total = self._base_plus_residual(obs, actions)
        return total - clip_norm_torch(total, self.v_pref)

    def forward(self, obs: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """
        :param obs: (batched) observation tensor(s)
        :param actions: ``[-1, 1]`` actions ``(batch, action_dim)``
        :return: Q-values ``(batch, 1)``
        """
        # the executed action only where it is read: the lookahead, or the critic's action input
        executed = None if self.residual_input and self.lookahead_dt is None else self.action_input(obs, actions)
        if self.lookahead_dt is not None:
            obs = self.propagate(obs, executed)  # type: ignore[arg-type]
        if self.obs_normalizer is not None:
            obs = self.obs_normalizer(obs)
        features = self.extract_features(obs, self.features_extractor)
        if self.residual_input:
            action_part = th.cat((obs[self.base_action_key], actions), dim=-1)  # type: ignore[index]
        else:
            action_part = executed  # type: ignore[assignment]
        latent = self.latent_q(th.cat((features, action_part), dim=-1))
        if self.penultimate_normalization:
            latent = penultimate_normalize(latent)
        return self.q(latent)
