"""HT model (htkit.ht.model): shapes for every Table 6 variant, no leak across the scenes
of a batch, the sparse attention's top-Nd rule, the positional embedding, the selector; the
history / future lengths are the config's (another time base than Argoverse 1's runs too)."""

from ht_common import AV1_STEPS  # noqa: I001  (first: skips the module without torch; repo on sys.path)

import math

import numpy as np
import pytest
import torch

from htkit.schema import RELATIONS
from htkit.shards import LabelCounts
from htkit.torch import collate
from htkit.ht.model import (ABLATIONS, HT, FeatureSelectionAttention, PositionalEmbedding,
                              SparseSelfAttention, forward_batch, make_config)

# Label counts as a label output's summary gives them (htkit.shards.read_label_counts): agents
# per class S N D F I U, positive and negative lane pairs. N with no agent: smoothed, not -inf.
COUNTS = LabelCounts((1125, 0, 164, 205, 536, 1186), 319, 49_000)


def toy_scene(a, v, seed, sid="toy/1", t_hist=AV1_STEPS["t_hist"], t_fut=AV1_STEPS["t_fut"]):
    rng = np.random.default_rng(seed)
    s = {
        "scene_id": sid,
        "agent_features": rng.normal(size=(a, t_hist, 4)).astype(np.float32),
        "agent_positions": rng.uniform(-10, 10, size=(a, 2)).astype(np.float32),
        "lane_features": rng.normal(size=(v, 6)).astype(np.float32),
        "lane_positions": rng.uniform(-10, 10, size=(v, 2)).astype(np.float32),
        "future": rng.normal(size=(a, t_fut, 2)).astype(np.float32),
        "future_valid": np.ones((a, t_fut), dtype=bool),
        "maneuver": rng.integers(0, 6, size=a),
        "lane_positive": [np.array([i % v]) for i in range(a)],
    }
    s["agent_positions"][0] = 0.0
    for i, r in enumerate(RELATIONS):
        s[r] = np.array([[j, (j + 1 + i) % v] for j in range(0, v, 2)], dtype=np.int64).reshape(-1, 2)
    s["overlap"] = np.zeros((0, 2), dtype=np.int64)  # an empty relation
    return s


def small(ablation="ht", priors=None, **kw):
    torch.manual_seed(0)
    return HT(make_config("tiny", ablation, **{**AV1_STEPS, "d_model": 16, "heads": 2, **kw}), priors=priors).eval()


@pytest.mark.parametrize("ablation", list(ABLATIONS))
def test_shapes_of_every_variant(ablation):
    batch = collate([toy_scene(3, 7, 0), toy_scene(2, 5, 1, "toy/2")])
    out = forward_batch(small(ablation), batch)
    assert out["trajectories"].shape == (5, 6, 30, 2)
    assert out["probabilities"].shape == (5, 6) and out["maneuver_logits"].shape == (5, 6)
    assert out["lane_probabilities"].shape == (2, 3, 7)
    torch.testing.assert_close(out["probabilities"].sum(1), torch.ones(5))
    lane = out["lane_probabilities"]
    assert lane.min() >= 0 and lane.max() <= 1
    assert torch.all(lane[1, :, 5:] == 0)              # padded vectors of the smaller scene
    if ABLATIONS[ablation].get("lane_decision") is False:
        assert torch.all(lane == 0)
    if ABLATIONS[ablation].get("maneuver_decision") is False:
        assert torch.all(out["maneuver_logits"] == 0)


@pytest.mark.parametrize("ablation", ["ht", "full_feature_selection", "lstm_encoder"])
def test_a_batch_gives_what_each_scene_gives_alone(ablation):
    scenes = [toy_scene(3, 7, 0), toy_scene(2, 5, 1, "toy/2")]
    model = small(ablation)
    with torch.no_grad():
        out = forward_batch(model, collate(scenes))
        a0 = 0
        for i, s in enumerate(scenes):
            t = {k: torch.from_numpy(s[k])
                 for k in ["agent_features", "agent_positions", "lane_features", "lane_positions"]}
            one = model(t["agent_features"], t["agent_positions"], t["lane_features"], t["lane_positions"],
                        {r: torch.from_numpy(s[r]) for r in RELATIONS})
            a, v = len(s["agent_features"]), len(s["lane_features"])
            torch.testing.assert_close(out["trajectories"][a0:a0 + a], one["trajectories"], atol=1e-4, rtol=1e-4)
            torch.testing.assert_close(out["probabilities"][a0:a0 + a], one["probabilities"], atol=1e-5, rtol=1e-4)
            torch.testing.assert_close(out["lane_probabilities"][i, :a, :v], one["lane_probabilities"][0],
                                       atol=1e-5, rtol=1e-4)
            a0 += a


def test_sparse_attention_keeps_the_top_nd_queries_by_m():
    torch.manual_seed(0)
    att = SparseSelfAttention(d=4, heads=1, nd_ratio=0.75, length=4)
    assert att.nd == 3
    x = torch.randn(1, 4, 4)
    q, k, v = att.qkv(x).reshape(1, 4, 3, 4).unbind(2)
    s = q[0] @ k[0].T / 2.0
    m = s.max(1).values - s.mean(1)                       # eq. 15
    keep = set(torch.topk(m, 3).indices.tolist())
    rows = [(torch.softmax(s[i], 0) @ v[0]) if i in keep else v[0].mean(0) for i in range(4)]
    want = att.out(torch.stack(rows)[None])
    torch.testing.assert_close(att(x), want)
    vanilla = SparseSelfAttention(d=4, heads=1, nd_ratio=0.75, length=4, sparse=False)
    vanilla.load_state_dict(att.state_dict())
    torch.testing.assert_close(vanilla(x), att.out((torch.softmax(s, 1) @ v[0])[None]))


def test_positional_embedding_is_eqs_1_and_2():
    pe = PositionalEmbedding(8, 20).pe
    pos, i = 7, 2
    assert math.isclose(pe[pos, 2 * i].item(), math.sin(pos / 40 ** (2 * i / 8)), rel_tol=1e-5)
    assert math.isclose(pe[pos, 2 * i + 1].item(), math.cos(pos / 40 ** (2 * i / 8)), rel_tol=1e-5)


def test_selector_ignores_context_beyond_the_threshold():
    torch.manual_seed(0)
    fs = FeatureSelectionAttention(8).eval()
    base, pb = torch.randn(2, 8), torch.tensor([[0.0, 0.0], [50.0, 0.0]])
    ctx, pc = torch.randn(2, 8), torch.tensor([[1.0, 1.0], [3.0, 0.0]])
    att, _ = fs(base, pb, None, ctx, pc, None, threshold=5.0)
    # base 1 has no context within 5 m: eq. 25 leaves phi(x_base)
    torch.testing.assert_close(att[1], fs.norm_att(base[1]))
    moved = pc.clone()
    moved[1] = torch.tensor([30.0, 0.0])                  # out of base 0's reach
    att2, _ = fs(base, pb, None, ctx, moved, None, threshold=5.0)
    att3, _ = fs(base, pb, None, ctx[:1], pc[:1], None, threshold=5.0)
    torch.testing.assert_close(att2, att3)
    full, _ = fs(base, pb, None, ctx, pc, None, threshold=None)
    assert not torch.allclose(full[1], att[1])


def test_lane_probabilities_are_the_sigmoid_weights():
    batch = collate([toy_scene(3, 7, 0)])
    out = forward_batch(small(), batch)
    torch.testing.assert_close(out["lane_probabilities"], torch.sigmoid(out["lane_logits"]))


def test_lane_attention_has_a_bias_at_the_base_rate_logit():
    model = small(priors=COUNTS)
    bias = model.lane_att.bias
    assert isinstance(bias, torch.nn.Parameter) and bias.requires_grad and bias.numel() == 1
    rate = (319 + 1) / (319 + 49_000 + 2)                                 # the labels' positive pairs, smoothed
    assert COUNTS.lane_positive_rate() == pytest.approx(rate)
    assert float(bias.detach()) == pytest.approx(math.log(rate / (1 - rate)), abs=1e-6)
    assert float(torch.sigmoid(bias.detach())) == pytest.approx(rate, rel=1e-5)
    # the bias sits inside the sigmoid of eq. 26: the logits move by exactly b
    batch = collate([toy_scene(3, 7, 0)])
    with torch.no_grad():
        before = forward_batch(model, batch)["lane_logits"]
        model.lane_att.bias.fill_(0.0)
        after = forward_batch(model, batch)["lane_logits"]
    torch.testing.assert_close(before - after, torch.full_like(before, math.log(rate / (1 - rate))))
    assert not hasattr(small("no_lane_decision", priors=COUNTS).lane_att, "bias")   # softmax: no lane decision
    assert float(small().lane_att.bias.detach()) == 0.0                  # no labels: the weights start at 0.5


def test_maneuver_head_starts_at_the_class_prior():
    counts = torch.tensor(COUNTS.maneuvers, dtype=torch.float32) + 1       # add-one: N (no agent) is rare, not -inf
    torch.testing.assert_close(torch.softmax(small(priors=COUNTS).maneuver.bias.detach(), 0), counts / counts.sum())
    assert torch.isfinite(small(priors=COUNTS).maneuver.bias).all()
    torch.testing.assert_close(torch.softmax(small().maneuver.bias.detach(), 0), torch.full((6,), 1 / 6))
    with pytest.raises(ValueError, match="label counts of 5 classes"):
        small(priors=LabelCounts((1, 2, 3, 4, 5), 1, 10))


def test_only_the_lane_loss_trains_the_lane_decision():
    """The weighted sum of eq. 26 uses the weights detached: the trajectory terms give Q, K and
    the bias no gradient, the lane BCE does."""
    model = small().train()
    batch = collate([toy_scene(3, 7, 0), toy_scene(2, 5, 1, sid="toy/2")])
    out = forward_batch(model, batch)
    dec = [model.lane_att.q.weight, model.lane_att.k.weight, model.lane_att.bias]
    grads = torch.autograd.grad(out["trajectories"].square().sum() + out["maneuver_logits"].sum(), dec,
                                allow_unused=True)
    assert all(g is None or float(g.abs().max()) == 0.0 for g in grads)
    grads = torch.autograd.grad(out["lane_logits"].sum(), dec)
    assert all(float(g.abs().max()) > 0.0 for g in grads)
    g_v, = torch.autograd.grad(out["trajectories"].square().sum(), [model.lane_att.v.weight])
    assert float(g_v.abs().max()) > 0.0                                # V: still the trajectories' context


@pytest.mark.parametrize("ablation", ["ht", "lstm_encoder", "no_feature_selection"])
def test_a_model_of_50_history_and_60_future_steps_runs(ablation):
    model = small(ablation, t_hist=50, t_fut=60, nx=3)
    if ablation == "ht":
        # the Conv1d / max-pool halves L from t_hist (rounding up): 50, 25, 13; Nd = ceil(0.75 L)
        assert [b.att.nd for b in model.agent_enc.blocks] == [38, 19, 10]
        assert model.agent_enc.pe.pe.shape[0] == 50
    scenes = [toy_scene(3, 7, 0, t_hist=50, t_fut=60), toy_scene(2, 5, 1, "toy/2", t_hist=50, t_fut=60)]
    with torch.no_grad():
        out = forward_batch(model, collate(scenes))
        assert out["trajectories"].shape == (5, 6, 60, 2) and out["probabilities"].shape == (5, 6)
        assert torch.isfinite(out["trajectories"]).all()
        s = scenes[1]
        one = model(*(torch.from_numpy(s[k]) for k in ["agent_features", "agent_positions", "lane_features",
                                                          "lane_positions"]),
                    {r: torch.from_numpy(s[r]) for r in RELATIONS})
        assert one["trajectories"].shape == (2, 6, 60, 2) and one["lane_probabilities"].shape == (1, 2, 5)
        with pytest.raises(ValueError, match="agent_features has 20 history steps, the model was built for "
                                             "t_hist = 50"):
            forward_batch(model, collate([toy_scene(2, 5, 1)]))


def test_the_config_has_no_default_time_base():
    with pytest.raises(TypeError, match="t_hist"):
        make_config("tiny")
    with pytest.raises(ValueError, match="t_fut = 0"):
        make_config("tiny", t_hist=50, t_fut=0)


def test_the_input_layers_take_the_contracts_feature_widths():
    from htkit.schema import AGENT_FEATURE_WIDTH, LANE_FEATURE_WIDTH, _input_width

    # a_t = (dx, dy, class, flag) and m_f = (dx, dy, heading, turn, traf, intersect), paper §3.1
    assert (AGENT_FEATURE_WIDTH, LANE_FEATURE_WIDTH) == (4, 6)
    model = small()
    assert model.agent_enc.inp.in_features == AGENT_FEATURE_WIDTH
    assert model.lane_feat[0].in_features == LANE_FEATURE_WIDTH
    toy = {"inputs": [{"name": "lane_features", "shape": ["V", "F"]}]}
    with pytest.raises(RuntimeError, match="no input agent_features"):
        _input_width(toy, "agent_features")
    with pytest.raises(RuntimeError, match="no input lane_features with a fixed last dimension"):
        _input_width(toy, "lane_features")
