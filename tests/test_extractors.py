"""GATv2Extractor / CrowdMLPExtractor: invariances, padding, empty crowds, batch consistency, SB3 contract."""

from typing import Any

import numpy as np
import pytest
import torch
import torch_geometric.nn as pyg_nn
from gymnasium import spaces
from torch import nn

from sb3_irrl.policies import CrowdMLPExtractor, GATv2Extractor, NodeTypeEmbedding

MAX_HUMANS = 5


def make_space(max_humans: int = MAX_HUMANS, base_action: bool = True) -> spaces.Dict:
    d: dict[str, spaces.Space] = {
        "robot": spaces.Box(-np.inf, np.inf, (5,), np.float32),
        "humans": spaces.Box(-np.inf, np.inf, (max_humans, 4), np.float32),
        "mask": spaces.Box(0.0, 1.0, (max_humans,), np.float32),
    }
    if base_action:
        d["base_action"] = spaces.Box(-1.0, 1.0, (2,), np.float32)
    return spaces.Dict(d)


def make_obs(
    n_humans: list[int], dtype: torch.dtype = torch.float32, seed: int = 0, pad_value: float | None = 0.0
) -> dict[str, torch.Tensor]:
    """A batch of observations; padded rows are zero (like the env) or random when ``pad_value`` is None."""
    gen = torch.Generator().manual_seed(seed)
    batch = len(n_humans)
    humans = torch.randn(batch, MAX_HUMANS, 4, generator=gen, dtype=dtype) * 3
    mask = (torch.arange(MAX_HUMANS)[None, :] < torch.tensor(n_humans)[:, None]).to(dtype)
    if pad_value is not None:
        humans = torch.where(mask[..., None] > 0, humans, torch.full_like(humans, pad_value))
    return {
        "robot": torch.randn(batch, 5, generator=gen, dtype=dtype) * 3,
        "humans": humans,
        "mask": mask,
        "base_action": torch.rand(batch, 2, generator=gen, dtype=dtype) * 2 - 1,
    }


VARIANTS = [
    {},
    {"n_layers": 2},
    {"n_layers": 2, "graph": "complete", "heads": 2},
    {"n_layers": 3, "graph": "complete", "heads": 2, "concat": False, "residual": True, "share_weights": True},
    {"n_layers": 2, "graph": "star", "heads": 3, "residual": True},
    {"robot_skip": True},
    {"n_layers": 2, "heads": 2, "robot_skip": True},
]


def make_extractor(dtype: torch.dtype = torch.float32, **kwargs: object) -> GATv2Extractor:
    torch.manual_seed(0)
    return GATv2Extractor(make_space(), hidden_dim=16, **kwargs).to(dtype)  # type: ignore[arg-type]


def test_node_type_embedding_equals_two_linears() -> None:
    torch.manual_seed(0)
    emb = NodeTypeEmbedding(5, 4, MAX_HUMANS, 8).double()
    lin_r, lin_h = nn.Linear(5, 8).double(), nn.Linear(4, 8).double()
    with torch.no_grad():
        lin_r.weight.copy_(emb.weight[:5].t())
        lin_r.bias.copy_(emb.weight[5])
        lin_h.bias.copy_(emb.weight[6])
        lin_h.weight.copy_(emb.weight[7:].t())
    obs = make_obs([3, 0], torch.float64)
    expected = torch.cat((lin_r(obs["robot"]).unsqueeze(1), lin_h(obs["humans"])), dim=1)
    assert torch.allclose(emb(obs["robot"], obs["humans"]), expected, atol=1e-13)
    # nn.Linear's default init scale per node type
    assert emb.weight[:6].abs().max() <= 1 / np.sqrt(5) and emb.weight[6:].abs().max() <= 0.5


def test_features_dim_and_base_action() -> None:
    ext = GATv2Extractor(make_space(), hidden_dim=16, heads=2)
    assert ext.crowd_dim == 32 and ext.features_dim == 34
    obs = make_obs([2, 5])
    out = ext(obs)
    assert out.shape == (2, 34)
    assert torch.equal(out[:, 32:], obs["base_action"])
    assert GATv2Extractor(make_space(), hidden_dim=16, heads=2, concat=False).features_dim == 18
    assert GATv2Extractor(make_space(), hidden_dim=16, include_base_action=False).features_dim == 16
    assert GATv2Extractor(make_space(base_action=False), hidden_dim=16).features_dim == 16  # key absent: ignored


@pytest.mark.parametrize("n_layers", [1, 2])
def test_robot_skip_appends_the_robot_embedding(n_layers: int) -> None:
    """robot_skip: features = [GATv2 robot output, ReLU(robot embedding), base action]; the skip ignores the crowd."""
    ext = make_extractor(torch.float64, n_layers=n_layers, robot_skip=True)
    plain = make_extractor(torch.float64, n_layers=n_layers)  # same seed: same parameters
    assert ext.features_dim == 16 + 16 + 2 and plain.features_dim == 16 + 2
    obs = make_obs([5, 2, 0], torch.float64, seed=4)
    out = ext(obs)
    assert torch.equal(out[:, :16], plain(obs)[:, :16])
    robot_embedding = torch.relu(obs["robot"] @ ext.embed.weight[:5] + ext.embed.weight[5])
    assert torch.allclose(out[:, 16:32], robot_embedding, atol=1e-12)
    assert torch.equal(out[:, 32:], obs["base_action"])
    moved = dict(obs, humans=obs["humans"] + 1.0)
    assert torch.equal(ext(moved)[:, 16:], out[:, 16:])
    assert not torch.allclose(ext(moved)[:2, :16], out[:2, :16])  # the attention part does see the crowd


@pytest.mark.parametrize("kwargs", VARIANTS, ids=str)
def test_permutation_invariance(kwargs: dict) -> None:
    """Any permutation of the pedestrian rows (padding rows included, mask permuted with them)."""
    ext = make_extractor(torch.float64, **kwargs)
    obs = make_obs([5, 3, 1, 0, 4], torch.float64, seed=1)
    ref = ext(obs)
    gen = torch.Generator().manual_seed(2)
    for _ in range(5):
        perm = torch.randperm(MAX_HUMANS, generator=gen)
        permuted = dict(obs, humans=obs["humans"][:, perm], mask=obs["mask"][:, perm])
        assert torch.allclose(ext(permuted), ref, atol=1e-12, rtol=0)
    ext32 = make_extractor(torch.float32, **kwargs)
    obs32 = {k: v.float() for k, v in obs.items()}
    perm = torch.tensor([4, 2, 0, 3, 1])
    out = ext32(dict(obs32, humans=obs32["humans"][:, perm], mask=obs32["mask"][:, perm]))
    assert torch.allclose(out, ext32(obs32), atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("kwargs", VARIANTS, ids=str)
def test_padding_rows_have_no_effect(kwargs: dict) -> None:
    """Random (large) values in padded rows give bit-identical outputs and exactly zero gradients there."""
    ext = make_extractor(torch.float32, **kwargs)
    n_humans = [0, 1, 2, 3, 4, 5]
    clean = make_obs(n_humans, seed=3)
    noisy = make_obs(n_humans, seed=3, pad_value=None)
    noisy["humans"] = torch.where(clean["mask"][..., None] > 0, clean["humans"], noisy["humans"] * 100)
    assert not torch.equal(noisy["humans"], clean["humans"])
    noisy["humans"].requires_grad_(True)
    out = ext(noisy)
    assert torch.equal(out, ext(clean))
    out.sum().backward()
    grad = noisy["humans"].grad
    assert grad is not None
    pad = clean["mask"] == 0
    assert torch.equal(grad[pad], torch.zeros_like(grad[pad]))
    assert grad[~pad].abs().sum() > 0


@pytest.mark.parametrize("kwargs", VARIANTS, ids=str)
def test_no_pedestrians_finite(kwargs: dict) -> None:
    ext = make_extractor(torch.float32, **kwargs)
    obs = make_obs([0, 0, 0], seed=4, pad_value=None)  # masked rows hold random numbers
    obs["robot"].requires_grad_(True)
    out = ext(obs)
    assert torch.isfinite(out).all()
    out.square().sum().backward()
    grads = [p.grad for p in ext.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    assert obs["robot"].grad is not None and torch.isfinite(obs["robot"].grad).all()
    assert obs["robot"].grad.abs().sum() > 0


def test_no_pedestrians_is_robot_self_loop() -> None:
    """One layer, no pedestrians: crowd feature = lin_l(relu(robot embedding)) + bias."""
    ext = make_extractor(torch.float64)
    conv: Any = ext.convs[0]
    with torch.no_grad():
        conv.bias.normal_()
    obs = make_obs([0, 0], torch.float64, seed=5)
    emb = ext.activation(ext.embed(obs["robot"], obs["humans"]))[:, 0]
    expected = emb @ conv.weight_l + conv.bias_l + conv.bias
    assert torch.allclose(ext(obs)[:, :16], expected, atol=1e-13)


@pytest.mark.parametrize("kwargs", VARIANTS, ids=str)
def test_batch_of_one_equals_batch_of_256(kwargs: dict) -> None:
    ext = make_extractor(torch.float32, **kwargs)
    gen = torch.Generator().manual_seed(6)
    n_humans = torch.randint(0, MAX_HUMANS + 1, (256,), generator=gen).tolist()
    obs = make_obs(n_humans, seed=7)
    big = ext(obs)
    worst = 0.0
    for i in range(0, 256, 15):
        single = ext({k: v[i : i + 1] for k, v in obs.items()})
        worst = max(worst, (single - big[i : i + 1]).abs().max().item())
    assert worst <= 1e-5, worst


@pytest.mark.parametrize("n_layers, heads, graph", [(1, 1, "star"), (2, 2, "star"), (2, 2, "complete")])
def test_extractor_matches_pyg_stack(n_layers: int, heads: int, graph: str) -> None:
    """The wiring (embedding, activation between layers, robot node output; fast path for one layer) against PyG."""
    ext = make_extractor(torch.float64, n_layers=n_layers, graph=graph, heads=heads)
    torch.manual_seed(1)
    convs = [pyg_nn.GATv2Conv(16 if i == 0 else 16 * heads, 16, heads=heads).double() for i in range(n_layers)]
    for mine, ref in zip(ext.convs, convs, strict=True):
        with torch.no_grad():
            ref.bias.normal_()
        mine.copy_from_pyg(ref)  # type: ignore[operator]
    n_humans = [0, 5, 2]
    obs = make_obs(n_humans, torch.float64, seed=8)
    out = ext(obs)[:, : 16 * heads]
    for b, n in enumerate(n_humans):
        x = ext.activation(ext.embed(obs["robot"][b : b + 1], obs["humans"][b : b + 1]))[0, : n + 1]
        nodes = range(n + 1)
        if graph == "star":
            pairs = [(j, 0) for j in range(1, n + 1)]
        else:
            pairs = [(j, i) for j in nodes for i in nodes if i != j]
        edge_index = torch.tensor(pairs, dtype=torch.long).t().reshape(2, -1)
        for conv in convs[:-1]:
            x = ext.activation(conv(x, edge_index))
        ref = convs[-1](x, edge_index)[0]
        assert torch.allclose(out[b], ref, atol=1e-12), (b, (out[b] - ref).abs().max())


@pytest.mark.parametrize("n_humans", [[5, 5, 5], [5, 0, 3]], ids=["all-real", "padded"])
def test_fast_path_equals_general_path(n_humans: list[int]) -> None:
    """The default configuration's inlined path gives the values and gradients of the general layer code."""
    fast = make_extractor(torch.float64)
    slow = make_extractor(torch.float64)
    slow.convs[0]._fast = False  # type: ignore[assignment]
    assert fast.convs[0].fast_path_ok() and not slow.convs[0].fast_path_ok()  # type: ignore[operator]
    obs = make_obs(n_humans, torch.float64, seed=10)
    out_fast, out_slow = fast(obs), slow(obs)
    assert torch.allclose(out_fast, out_slow, atol=1e-13, rtol=0)
    out_fast.square().sum().backward()
    out_slow.square().sum().backward()
    for (name, a), b in zip(fast.named_parameters(), slow.parameters(), strict=True):
        assert a.grad is not None and b.grad is not None
        assert torch.allclose(a.grad, b.grad, atol=1e-12, rtol=0), name


def test_crowd_mlp_extractor() -> None:
    ext = CrowdMLPExtractor(make_space(), hidden_dim=16)
    assert ext.features_dim == 18
    obs = make_obs([3, 0])
    out = ext(obs)
    assert out.shape == (2, 18) and torch.equal(out[:, 16:], obs["base_action"])
    flat = CrowdMLPExtractor(make_space(base_action=False), n_layers=0)
    assert flat.features_dim == 5 + MAX_HUMANS * 5
    raw = flat(obs)
    assert torch.equal(raw[:, :5], obs["robot"]) and torch.equal(raw[:, -MAX_HUMANS:], obs["mask"])


@pytest.mark.parametrize(
    "space, match",
    [
        (spaces.Box(-1, 1, (3,)), "Dict"),
        (spaces.Dict({"robot": spaces.Box(-1, 1, (5,)), "humans": spaces.Box(-1, 1, (5, 4))}), "mask"),
        (
            spaces.Dict(
                {"robot": spaces.Box(-1, 1, (5,)), "humans": spaces.Box(-1, 1, (5, 4)), "mask": spaces.Box(0, 1, (4,))}
            ),
            "mask",
        ),
        (
            spaces.Dict(
                {"robot": spaces.Box(-1, 1, (5,)), "humans": spaces.Box(-1, 1, (20,)), "mask": spaces.Box(0, 1, (5,))}
            ),
            "humans",
        ),
    ],
)
def test_bad_spaces(space: spaces.Space, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        GATv2Extractor(space)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=match):
        CrowdMLPExtractor(space)  # type: ignore[arg-type]


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="n_layers"):
        GATv2Extractor(make_space(), n_layers=0)
    with pytest.raises(ValueError, match="graph"):
        GATv2Extractor(make_space(), graph="ring")


@pytest.mark.parametrize("kwargs", [{}, {"n_layers": 2, "heads": 2}], ids=str)
def test_robot_attention_is_the_attention_the_forward_pass_uses(kwargs: dict) -> None:
    """robot_attention: rows sum to 1 per head, 0 on padding, and reproduce the robot node's output."""
    ext = make_extractor(torch.float64, include_base_action=False, **kwargs)
    obs = make_obs([5, 2, 0], torch.float64, seed=5)
    alpha = ext.robot_attention(obs)
    heads = kwargs.get("heads", 1)
    assert alpha.shape == (3, 1 + MAX_HUMANS, heads)
    assert torch.allclose(alpha.sum(1), torch.ones(3, heads, dtype=torch.float64), atol=1e-12)
    assert torch.all(alpha[1, 3:] == 0) and torch.all(alpha[2, 1:] == 0) and torch.all(alpha[2, 0] == 1)
    # rebuild the robot node output from the coefficients: sum_j alpha_j W_l x_j + bias
    x = torch.relu(ext.embed(obs["robot"], obs["humans"]))
    for conv in ext._conv_list[:-1]:
        x = torch.relu(conv(x, torch.constant_pad_nd(obs["mask"] == 0, (1, 0), False)))
    last = ext._conv_list[-1]
    x_l = (x @ last.weight_l + last.bias_l).view(3, 1 + MAX_HUMANS, heads, 16)
    rebuilt = (alpha.unsqueeze(-1) * x_l).sum(1).reshape(3, heads * 16) + last.bias
    assert torch.allclose(ext(obs), rebuilt, atol=1e-10)
