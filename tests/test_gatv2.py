"""DenseGATv2Conv equals torch_geometric.nn.GATv2Conv (test-only reference) in values and gradients."""

import itertools
from typing import Any

import pytest
import torch
import torch_geometric.nn as pyg_nn

from sb3_irrl.policies.gatv2 import DenseGATv2Conv

MAX_HUMANS = 5
IN_CH, OUT_CH = 7, 6

# heads, concat, share_weights, residual, bias, graph
CONFIGS = [
    c
    for c in itertools.product([1, 3], [True, False], [False, True], [False, True], [True, False], ["star", "complete"])
    if c[0] > 1 or c[1]  # concat is irrelevant with one head
]


def _edges(n_humans: int, graph: str, offset: int, pedestrian_self_loops: bool = False) -> list[tuple[int, int]]:
    """Edges (source, target) of one graph; PyG adds the self-loops itself unless given the pedestrians' here."""
    nodes = range(n_humans + 1)
    if graph == "star":
        pairs = [(j, 0) for j in range(1, n_humans + 1)]
    else:
        pairs = [(j, i) for j in nodes for i in nodes if i != j]
    if pedestrian_self_loops:
        pairs += [(j, j) for j in range(1, n_humans + 1)]
    return [(j + offset, i + offset) for j, i in pairs]


def _batch(n_humans: list[int], dtype: torch.dtype, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Dense node features with random (not zero) padding rows, and the padding mask."""
    gen = torch.Generator().manual_seed(seed)
    x = torch.randn(len(n_humans), MAX_HUMANS + 1, IN_CH, generator=gen, dtype=dtype)
    pad = torch.arange(MAX_HUMANS + 1)[None, :] > torch.tensor(n_humans)[:, None]
    return x, pad


def _reference(
    conv: torch.nn.Module, x: torch.Tensor, n_humans: list[int], graph: str, pedestrian_self_loops: bool = False
) -> tuple[torch.Tensor, torch.Tensor]:
    """Run PyG on the disjoint union of the real parts of the graphs; returns (output rows, input leaf)."""
    rows, edges, offset = [], [], 0
    for b, n in enumerate(n_humans):
        rows.append(x[b, : n + 1])
        edges += _edges(n, graph, offset, pedestrian_self_loops)
        offset += n + 1
    x_real = torch.cat(rows).detach().requires_grad_(True)
    edge_index = torch.tensor(edges, dtype=torch.long).t().reshape(2, -1)
    return conv(x_real, edge_index), x_real


def _pair(config: tuple, dtype: torch.dtype, seed: int = 0, robot_self_loop: bool = True) -> tuple[Any, DenseGATv2Conv]:
    heads, concat, share, residual, bias, graph = config
    torch.manual_seed(seed)
    conv = pyg_nn.GATv2Conv(
        IN_CH,
        OUT_CH,
        heads=heads,
        concat=concat,
        share_weights=share,
        residual=residual,
        bias=bias,
        add_self_loops=robot_self_loop,
    )
    conv = conv.to(dtype)
    with torch.no_grad():  # PyG starts the output bias at zero: make it non-trivial
        if conv.bias is not None:
            conv.bias.normal_()
    layer = DenseGATv2Conv(
        IN_CH,
        OUT_CH,
        heads=heads,
        concat=concat,
        share_weights=share,
        residual=residual,
        bias=bias,
        graph=graph,
        robot_self_loop=robot_self_loop,
    ).to(dtype)
    layer.copy_from_pyg(conv)
    return conv, layer


@pytest.mark.parametrize("robot_only", [True, False])
@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: "h{}-cat{}-share{}-res{}-bias{}-{}".format(*c))
def test_matches_pyg_float64(config: tuple, robot_only: bool) -> None:
    graph = config[-1]
    conv, layer = _pair(config, torch.float64)
    n_humans = [0, 1, 2, 3, 4, 5, 5, 0, 3]  # every count 0..MAX_HUMANS, several times
    x, pad = _batch(n_humans, torch.float64, seed=1)
    x.requires_grad_(True)
    ref_all, x_ref = _reference(conv, x, n_humans, graph)
    out = layer(x, pad, robot_only=robot_only)

    starts = torch.tensor([0] + [n + 1 for n in n_humans]).cumsum(0)[:-1]
    if robot_only:
        ref = ref_all[starts]
        got = out
    else:
        ref = ref_all
        got = out[~pad]  # real rows in the same (graph, node) order as the PyG union
    assert got.shape == ref.shape
    assert torch.isfinite(out).all()
    assert torch.allclose(got, ref, atol=1e-12, rtol=0), (got - ref).abs().max()

    proj = torch.randn(ref.shape, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    (ref * proj).sum().backward()
    (got * proj).sum().backward()
    assert x.grad is not None and x_ref.grad is not None
    # input gradients: real rows equal, padded rows exactly zero
    assert torch.allclose(x.grad[~pad], x_ref.grad, atol=1e-12, rtol=0)
    assert torch.equal(x.grad[pad], torch.zeros_like(x.grad[pad]))
    ref_grads = layer.pyg_parameters(conv, grad=True)
    assert set(ref_grads) == {name for name, _ in layer.named_parameters()}
    for name, param in layer.named_parameters():
        assert param.grad is not None, name
        assert torch.allclose(param.grad, ref_grads[name], atol=1e-11, rtol=0), (
            name,
            (param.grad - ref_grads[name]).abs().max(),
        )


@pytest.mark.parametrize("robot_only", [True, False])
@pytest.mark.parametrize(
    "config",
    [(1, True, False, False, True, "star"), (3, False, False, True, True, "star"), (2, True, True, False, True, "complete")],
    ids=lambda c: "h{}-cat{}-share{}-res{}-bias{}-{}".format(*c),
)
def test_without_robot_self_loop_matches_pyg(config: tuple, robot_only: bool) -> None:
    """robot_self_loop=False equals GATv2Conv(add_self_loops=False) with the pedestrians' self-loops as edges."""
    graph = config[-1]
    conv, layer = _pair(config, torch.float64, robot_self_loop=False)
    n_humans = [0, 1, 3, 5, 0, 2]
    x, pad = _batch(n_humans, torch.float64, seed=6)
    x.requires_grad_(True)
    ref_all, x_ref = _reference(conv, x, n_humans, graph, pedestrian_self_loops=True)
    out = layer(x, pad, robot_only=robot_only)
    starts = torch.tensor([0] + [n + 1 for n in n_humans]).cumsum(0)[:-1]
    ref, got = (ref_all[starts], out) if robot_only else (ref_all, out[~pad])
    assert torch.isfinite(out).all()
    assert torch.allclose(got, ref, atol=1e-12, rtol=0), (got - ref).abs().max()
    # a robot with no pedestrian receives nothing: its output is the bias (plus its residual term)
    lonely = ref_all[starts[0]]
    assert torch.allclose(lonely, conv.bias + (conv.res(x[0, 0]) if conv.res is not None else 0.0), atol=1e-12)
    proj = torch.randn(ref.shape, generator=torch.Generator().manual_seed(7), dtype=torch.float64)
    (ref * proj).sum().backward()
    (got * proj).sum().backward()
    assert x.grad is not None and x_ref.grad is not None
    assert torch.allclose(x.grad[~pad], x_ref.grad, atol=1e-12, rtol=0)
    ref_grads = layer.pyg_parameters(conv, grad=True)
    for name, param in layer.named_parameters():
        assert param.grad is not None, name
        assert torch.allclose(param.grad, ref_grads[name], atol=1e-11, rtol=0), name
    alpha = layer.robot_attention(x.detach(), pad)
    assert torch.all(alpha[:, 0] == 0) and torch.all(alpha[[0, 4]] == 0)
    assert torch.allclose(alpha[[1, 2, 3, 5]].sum(1), torch.ones(4, config[0], dtype=torch.float64), atol=1e-12)


@pytest.mark.parametrize("graph", ["star", "complete"])
def test_matches_pyg_float32_and_dropout_eval(graph: str) -> None:
    config = (2, True, False, True, True, graph)
    conv, layer = _pair(config, torch.float32)
    conv.dropout = 0.3
    layer.dropout = 0.3
    conv.eval()
    layer.eval()
    n_humans = [5, 0, 2]
    x, pad = _batch(n_humans, torch.float32, seed=3)
    ref, _ = _reference(conv, x, n_humans, graph)
    out = layer(x, pad)
    assert torch.allclose(out[~pad], ref, atol=2e-6, rtol=0)


def test_zero_humans_is_robot_self_loop() -> None:
    """With no pedestrians the robot output is lin_l(x_robot) + bias, and gradients are finite."""
    layer = DenseGATv2Conv(IN_CH, OUT_CH).double()
    with torch.no_grad():
        layer.bias.normal_()  # type: ignore[union-attr]
    x, pad = _batch([0, 0], torch.float64, seed=4)
    x.requires_grad_(True)
    out = layer(x, pad, robot_only=True)
    expected = x[:, 0] @ layer.weight_l + layer.bias_l + layer.bias  # type: ignore[operator]
    assert torch.allclose(out, expected, atol=1e-13)
    out.sum().backward()
    assert all(torch.isfinite(p.grad).all() for p in layer.parameters() if p.grad is not None)
    assert x.grad is not None
    assert torch.isfinite(x.grad).all()
    assert torch.equal(x.grad[:, 1:], torch.zeros_like(x.grad[:, 1:]))


def test_no_mask_means_all_real() -> None:
    layer = DenseGATv2Conv(IN_CH, OUT_CH, graph="complete")
    x, _ = _batch([5, 5], torch.float32, seed=5)
    assert torch.equal(layer(x), layer(x, torch.zeros(2, MAX_HUMANS + 1, dtype=torch.bool)))


def test_dropout_training_is_finite_and_random() -> None:
    layer = DenseGATv2Conv(IN_CH, OUT_CH, heads=2, dropout=0.5)
    x, pad = _batch([5, 3, 0], torch.float32, seed=6)
    torch.manual_seed(0)
    a = layer(x, pad)
    b = layer(x, pad)
    assert torch.isfinite(a).all() and not torch.equal(a, b)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"in_channels": 0, "out_channels": 4}, "positive"),
        ({"in_channels": 4, "out_channels": 4, "graph": "ring"}, "graph"),
        ({"in_channels": 4, "out_channels": 4, "dropout": 1.0}, "dropout"),
    ],
)
def test_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DenseGATv2Conv(**kwargs)
