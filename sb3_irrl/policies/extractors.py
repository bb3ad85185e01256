"""SB3 features extractors for the crowd observation (keys ``robot``, ``humans``, ``mask``, optional ``base_action``).

``GATv2Extractor`` embeds the robot and the pedestrians per node type, runs GATv2 layers over the graph whose
node 0 is the robot, and returns the robot node's output (the crowd feature). ``CrowdMLPExtractor`` is the
plain alternative over the flattened padded observation. Both append ``base_action`` to the features when
``include_base_action`` is set and the key exists, so that stock SAC/TD3/PPO policies see the base action
through ``policy_kwargs=dict(features_extractor_class=GATv2Extractor)``.
"""

import math

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_irrl.policies.gatv2 import GRAPH_KINDS, DenseGATv2Conv

__all__ = ["CrowdMLPExtractor", "GATv2Extractor", "NodeTypeEmbedding", "check_crowd_space"]


def check_crowd_space(observation_space: spaces.Space) -> tuple[int, int, int, int]:
    """
    Check that ``observation_space`` follows the crowd observation contract.

    :param observation_space: The (unwrapped or residual-wrapped) crowd navigation observation space.
    :return: ``(robot_dim, max_humans, human_dim, base_action_dim)``; ``base_action_dim`` is 0 without the key.
    """
    if not isinstance(observation_space, spaces.Dict):
        raise ValueError(f"crowd extractors need a gymnasium.spaces.Dict observation space, got {observation_space}")
    for key in ("robot", "humans", "mask"):
        if key not in observation_space.spaces:
            raise ValueError(f"crowd observation space lacks the key {key!r} (has {list(observation_space.spaces)})")
        if not isinstance(observation_space.spaces[key], spaces.Box):
            raise ValueError(f"observation_space[{key!r}] must be a Box, got {observation_space.spaces[key]}")
    robot_shape: tuple[int, ...] = observation_space.spaces["robot"].shape  # type: ignore[assignment]
    humans_shape: tuple[int, ...] = observation_space.spaces["humans"].shape  # type: ignore[assignment]
    mask_shape: tuple[int, ...] = observation_space.spaces["mask"].shape  # type: ignore[assignment]
    if len(robot_shape) != 1:
        raise ValueError(f"observation_space['robot'] must be 1-D, got shape {robot_shape}")
    if len(humans_shape) != 2 or humans_shape[0] < 1:
        raise ValueError(f"observation_space['humans'] must have shape (max_humans >= 1, features), got {humans_shape}")
    if mask_shape != humans_shape[:1]:
        raise ValueError(f"observation_space['mask'] must have shape {humans_shape[:1]}, got {mask_shape}")
    base_dim = 0
    if "base_action" in observation_space.spaces:
        base_space = observation_space["base_action"]
        if not isinstance(base_space, spaces.Box) or len(base_space.shape) != 1:
            raise ValueError(f"observation_space['base_action'] must be a 1-D Box, got {base_space}")
        base_dim = base_space.shape[0]
    return robot_shape[0], humans_shape[0], humans_shape[1], base_dim


class NodeTypeEmbedding(nn.Module):
    """
    Per-node-type affine embedding of the robot and the pedestrians into one node tensor, in one matmul.

    Equivalent to ``cat([Linear(robot_dim, d)(robot)[:, None], Linear(human_dim, d)(humans)], 1)`` (same default
    initialisation as ``nn.Linear``), computed as one bias-free matmul over block inputs
    ``[robot, 1, 0, 0...]`` / ``[0..., 0, 1, human]`` built without gradient: the two indicator columns hold the
    biases. This saves a matmul, a concatenation and their backward ops per call. ``weight`` has shape
    ``(robot_dim + 2 + human_dim, embed_dim)`` (input rows: robot features, robot bias, human bias, human features).

    :param robot_dim: Robot feature size.
    :param human_dim: Pedestrian feature size.
    :param max_humans: Number of pedestrian rows.
    :param embed_dim: Output size per node.
    """

    def __init__(self, robot_dim: int, human_dim: int, max_humans: int, embed_dim: int) -> None:
        super().__init__()
        self.robot_dim, self.human_dim, self.max_humans, self.embed_dim = robot_dim, human_dim, max_humans, embed_dim
        self._pad_robot, self._pad_humans = (0, 2 + human_dim), (robot_dim + 2, 0)
        # rows: [robot (robot_dim), robot bias, human bias, human (human_dim)]; stored transposed (in, out) so that
        # the forward is a plain matmul (no transpose node in the backward graph)
        self.weight = nn.Parameter(torch.empty(robot_dim + 2 + human_dim, embed_dim))
        template = torch.zeros(1, 1 + max_humans, robot_dim + 2 + human_dim)
        template[0, 0, robot_dim] = 1.0
        template[0, 1:, robot_dim + 1] = 1.0
        self.template: torch.Tensor
        self.register_buffer("template", template, persistent=False)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """``nn.Linear``'s default: ``U(+-1/sqrt(fan_in))`` per node type, weights and bias."""
        with torch.no_grad():
            r = self.robot_dim
            b_r, b_h = 1.0 / math.sqrt(self.robot_dim), 1.0 / math.sqrt(self.human_dim)
            self.weight[: r + 1].uniform_(-b_r, b_r)
            self.weight[r + 1 :].uniform_(-b_h, b_h)

    def forward(self, robot: torch.Tensor, humans: torch.Tensor) -> torch.Tensor:
        """
        :param robot: ``(B, robot_dim)``.
        :param humans: ``(B, max_humans, human_dim)``.
        :return: ``(B, 1 + max_humans, embed_dim)``, node 0 the robot.
        """
        return self.forward_flat(robot, humans).view(robot.shape[0], self.max_humans + 1, self.embed_dim)

    def forward_flat(self, robot: torch.Tensor, humans: torch.Tensor) -> torch.Tensor:
        """The same embedding as a ``(B * (1 + max_humans), embed_dim)`` matrix, node-major per sample."""
        pieces = (torch.constant_pad_nd(robot, self._pad_robot).unsqueeze(1), torch.constant_pad_nd(humans, self._pad_humans))
        z = torch.cat(pieces, 1) + self._buffers["template"]  # type: ignore[operator]  # dict reads: no Module.__getattr__
        return torch.mm(z.view(-1, z.shape[-1]), self._parameters["weight"])  # type: ignore[arg-type]


class GATv2Extractor(BaseFeaturesExtractor):
    """
    GATv2 crowd encoder: robot and pedestrian embeddings, ``n_layers`` GATv2 layers, robot node output.

    ``features = [robot node output (crowd_dim), robot embedding (hidden_dim, if robot_skip), base_action (if
    include_base_action and present)]`` with
    ``crowd_dim = hidden_dim * heads`` if ``concat`` else ``hidden_dim``. Invariant to the order of the
    pedestrians; rows with ``mask == 0`` are padding and never influence the output (their values must be finite;
    the environment zero-pads); with no pedestrians the robot node only attends to itself.

    Built for batch-of-one speed (see ``benchmarks/bench_gnn.py``): the default configuration (one layer, one head,
    no residual, no shared weights) runs :meth:`DenseGATv2Conv.robot_fast` on a flat node matrix, and the forward
    pass calls its submodules' ``forward`` directly (forward hooks registered on the submodules do not fire; hooks
    on the extractor do).

    :param observation_space: Dict space with ``robot (R,)``, ``humans (M, P)``, ``mask (M,)`` and optionally
        ``base_action (A,)``.
    :param hidden_dim: Width of the node embeddings and of each attention head.
    :param n_layers: Number of GATv2 layers (>= 1). The last one computes only the robot node.
    :param heads: Attention heads per layer.
    :param concat: Concatenate (True) or average the heads.
    :param graph: ``"star"`` (pedestrians -> robot, plus self-loops; cheapest, the crowd is aggregated into the
        robot node) or ``"complete"`` (pedestrians also attend to each other). Identical for ``n_layers=1``.
    :param share_weights: GATv2 ``share_weights`` option.
    :param residual: GATv2 skip connection option.
    :param activation_fn: Activation after the embeddings and between GATv2 layers (not after the last one).
    :param include_base_action: Append ``obs["base_action"]`` to the features when the key exists.
    :param robot_skip: Also append the robot node's own embedding (the first GATv2 layer's input, ``hidden_dim``
        values), so the robot's state reaches the heads without passing through the attention. Without it the
        softmax must trade the robot's own state (which carries most of the value: the distance to the goal)
        against the pedestrians', and a critic trained online learns to attend to its self-loop only: measured on
        the crowd task, the IRRL critic's attention on the pedestrians fell to exactly 0 (score gaps of 15-38), so
        its Q-value ignored every pedestrian (``docs/irrl.md``, "the blind critic").
    :param robot_self_loop: Keep the robot's self-loop in the attention (GATv2's default). False (use with
        ``robot_skip``): the robot node attends to the pedestrians only, so the attention output is a crowd
        message (the robot's own state comes through the skip) and cannot collapse onto the robot itself; with no
        pedestrian the message is the output bias.
    :param negative_slope: LeakyReLU slope of the attention score.
    :param dropout: Attention dropout (training mode only).
    """

    #: skip the attention-score mask when nothing is padded (one data-dependent check). Set to False on a module
    #: run under :func:`torch.func.vmap` (several learners, e.g. :class:`~sb3_irrl.algorithms.irrl.BatchedIRRL`),
    #: where that check is unsupported control flow; the mask of an unpadded crowd adds ``-0.0``, so the values
    #: are the same either way.
    skip_unpadded_mask: bool = True

    def __init__(
        self,
        observation_space: spaces.Dict,
        hidden_dim: int = 128,
        n_layers: int = 1,
        heads: int = 1,
        concat: bool = True,
        graph: str = "star",
        share_weights: bool = False,
        residual: bool = False,
        activation_fn: type[nn.Module] = nn.ReLU,
        include_base_action: bool = True,
        robot_skip: bool = False,
        robot_self_loop: bool = True,
        negative_slope: float = 0.2,
        dropout: float = 0.0,
    ) -> None:
        robot_dim, max_humans, human_dim, base_dim = check_crowd_space(observation_space)
        if hidden_dim < 1 or n_layers < 1 or heads < 1:
            raise ValueError(f"hidden_dim, n_layers and heads must be >= 1, got {hidden_dim}, {n_layers}, {heads}")
        if graph not in GRAPH_KINDS:
            raise ValueError(f"graph must be one of {GRAPH_KINDS}, got {graph!r}")
        crowd_dim = hidden_dim * heads if concat else hidden_dim
        use_base = include_base_action and base_dim > 0
        super().__init__(observation_space, crowd_dim + (hidden_dim if robot_skip else 0) + (base_dim if use_base else 0))
        self.crowd_dim = crowd_dim
        self.robot_skip = robot_skip
        self.max_humans = max_humans
        self.include_base_action = use_base
        self.embed = NodeTypeEmbedding(robot_dim, human_dim, max_humans, hidden_dim)
        self.activation = activation_fn()
        in_dims = [hidden_dim] + [crowd_dim] * (n_layers - 1)
        self.convs = nn.ModuleList(
            DenseGATv2Conv(
                d,
                hidden_dim,
                heads=heads,
                concat=concat,
                negative_slope=negative_slope,
                dropout=dropout,
                share_weights=share_weights,
                residual=residual,
                graph=graph,
                robot_self_loop=robot_self_loop,
            )
            for d in in_dims
        )
        # Plain tuple of the same modules for the forward pass (ModuleList indexing/slicing costs microseconds).
        self._conv_list: tuple[DenseGATv2Conv, ...] = tuple(self.convs)  # type: ignore[arg-type]

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:  # type: ignore[override]
        # The submodules' forward() is called directly: at batch size one an nn.Module call costs about 8 us on a
        # slow CPU, 1-2% of a whole actor update.
        activation = self.activation.forward
        robot, humans, mask = observations["robot"], observations["humans"], observations["mask"]
        # Additive attention-score mask, (B, 1 + M): 0 for the robot and real pedestrians (mask != 0), the most negative
        # finite number for padding (mask == 0), computed once for all layers; skipped when nothing is padded (the
        # usual case with max_humans == n_humans): one check instead of 4 ops and an addition per layer.
        score_bias = (
            None
            if self.skip_unpadded_mask and bool(mask.all())
            else torch.constant_pad_nd((mask == 0).to(mask.dtype) * torch.finfo(mask.dtype).min, (1, 0), 0.0)
        )
        convs = self._conv_list
        if len(convs) == 1 and convs[0].fast_path_ok():  # default configuration: flat 2-D node matrix throughout
            x = activation(self.embed.forward_flat(robot, humans))  # (B * (1 + M), H), robot rows every 1 + M
            features = convs[0].robot_fast(x, self.max_humans + 1, score_bias)
            if self.robot_skip:
                features = torch.cat((features, x[:: self.max_humans + 1]), dim=1)
        else:
            x = activation(self.embed.forward(robot, humans))  # (B, 1 + M, H), node 0 = robot
            robot_embedding = x[:, 0]
            for conv in convs[:-1]:
                x = activation(conv.forward(x, score_bias))
            features = convs[-1].forward(x, score_bias, robot_only=True)
            if self.robot_skip:
                features = torch.cat((features, robot_embedding), dim=1)
        if self.include_base_action:
            features = torch.cat((features, observations["base_action"]), dim=1)
        return features

    @torch.no_grad()
    def robot_attention(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        """
        Attention of the robot node in the last GATv2 layer: ``(batch, 1 + max_humans, heads)``, column 0 its
        self-loop, then the pedestrian rows in observation order (0 on padding). A diagnostic: which pedestrians
        the encoder looks at, and whether it looks at any (``1 - alpha[:, 0]`` is the weight on the crowd).
        """
        robot, humans, mask = observations["robot"], observations["humans"], observations["mask"]
        padding = torch.constant_pad_nd(mask == 0, (1, 0), False)
        x = self.activation(self.embed.forward(robot, humans))
        for conv in self._conv_list[:-1]:
            x = self.activation(conv.forward(x, padding))
        return self._conv_list[-1].robot_attention(x, padding)


class CrowdMLPExtractor(BaseFeaturesExtractor):
    """
    Plain MLP over the flattened padded crowd observation ``[robot, humans (flattened), mask]``.

    Not permutation invariant; the comparison baseline for :class:`GATv2Extractor`.

    :param observation_space: The crowd Dict space (see :func:`check_crowd_space`).
    :param hidden_dim: Width of the hidden layers (and of the output when ``n_layers >= 1``).
    :param n_layers: Number of ``Linear + activation`` layers; 0 returns the flattened observation itself.
    :param activation_fn: Activation after each layer.
    :param include_base_action: Append ``obs["base_action"]`` to the features when the key exists.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        hidden_dim: int = 128,
        n_layers: int = 1,
        activation_fn: type[nn.Module] = nn.ReLU,
        include_base_action: bool = True,
    ) -> None:
        robot_dim, max_humans, human_dim, base_dim = check_crowd_space(observation_space)
        if n_layers < 0 or (n_layers > 0 and hidden_dim < 1):
            raise ValueError(f"n_layers must be >= 0 and hidden_dim >= 1, got {n_layers}, {hidden_dim}")
        flat_dim = robot_dim + max_humans * (human_dim + 1)
        out_dim = hidden_dim if n_layers > 0 else flat_dim
        use_base = include_base_action and base_dim > 0
        super().__init__(observation_space, out_dim + (base_dim if use_base else 0))
        self.include_base_action = use_base
        layers: list[nn.Module] = []
        for i in range(n_layers):
            layers += [nn.Linear(flat_dim if i == 0 else hidden_dim, hidden_dim), activation_fn()]
        self.net = nn.Sequential(*layers)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:  # type: ignore[override]
        flat = torch.cat((observations["robot"], observations["humans"].flatten(1), observations["mask"]), dim=1)
        features = self.net(flat)
        if self.include_base_action:
            features = torch.cat((features, observations["base_action"]), dim=1)
        return features
