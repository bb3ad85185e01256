"""Dense, masked GATv2 layer for small padded graphs (one robot and a few pedestrians).

The layer follows ``torch_geometric.nn.GATv2Conv`` (Brody et al. 2022, "How attentive are graph attention
networks?") exactly, but works on a batch of graphs padded to ``N`` nodes instead of an ``edge_index``:

* node 0 is the robot, nodes ``1..N-1`` are the pedestrians, padded (absent) nodes are marked by
  ``padding_mask`` (boolean, or the additive form of :meth:`DenseGATv2Conv.score_bias`); every real node has a
  self-loop;
* ``graph="star"`` (default): every real node sends to the robot (plus self-loops), so the crowd is aggregated
  into the robot node as in the paper, in O(N) per layer; ``graph="complete"``: every real node sends to every
  real node (pedestrian-pedestrian interactions, O(N^2)). The robot's own incoming edges are the same in both,
  so a single layer read at the robot node is identical for the two; they differ from two layers on.

For a target ``i`` and a source ``j`` (PyG's flow ``j -> i``)::

    x_l = W_l x + b_l,  x_r = W_r x + b_r                       (W_r = W_l with share_weights)
    e_ij = a_h . LeakyReLU(x_r[i] + x_l[j])                     (per head h)
    alpha_ij = softmax_j(e_ij) over the real sources of i,  out_i = sum_j alpha_ij x_l[j]
    out_i = concat_h(out_i) or mean_h(out_i)  (+ W_res x_i)  + bias

On CPU with a batch of one, time is set by the number of framework ops (and Python calls), not by arithmetic, so
the layer keeps both small: masking adds a precomputed score mask holding the most negative finite number of the
dtype for padded nodes (``-inf`` would give NaN rows and NaN gradients); the aggregation into the robot node is a
single ``baddbmm`` that also adds the output bias (or the residual term, into which the output bias is folded);
weights are stored ``(in, out)`` so that projections are ``addmm`` calls without transpose nodes; parameters are
read from ``_parameters`` (no ``nn.Module.__getattr__``). With ``robot_only=True`` only the robot node's output is
computed, which is all an encoder that reads the crowd feature from the robot node needs (its incoming edges are
the same for both graph kinds); ``W_r`` and ``W_res`` are then applied to the robot row only, which costs the same
number of ops as one fused ``[W_l; W_r]`` matmul at batch size one and saves about a quarter of the encoder's time
at batch size 256. :meth:`DenseGATv2Conv.robot_fast` is that path for the default configuration, inlined.
"""

import math

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["GRAPH_KINDS", "DenseGATv2Conv"]

GRAPH_KINDS = ("star", "complete")


def _affine(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """``x @ weight + bias`` for ``x (..., in)`` and ``weight (in, out)``: one (add)mm on a 2-D view of ``x``."""
    flat = x if x.dim() == 2 else x.reshape(-1, x.shape[-1])
    out = torch.mm(flat, weight) if bias is None else torch.addmm(bias, flat, weight)
    return out if x.dim() == 2 else out.view(*x.shape[:-1], weight.shape[1])


class DenseGATv2Conv(nn.Module):
    """
    GATv2 convolution over a batch of dense padded graphs whose node 0 is the robot.

    Equal in values and gradients to ``torch_geometric.nn.GATv2Conv(in_channels, out_channels, heads, concat,
    negative_slope, dropout, add_self_loops=True, bias=bias, share_weights=share_weights, residual=residual)``
    applied to the homogeneous graph described by ``graph`` (see the module docstring). Edge features are not
    supported (the crowd observation has none). Parameters: ``weight_l``/``bias_l`` (``W_l``, ``b_l``),
    ``weight_r``/``bias_r`` (None with ``share_weights``), ``weight_res`` (bias-free skip, None without
    ``residual``), ``att`` ``(heads, out_channels)`` and the output ``bias``. The weights are stored transposed
    with respect to ``nn.Linear``, as ``(in_channels, out)``, so that each projection is one ``addmm`` without a
    transpose node in the backward graph; :meth:`copy_from_pyg` loads them from a PyG module.

    :param in_channels: Size of each input node feature.
    :param out_channels: Size of each output node feature per head.
    :param heads: Number of attention heads.
    :param concat: Concatenate the heads (output ``heads * out_channels``) or average them (``out_channels``).
    :param negative_slope: LeakyReLU slope in the attention score.
    :param dropout: Dropout probability on the attention coefficients (training mode only).
    :param bias: Learn the biases of the linear maps and an output bias.
    :param share_weights: Use the same matrix for sources and targets (``W_r = W_l``).
    :param residual: Add a learnable skip connection ``W_res x_i``.
    :param graph: ``"star"`` (crowd -> robot, plus self-loops) or ``"complete"`` (all real nodes to all).
    :param robot_self_loop: Keep the robot's self-loop. False: the robot node attends to the real pedestrians only
        (its output is a pure crowd message, ``bias`` alone when there is none; the pedestrians keep theirs), which
        equals PyG's ``GATv2Conv(add_self_loops=False)`` given the pedestrians' self-loops as explicit edges.
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        heads: int = 1,
        concat: bool = True,
        negative_slope: float = 0.2,
        dropout: float = 0.0,
        bias: bool = True,
        share_weights: bool = False,
        residual: bool = False,
        graph: str = "star",
        robot_self_loop: bool = True,
    ) -> None:
        super().__init__()
        if in_channels < 1 or out_channels < 1 or heads < 1:
            raise ValueError(
                f"in_channels, out_channels and heads must be positive, got {in_channels}, {out_channels}, {heads}"
            )
        if graph not in GRAPH_KINDS:
            raise ValueError(f"graph must be one of {GRAPH_KINDS}, got {graph!r}")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout}")
        self.in_channels = in_channels
        self.out_channels = out_channels
        self.heads = heads
        self.concat = concat
        self.negative_slope = negative_slope
        self.dropout = dropout
        self.share_weights = share_weights
        self.residual = residual
        self.graph = graph
        self.robot_self_loop = robot_self_loop
        hc = heads * out_channels
        self.out_dim = hc if concat else out_channels

        # Parameters are held directly (not in nn.Linear submodules) and read from ``_parameters`` in forward:
        # at batch size one, nn.Module attribute lookups and submodule calls are a sizeable part of the cost.
        def param(*shape: int) -> nn.Parameter:
            return nn.Parameter(torch.empty(*shape))

        self.weight_l = param(in_channels, hc)
        self.bias_l: nn.Parameter | None
        self.weight_r: nn.Parameter | None
        self.bias_r: nn.Parameter | None
        self.weight_res: nn.Parameter | None
        self.bias: nn.Parameter | None
        self.register_parameter("bias_l", param(hc) if bias else None)
        self.register_parameter("weight_r", None if share_weights else param(in_channels, hc))
        self.register_parameter("bias_r", param(hc) if bias and not share_weights else None)
        self.register_parameter("weight_res", param(in_channels, self.out_dim) if residual else None)
        self.att = param(heads, out_channels)
        self.register_parameter("bias", param(self.out_dim) if bias else None)
        self._fast = heads == 1 and bias and not share_weights and not residual
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Initialise like PyG: Glorot weights and attention, ``U(+-1/sqrt(in))`` linear biases, zero output bias."""
        with torch.no_grad():
            for weight, b in ((self.weight_l, self.bias_l), (self.weight_r, self.bias_r), (self.weight_res, None)):
                if weight is None:
                    continue
                bound = math.sqrt(6.0 / (weight.shape[0] + weight.shape[1]))
                weight.uniform_(-bound, bound)
                if b is not None:
                    b.uniform_(-1.0 / math.sqrt(self.in_channels), 1.0 / math.sqrt(self.in_channels))
            bound = math.sqrt(6.0 / (self.heads + self.out_channels))
            self.att.uniform_(-bound, bound)
            if self.bias is not None:
                self.bias.zero_()

    @torch.no_grad()
    def copy_from_pyg(self, conv: nn.Module) -> None:
        """
        Copy the parameters of a ``torch_geometric.nn.GATv2Conv`` with the same configuration into this layer.

        :param conv: The PyG module (``lin_l``, ``lin_r``, ``att``, ``res``, ``bias`` attributes).
        """
        att: torch.Tensor = conv.att  # type: ignore[assignment]
        if tuple(att.shape) != (1, self.heads, self.out_channels):
            raise ValueError(f"copy_from_pyg: att shape {tuple(att.shape)} != (1, {self.heads}, {self.out_channels})")
        if (conv.res is not None) != self.residual or (conv.bias is not None) != (self.bias is not None):
            raise ValueError("copy_from_pyg: residual/bias options differ")
        for name, value in self.pyg_parameters(conv).items():
            self.get_parameter(name).copy_(value)

    def pyg_parameters(self, conv: nn.Module, grad: bool = False) -> dict[str, torch.Tensor]:
        """
        The parameters (or their gradients) of a ``torch_geometric.nn.GATv2Conv``, keyed by this layer's names.

        :param conv: The PyG module.
        :param grad: Return ``.grad`` instead of the values.
        """
        pairs: dict[str, torch.Tensor] = {"weight_l": conv.lin_l.weight, "att": conv.att}  # type: ignore[union-attr,dict-item]
        if self.weight_r is not None:
            pairs["weight_r"] = conv.lin_r.weight  # type: ignore[union-attr,assignment]
        if self.bias is not None:
            pairs["bias_l"] = conv.lin_l.bias  # type: ignore[union-attr,assignment]
            pairs["bias"] = conv.bias  # type: ignore[assignment]
            if self.weight_r is not None:
                pairs["bias_r"] = conv.lin_r.bias  # type: ignore[union-attr,assignment]
        if self.weight_res is not None:
            pairs["weight_res"] = conv.res.weight  # type: ignore[union-attr,assignment]
        out = {k: (v.grad if grad else v) for k, v in pairs.items()}
        # PyG's weights are (out, in); ours are stored transposed, (in, out)
        return {
            k: (v.t() if k.startswith("weight") else v).reshape(self.get_parameter(k).shape)
            for k, v in out.items()
            if v is not None
        }

    @staticmethod
    def score_bias(padding_mask: torch.Tensor, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """
        Additive attention-score mask: 0 for real nodes, the most negative finite number of ``dtype`` for padding.

        Passing it (instead of the boolean mask) to :meth:`forward` costs one addition per layer instead of a
        ``masked_fill`` and its backward; compute it once and share it between layers.

        :param padding_mask: Boolean ``(batch, n_nodes)``, True for padded nodes.
        :param dtype: dtype of the scores (the layer's parameters).
        """
        return padding_mask.to(dtype) * torch.finfo(dtype).min  # -0.0 for real nodes: adding it changes nothing

    def forward(self, x: torch.Tensor, padding_mask: torch.Tensor | None = None, robot_only: bool = False) -> torch.Tensor:
        """
        :param x: Node features ``(batch, n_nodes, in_channels)``; node 0 is the robot and must be real.
        :param padding_mask: Which nodes are padding (absent), or None (all real). Either boolean ``(batch, n_nodes)``,
            True for padding, or a float additive score mask from :meth:`score_bias` (like the two forms of
            ``nn.MultiheadAttention``'s ``key_padding_mask``). Padded rows of ``x`` must be finite; they never
            influence the real nodes' outputs.
        :param robot_only: Return only the robot node's output ``(batch, out_dim)``.
        :return: ``(batch, n_nodes, out_dim)`` (padded rows unspecified but finite), or ``(batch, out_dim)``.
        """
        p = self._parameters  # plain dict: skips nn.Module.__getattr__ (about 1-3 us per lookup on a slow CPU)
        if padding_mask is not None and padding_mask.dtype == torch.bool:
            padding_mask = self.score_bias(padding_mask, p["att"].dtype)  # type: ignore[union-attr]
        if robot_only and self.fast_path_ok():
            batch, n_nodes, feat = x.shape
            return self.robot_fast(x.reshape(batch * n_nodes, feat), n_nodes, padding_mask)
        w_l, b_l, w_r, b_r, w_res, bias = p["weight_l"], p["bias_l"], p["weight_r"], p["bias_r"], p["weight_res"], p["bias"]
        x_l = _affine(x, w_l, b_l)  # type: ignore[arg-type]
        if self.graph == "complete" and not robot_only:
            x_r = x_l if w_r is None else _affine(x, w_r, b_r)
            res = None if w_res is None else _affine(x, w_res, bias)
            return self._complete(x_l, x_r, res, padding_mask)
        # Robot row: its incoming edges are the robot itself and every real pedestrian, for both graph kinds.
        # (select + 2-D linear + unsqueeze is one autograd node fewer than slice + 3-D linear)
        x_r0 = x_l[:, :1] if w_r is None else _affine(x[:, 0], w_r, b_r).unsqueeze(1)
        if robot_only:
            add = bias if w_res is None else _affine(x[:, :1], w_res, bias)
            return self._robot(x_l, x_r0, add, padding_mask)
        # Star graph, every node: the pedestrians only receive their self-loop.
        res = None if w_res is None else _affine(x, w_res, bias)
        robot = self._robot(x_l, x_r0, bias if res is None else res[:, :1], padding_mask)
        crowd = self._self_only(x_l[:, 1:], bias if res is None else res[:, 1:])
        return torch.cat((robot.unsqueeze(1), crowd), dim=1)

    @torch.no_grad()
    def robot_attention(self, x: torch.Tensor, padding_mask: torch.Tensor | None = None) -> torch.Tensor:
        """
        The robot node's attention coefficients over its incoming edges (a diagnostic; no dropout, no gradient).

        :param x: Node features ``(batch, n_nodes, in_channels)``, node 0 the robot.
        :param padding_mask: As in :meth:`forward`.
        :return: ``(batch, n_nodes, heads)``: column 0 the robot's self-loop (0 without one), then the pedestrians;
            0 on padding.
        """
        p = self._parameters
        if padding_mask is not None and padding_mask.dtype == torch.bool:
            padding_mask = self.score_bias(padding_mask, p["att"].dtype)  # type: ignore[union-attr]
        batch, n_nodes = x.shape[0], x.shape[1]
        heads, ch = self.heads, self.out_channels
        x_l = _affine(x, p["weight_l"], p["bias_l"]).view(batch, n_nodes, heads, ch)  # type: ignore[arg-type]
        w_r, b_r = (p["weight_l"], p["bias_l"]) if p["weight_r"] is None else (p["weight_r"], p["bias_r"])
        x_r0 = _affine(x[:, 0], w_r, b_r).view(batch, 1, heads, ch)  # type: ignore[arg-type]
        if not self.robot_self_loop:
            x_l = x_l[:, 1:]
        e = (F.leaky_relu(x_l + x_r0, self.negative_slope) * p["att"]).sum(-1)  # type: ignore[operator]
        alpha = self._robot_softmax(e, padding_mask)
        return alpha if self.robot_self_loop else torch.constant_pad_nd(alpha, (0, 0, 1, 0), 0.0)

    def fast_path_ok(self) -> bool:
        """Whether :meth:`robot_fast` applies: one head, ``W_l != W_r``, biases, no residual, no active dropout."""
        return self._fast and not (self.training and self.dropout > 0.0)

    def robot_fast(self, x: torch.Tensor, n_nodes: int, score_bias: torch.Tensor | None = None) -> torch.Tensor:
        """
        Robot node output for the default configuration (see :meth:`fast_path_ok`) from flattened node features.

        The hot path of :class:`~sb3_irrl.policies.GATv2Extractor`, inlined in 12 tensor ops; taking the nodes as
        one 2-D matrix saves the reshapes (and their backward nodes) of a ``(batch, n_nodes, F)`` input.

        :param x: Node features ``(batch * n_nodes, in_channels)``, node-major per graph (row ``b * n_nodes`` is the
            robot of graph ``b``).
        :param n_nodes: Nodes per graph (1 + max_humans).
        :param score_bias: Additive score mask ``(batch, n_nodes)`` from :meth:`score_bias`, or None (all real).
        :return: ``(batch, out_channels)``.
        """
        p = self._parameters
        x_l = torch.addmm(p["bias_l"], x, p["weight_l"]).view(-1, n_nodes, self.out_channels)  # type: ignore[arg-type]
        x_r0 = torch.addmm(p["bias_r"], x[::n_nodes], p["weight_r"]).unsqueeze(1)  # type: ignore[arg-type]
        if not self.robot_self_loop:
            x_l = x_l[:, 1:]  # the robot's sources: the pedestrians only
        e = (F.leaky_relu(x_l + x_r0, self.negative_slope) * p["att"]).sum(-1)  # type: ignore[operator]  # (B, N)
        alpha = self._robot_softmax(e, score_bias).unsqueeze(1)  # (B, 1, N)
        return torch.baddbmm(p["bias"], alpha, x_l).view(-1, self.out_channels)  # type: ignore[arg-type]

    def _robot_softmax(self, e: torch.Tensor, score_bias: torch.Tensor | None) -> torch.Tensor:
        """
        Softmax over the robot's sources of its scores ``e`` ``(B, S[, H])``: all nodes, or the pedestrians only
        without the robot's self-loop; then a robot with no real source gets all-zero coefficients.
        """
        if score_bias is not None:
            bias = score_bias if self.robot_self_loop else score_bias[:, 1:]
            e = e + (bias if e.dim() == 2 else bias.unsqueeze(-1))
        alpha = torch.softmax(e, dim=1)
        if not self.robot_self_loop and score_bias is not None:
            has_crowd = (score_bias[:, 1:] == 0).any(1).to(alpha.dtype)  # (B,)
            alpha = alpha * (has_crowd[:, None] if alpha.dim() == 2 else has_crowd[:, None, None])
        return alpha

    def _robot(
        self, x_l: torch.Tensor, x_r0: torch.Tensor, add: torch.Tensor | None, score_bias: torch.Tensor | None
    ) -> torch.Tensor:
        """
        Robot node output ``(B, out_dim)``.

        :param x_l: Source projections ``(B, N, heads * C)``.
        :param x_r0: Target projection of the robot ``(B, 1, heads * C)``.
        :param add: Output bias ``(out_dim,)``, residual term with the bias folded in ``(B, 1, out_dim)``, or None.
        :param score_bias: Additive score mask ``(B, N)`` (0 real, very negative for padding), or None.
        """
        heads = self.heads
        if not self.robot_self_loop:
            x_l = x_l[:, 1:]  # the robot's sources: the pedestrians only
        if heads == 1:
            s = F.leaky_relu(x_l + x_r0, self.negative_slope)
            e = (s * self.att).sum(-1)  # (B, N); two autograd nodes, one fewer than a matrix-vector product
            alpha = self._robot_softmax(e, score_bias)
            if self.training and self.dropout > 0.0:
                alpha = F.dropout(alpha, self.dropout, training=True)
            alpha = alpha.unsqueeze(1)  # (B, 1, N)
            out = torch.bmm(alpha, x_l) if add is None else torch.baddbmm(add, alpha, x_l)
            return out.view(x_l.shape[0], self.out_channels)
        batch, n_nodes, ch = x_l.shape[0], x_l.shape[1], self.out_channels
        x_l4 = x_l.view(batch, n_nodes, heads, ch)
        s = F.leaky_relu(x_l4 + x_r0.view(batch, 1, heads, ch), self.negative_slope)
        e = (s * self.att).sum(-1)  # (B, N, H)
        alpha = self._robot_softmax(e, score_bias)
        if self.training and self.dropout > 0.0:
            alpha = F.dropout(alpha, self.dropout, training=True)
        agg = (alpha.unsqueeze(-1) * x_l4).sum(1)  # (B, H, C)
        out = agg.reshape(batch, heads * ch) if self.concat else agg.mean(1)
        if add is None:
            return out
        return out + (add.view(batch, self.out_dim) if add.dim() == 3 else add)

    def _self_only(self, x_l: torch.Tensor, add: torch.Tensor | None) -> torch.Tensor:
        """Output ``(B, M, out_dim)`` of nodes whose only incoming edge is their self-loop (alpha = 1)."""
        batch, n_nodes = x_l.shape[0], x_l.shape[1]
        heads, ch = self.heads, self.out_channels
        out = x_l
        if self.dropout > 0.0 and self.training:
            keep = F.dropout(x_l.new_ones(batch, n_nodes, heads, 1), self.dropout, training=True)
            out = (x_l.view(batch, n_nodes, heads, ch) * keep).view(batch, n_nodes, heads * ch)
        if not self.concat and heads > 1:
            out = out.view(batch, n_nodes, heads, ch).mean(2)
        return out if add is None else out + add

    def _complete(
        self, x_l: torch.Tensor, x_r: torch.Tensor, res: torch.Tensor | None, score_bias: torch.Tensor | None
    ) -> torch.Tensor:
        """All nodes of the complete graph; ``res`` is the residual term with the bias folded in, or None."""
        batch, n_nodes = x_l.shape[0], x_l.shape[1]
        heads, ch = self.heads, self.out_channels
        x_l4 = x_l.view(batch, n_nodes, heads, ch)
        x_r4 = x_r.view(batch, n_nodes, heads, ch)
        s = F.leaky_relu(x_r4.unsqueeze(2) + x_l4.unsqueeze(1), self.negative_slope)  # (B, target, source, H, C)
        e = (s * self.att).sum(-1)  # (B, T, S, H)
        if score_bias is not None:
            e = e + score_bias[:, None, :, None]
        if not self.robot_self_loop:  # drop the robot's self-loop edge (0 -> 0)
            no_self = torch.zeros(n_nodes, n_nodes, dtype=e.dtype, device=e.device)
            no_self[0, 0] = torch.finfo(e.dtype).min
            e = e + no_self[None, :, :, None]
        alpha = torch.softmax(e, dim=2)
        if not self.robot_self_loop:  # a robot without real pedestrians receives nothing
            real = torch.ones(batch, n_nodes - 1, dtype=torch.bool, device=e.device)
            if score_bias is not None:
                real = score_bias[:, 1:] == 0
            keep = torch.ones(batch, n_nodes, 1, 1, dtype=alpha.dtype, device=e.device)
            keep[:, 0, 0, 0] = real.any(1).to(alpha.dtype)
            alpha = alpha * keep
        if self.dropout > 0.0 and self.training:
            alpha = F.dropout(alpha, self.dropout, training=True)
        agg = torch.einsum("btsh,bshc->bthc", alpha, x_l4)
        out = agg.reshape(batch, n_nodes, heads * ch) if self.concat else agg.mean(2)
        if res is not None:
            return out + res
        return out if self.bias is None else out + self.bias

    def extra_repr(self) -> str:
        return (
            f"{self.in_channels}, {self.out_channels}, heads={self.heads}, concat={self.concat}, graph={self.graph!r}, "
            f"share_weights={self.share_weights}, residual={self.residual}, bias={self.bias is not None}, "
            f"dropout={self.dropout}, robot_self_loop={self.robot_self_loop}"
        )
