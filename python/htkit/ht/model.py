"""The Holistic Transformer of paper §3.2 (../shared/paper/holistic_transformer.md).

Encoder: agents through input representation + positional embedding (eqs. 1-2) and Nx blocks of
sparse multi-head self-attention (top Nd queries by M, eq. 15-17) + feed-forward (eq. 18) +
Conv1d/max-pool; lane vectors through Ng LaneGCN blocks over the 16 relations of docs/reference.md §3
(eq. 19) giving the static lanes X_SL, then agent -> lane-vector feature selection and Ng more
LaneGCN blocks giving the dynamic lanes X_DL. Feature-selection network: Na blocks of
feature-selection sparse attention (eqs. 20-25), agent -> lane and agent -> agent, then the
sigmoid lane attention (eq. 26) whose weights are the lane decision. Decoder: maneuver head on
the concatenated X_att, K trajectory heads (linear ResNet blocks), mode probabilities from a
selector-less feature-selection attention of each agent to its K predicted endpoints.

Every forward works on a batch of scenes stacked along the agent / vector axes (data.collate):
`agent_batch` / `lane_batch` give each element's scene, attention never crosses scenes. With
`layout=None` the inputs are one scene (the ONNX export path).

The history and future lengths (t_hist, t_fut: the contract's t_hst, t_fut) are not constants
but part of HTConfig, taken from the shards' time base (data.ShardDataset.time_base; 20 and 30
for Argoverse 1) and saved in every checkpoint's config; the agent encoder's positional
embedding, its per-block Nd and the trajectory heads are sized by them.

Choices where the paper is silent are listed in python/README.md of the repository.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from ..shards import LabelCounts
from . import AGENT_FEATURE_WIDTH, LANE_FEATURE_WIDTH, MANEUVERS, RELATIONS

ENCODERS = ("sparse", "vanilla", "lstm")
SELECTIONS = ("sparse", "none", "full")

# The decision heads' biases start at the base rates of the labels trained on (README, choices):
# HT(cfg, priors) takes them from the label output's summary (htkit.shards.LabelCounts: agents
# per maneuver class S N D F I U, positive and negative (judged agent, lane vector) pairs);
# without priors (no labels) they start neutral: uniform classes, lane weights at 0.5.


def maneuver_bias(priors: LabelCounts | None) -> torch.Tensor:
    """The maneuver head's initial bias: the log class shares of `priors` (softmax of it = the
    shares), zeros (uniform) without."""
    if priors is None:
        return torch.zeros(len(MANEUVERS))
    if len(priors.maneuvers) != len(MANEUVERS):
        raise ValueError(f"label counts of {len(priors.maneuvers)} classes, the model has {MANEUVERS}")
    return torch.log(torch.tensor(priors.maneuver_shares(), dtype=torch.float32))


def lane_bias(priors: LabelCounts | None) -> float:
    """The lane decision's initial bias b (eq. 26): the logit of the positive rate of `priors`'
    lane pairs (about -5 on the shared scenes: 1 pair in ~150 is positive), 0 without."""
    if priors is None:
        return 0.0
    rate = priors.lane_positive_rate()
    return math.log(rate / (1.0 - rate))


@dataclass
class HTConfig:
    t_hist: int                 # history steps (t = 0 included) of the shards' time base
    t_fut: int                  # future steps predicted, the time base's
    d_model: int = 128
    heads: int = 4
    nd_ratio: float = 0.75      # Nd = ceil(nd_ratio * L) queries kept per sparse attention
    nx: int = 3                 # sparse-attention + Conv1d blocks (agent encoder)
    ng: int = 4                 # LaneGCN blocks (static lanes; as many again for the dynamic lanes)
    na: int = 2                 # feature-selection blocks (each: agent->lane, agent->agent)
    k: int = 6                  # modes
    th_lane_from_agent: float = 7.0   # eps_th of agent -> lane-vector selection (dynamic lanes), m
    th_agent_to_lane: float = 6.0     # eps_th of agent -> lane selection, m
    th_agent_to_agent: float = 100.0  # eps_th of agent -> agent selection, m
    encoder: str = "sparse"           # Table 6: sparse | vanilla | lstm
    feature_selection: str = "sparse" # Table 6: sparse | none | full
    lane_decision: bool = True        # Table 6: No X_lane^att when False
    maneuver_decision: bool = True    # Table 6: No X_bc^att when False

    def __post_init__(self):
        for name in ("t_hist", "t_fut"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"HTConfig.{name} = {v!r}: a positive number of steps (the shards' time base)")
        assert self.encoder in ENCODERS, self.encoder
        assert self.feature_selection in SELECTIONS, self.feature_selection
        assert self.d_model % self.heads == 0


# Sizes of the named configs; the time base (t_hist, t_fut) is the data's, given to make_config.
CONFIGS: dict[str, dict[str, Any]] = {
    "paper": {},
    "tiny": {"d_model": 32, "heads": 2, "nx": 2, "ng": 2, "na": 1},
}

# Table 6 variants as overrides of a config.
ABLATIONS: dict[str, dict[str, Any]] = {
    "ht": {},
    "vanilla_attention": {"encoder": "vanilla"},
    "lstm_encoder": {"encoder": "lstm"},
    "no_feature_selection": {"feature_selection": "none"},
    "full_feature_selection": {"feature_selection": "full"},
    "no_decision": {"lane_decision": False, "maneuver_decision": False},
    "no_lane_decision": {"lane_decision": False},
    "no_maneuver_decision": {"maneuver_decision": False},
}


def make_config(name: str = "tiny", ablation: str = "ht", *, t_hist: int, t_fut: int, **overrides) -> HTConfig:
    """The named config with an ablation and overrides, for t_hist history and t_fut future
    steps (the shards' time base: ds.time_base.history_steps, .future_steps)."""
    cfg = HTConfig(t_hist=t_hist, t_fut=t_fut, **CONFIGS[name])
    return replace(cfg, **{**ABLATIONS[ablation], **overrides})


def scatter_sum(index: torch.Tensor, src: torch.Tensor, n_like: torch.Tensor) -> torch.Tensor:
    """out[i] = sum of src[j] with index[j] = i, shaped like n_like ([N, d]). Training: index_add
    (its backward is a gather). Export: index_put(accumulate) -> ScatterND(reduction=add), which
    moves whole rows (ScatterElements on an expanded index was 55 % of ORT's time) and takes an
    empty index (E = 0)."""
    if torch.onnx.is_in_onnx_export():
        return _ScatterAddRows.apply(torch.zeros_like(n_like), index, src)
    return torch.zeros_like(n_like).index_add(0, index, src)


class _ScatterAddRows(torch.autograd.Function):
    """index_add along dim 0, exported as ScatterND(reduction=add) (opset 16+). The exporter's
    own index_put(accumulate=True) is wrong with repeated indices (caught by the parity check)."""

    @staticmethod
    def forward(ctx, base, index, src):
        return base.index_add(0, index, src)

    @staticmethod
    def symbolic(g, base, index, src):
        axis = g.op("Constant", value_t=torch.tensor([1], dtype=torch.int64))
        return g.op("ScatterND", base, g.op("Unsqueeze", index, axis), src, reduction_s="add")


class FeedForward(nn.Module):
    """Eq. 18: phi(x + ReLU(x W1 + b1) W2 + b2), 4 d_model hidden."""

    def __init__(self, d):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(d, 4 * d), nn.ReLU(), nn.Linear(4 * d, d))
        self.norm = nn.LayerNorm(d)

    def forward(self, x):
        return self.norm(x + self.net(x))


class PositionalEmbedding(nn.Module):
    """Eqs. 1-2 with the paper's base 2 t_hst (not the usual 10000)."""

    def __init__(self, d, length):
        super().__init__()
        pos = torch.arange(length, dtype=torch.float32)[:, None]
        i = torch.arange(0, d, 2, dtype=torch.float32)[None, :]
        angle = pos / torch.pow(torch.tensor(2.0 * length), i / d)
        pe = torch.zeros(length, d)
        pe[:, 0::2] = torch.sin(angle)
        pe[:, 1::2] = torch.cos(angle[:, : d // 2])
        self.pe: torch.Tensor
        self.register_buffer("pe", pe, persistent=False)

    def forward(self, x):  # [N, L, d]
        return x + self.pe[: x.shape[1]]


class SparseSelfAttention(nn.Module):
    """Multi-head self-attention over time keeping, per head, the Nd queries of largest
    M = max_j(q_i k_j / sqrt(d)) - mean_j(q_i k_j / sqrt(d)) (eq. 15, eq. 16); the other
    queries give the mean of V (the uniform attention the paper's argument calls redundant,
    as in Informer's ProbSparse). sparse=False: vanilla attention (Table 6)."""

    def __init__(self, d, heads, nd_ratio, length, sparse=True):
        super().__init__()
        self.h, self.dh, self.sparse = heads, d // heads, sparse
        self.nd = max(1, min(length, math.ceil(nd_ratio * length)))   # Nd of this block's L
        self.qkv = nn.Linear(d, 3 * d)
        self.out = nn.Linear(d, d)

    def forward(self, x):  # [N, L, d]
        length, d = x.shape[1], x.shape[2]
        q, k, v = self.qkv(x).reshape(-1, length, 3, self.h, self.dh).permute(2, 0, 3, 1, 4).unbind(0)
        scores = q @ k.transpose(-1, -2) / math.sqrt(self.dh)   # [N, h, L, L]
        att = torch.softmax(scores, dim=-1) @ v                  # [N, h, L, dh]
        if self.sparse:
            m = scores.amax(dim=-1) - scores.mean(dim=-1)        # eq. 15, [N, h, L]
            top = torch.topk(m, self.nd, dim=-1).indices
            keep = torch.zeros_like(m).scatter(-1, top, 1.0).unsqueeze(-1)
            att = keep * att + (1.0 - keep) * v.mean(dim=-2, keepdim=True)
        att = att.permute(0, 2, 1, 3).reshape(-1, length, d)
        return self.out(att)


class AgentEncoderBlock(nn.Module):
    """Sparse attention (eq. 17) + feed-forward (eq. 18) + Conv1d / ELU / max-pool (no shortcut)."""

    def __init__(self, cfg: HTConfig, length: int):
        super().__init__()
        d = cfg.d_model
        self.att = SparseSelfAttention(d, cfg.heads, cfg.nd_ratio, length, sparse=cfg.encoder == "sparse")
        self.norm = nn.LayerNorm(d)
        self.ff = FeedForward(d)
        self.conv = nn.Conv1d(d, d, kernel_size=3, padding=1)
        self.conv_norm = nn.LayerNorm(d)
        self.pool = nn.MaxPool1d(kernel_size=3, stride=2, padding=1)

    def forward(self, x):  # [N, L, d] -> [N, ceil(L / 2), d]
        x = self.ff(self.norm(x + self.att(x)))
        y = self.conv(x.transpose(1, 2)).transpose(1, 2)
        y = F.elu(self.conv_norm(y))
        return self.pool(y.transpose(1, 2)).transpose(1, 2)


class AgentEncoder(nn.Module):
    def __init__(self, cfg: HTConfig):
        super().__init__()
        d = cfg.d_model
        self.kind = cfg.encoder
        self.t_hist = cfg.t_hist
        self.inp = nn.Linear(AGENT_FEATURE_WIDTH, d)
        if self.kind == "lstm":
            self.lstm = nn.LSTM(d, d, batch_first=True)
        else:
            self.pe = PositionalEmbedding(d, cfg.t_hist)
            # L halves (rounding up) after each block's max-pool (MaxPool1d(3, 2, pad 1) gives
            # ceil(L / 2)), from t_hist: 20, 10, 5 for Argoverse 1; 50, 25, 13 for 50 steps.
            self.blocks = nn.ModuleList([AgentEncoderBlock(cfg, -(-cfg.t_hist // 2 ** b)) for b in range(cfg.nx)])
        self.pos = nn.Sequential(nn.Linear(2, d), nn.ReLU(), nn.Linear(d, d))
        self.norm = nn.LayerNorm(d)

    def forward(self, feats, positions):  # [A, t_hist, AGENT_FEATURE_WIDTH], [A, 2] -> [A, d]
        if not torch.onnx.is_in_onnx_export() and feats.shape[1] != self.t_hist:
            raise ValueError(f"agent_features has {feats.shape[1]} history steps, the model was built for "
                             f"t_hist = {self.t_hist} (HTConfig, the training shards' time base)")
        x = self.inp(feats)
        if self.kind == "lstm":
            _, (h, _) = self.lstm(x)
            x = h[-1]
        else:
            x = self.pe(x)
            for b in self.blocks:
                x = b(x)
            x = x.amax(dim=1)
        return torch.relu(self.norm(x + self.pos(positions)))


class LaneGCNBlock(nn.Module):
    """One LaneGCN fusion block (eq. 19): a linear map per relation, gathered at v and summed at
    u, plus the vector's own map; norm + ReLU, a linear layer + norm, residual, ReLU."""

    def __init__(self, d):
        super().__init__()
        self.self_map = nn.Linear(d, d, bias=False)
        self.rel = nn.Linear(d, d * len(RELATIONS), bias=False)
        self.norm1 = nn.LayerNorm(d)
        self.lin = nn.Linear(d, d, bias=False)
        self.norm2 = nn.LayerNorm(d)

    def forward(self, x, edges):  # [V, d], {rel: [E, 2]}
        d = x.shape[1]
        nr = len(RELATIONS)
        msgs = self.rel(x).reshape(x.shape[0] * nr, d)   # row v * nr + r: W_r x_v
        u = torch.cat([edges[name][:, 0] for name in RELATIONS])
        src = torch.cat([edges[name][:, 1] * nr + r for r, name in enumerate(RELATIONS)])
        agg = scatter_sum(u, msgs.index_select(0, src), x)
        y = torch.relu(self.norm1(self.self_map(x) + agg))
        y = self.norm2(self.lin(y))
        return torch.relu(y + x)


def _pairs(p_base, p_ctx, threshold, exclude_self):
    if threshold is None:
        mask = torch.ones(p_base.shape[0], p_ctx.shape[0], dtype=torch.bool, device=p_base.device)
    else:
        diff = p_base.unsqueeze(1) - p_ctx.unsqueeze(0)
        mask = (diff * diff).sum(-1) < threshold * threshold           # eq. 20
    if exclude_self:  # (not torch.eye: ORT has no bool EyeLike)
        idx = torch.arange(p_base.shape[0], device=p_base.device)
        mask = mask & (idx.unsqueeze(1) != idx.unsqueeze(0))
    pairs = torch.nonzero(mask)
    return pairs[:, 0], pairs[:, 1]


def select_pairs(p_base, b_base, p_ctx, b_ctx, threshold, exclude_self=False):
    """The tensor-of-interest selector (eq. 20): (base, context) index pairs of one scene closer
    than threshold (None: all pairs); b_base / b_ctx (scene of each row, sorted) keep pairs
    inside a scene, scene by scene (no [N_base, N_ctx] matrix over the whole batch)."""
    if b_base is None:
        return _pairs(p_base, p_ctx, threshold, exclude_self)
    nb = torch.bincount(b_base).tolist()
    nc = torch.bincount(b_ctx, minlength=len(nb)).tolist()
    his, wis, ob, oc = [], [], 0, 0
    for i in range(len(nb)):
        h, w = _pairs(p_base[ob:ob + nb[i]], p_ctx[oc:oc + nc[i]], threshold, exclude_self)
        his.append(h + ob)
        wis.append(w + oc)
        ob, oc = ob + nb[i], oc + nc[i]
    return torch.cat(his), torch.cat(wis)


class FeatureSelectionAttention(nn.Module):
    """Feature-selection sparse attention, eqs. 20-25: the selector keeps the (base, context)
    pairs closer than eps_th (None: every pair, the 'full feature selection' of Table 6); each
    pair's base, context and offset go through linear layers, are combined (eq. 21), gated
    (eqs. 22-24), index-added to the base (eq. 25); then the feed-forward of eq. 18."""

    def __init__(self, d):
        super().__init__()
        self.base = nn.Linear(d, d)
        self.ctx = nn.Linear(d, d)
        self.dist = nn.Sequential(nn.Linear(2, d), nn.ReLU(), nn.Linear(d, d))
        self.w_b = nn.Linear(d, d)                 # X_base W_b + b_b
        self.w_c = nn.Linear(2 * d, d, bias=False)  # concat(X_ctx, D) W_c
        self.norm_bc = nn.LayerNorm(d)
        self.gamma = nn.Linear(d, d)
        self.sigma = nn.Linear(d, d)
        self.g = nn.Linear(d, d)
        self.norm_g = nn.LayerNorm(d)
        self.norm_att = nn.LayerNorm(d)
        self.ff = FeedForward(d)

    def pair_features(self, xb, xc, dij):
        x_bc = F.elu(self.norm_bc(self.w_b(xb) + self.w_c(torch.cat([xc, self.dist(dij)], dim=-1))))  # eq. 21
        gamma = self.gamma(x_bc)                                       # eq. 22
        x_gamma = torch.sigmoid(self.sigma(gamma)) * self.g(gamma)     # eq. 23
        return torch.relu(self.norm_g(x_bc + x_gamma))                 # eq. 24

    def forward(self, x_base, p_base, b_base, x_ctx, p_ctx, b_ctx, threshold, exclude_self=False):
        hi, wi = select_pairs(p_base, b_base, p_ctx, b_ctx, threshold, exclude_self)
        dij = p_base.index_select(0, hi) - p_ctx.index_select(0, wi)   # d_ij = d_i - d_j
        x_g = self.pair_features(self.base(x_base).index_select(0, hi), self.ctx(x_ctx).index_select(0, wi), dij)
        att = self.norm_att(x_base + scatter_sum(hi, x_g, x_base))    # eq. 25 (index-add)
        return att, self.ff(att)


class LaneAttention(nn.Module):
    """Eq. 26: A_S = Sigmoid(Q K^T / sqrt(d) + b) V, agents as queries, lane vectors as keys and
    values; the sigmoid weights are the lane decision. b is a learnable scalar (not in the paper)
    initialised to the logit of the positive base rate of the labels (`bias`: HT's priors, from
    the label summary), so the weights start at the ~1:150 prior instead of 0.5 (without it the
    prior has to come from Q K^T alone). The weighted sum is divided by
    1 + the sum of the weights (else it grows with V). decision=False: softmax attention and
    no lane output (Table 6, No X_lane^att)."""

    def __init__(self, d, decision=True, bias=0.0):
        super().__init__()
        self.decision = decision
        self.q, self.k, self.v = nn.Linear(d, d), nn.Linear(d, d), nn.Linear(d, d)
        self.out = nn.Linear(d, d)
        self.norm = nn.LayerNorm(d)
        self.ff = FeedForward(d)
        self.scale = 1.0 / math.sqrt(d)
        if decision:
            self.bias = nn.Parameter(torch.tensor(float(bias)))

    def forward(self, agents_p, lanes_p, lane_mask):  # [B, A, d], [B, V, d], [B, V] or None
        logits = self.q(agents_p) @ self.k(lanes_p).transpose(1, 2) * self.scale   # [B, A, V]
        if self.decision:
            logits = logits + self.bias
        v = self.v(lanes_p)
        if self.decision:
            w = torch.sigmoid(logits)
            if lane_mask is not None:
                w = w * lane_mask.unsqueeze(1)
            # The trajectories read the decision through the weights, but do not train it
            # (detached, as the scorer's endpoints): J_S is ~1,000x J_C^lane and otherwise sets
            # Q and K for the context of the trajectories instead of the lane decision (README).
            wd = w.detach()
            ctx = (wd @ v) / (1.0 + wd.sum(-1, keepdim=True))
        else:
            if lane_mask is not None:
                logits = logits.masked_fill(~lane_mask.unsqueeze(1), -1e9)
            ctx = torch.softmax(logits, dim=-1) @ v
            w = torch.zeros_like(logits)
        fused = self.ff(self.norm(agents_p + self.out(ctx)))
        return w, logits, fused


class LinearRes(nn.Module):
    def __init__(self, d):
        super().__init__()
        self.l1, self.n1 = nn.Linear(d, d), nn.LayerNorm(d)
        self.l2, self.n2 = nn.Linear(d, d), nn.LayerNorm(d)

    def forward(self, x):
        y = torch.relu(self.n1(self.l1(x)))
        return torch.relu(self.n2(self.l2(y)) + x)


class ModeScorer(nn.Module):
    """Mode probabilities: feature-selection attention without the selector, base = X_fuse^out,
    context = each predicted endpoint (detached), offset = endpoint - agent position."""

    def __init__(self, d):
        super().__init__()
        self.fs = FeatureSelectionAttention(d)
        self.end = nn.Sequential(nn.Linear(2, d), nn.ReLU(), nn.Linear(d, d))
        self.norm = nn.LayerNorm(d)
        self.cls = nn.Sequential(LinearRes(d), nn.Linear(d, 1))

    def forward(self, fused, positions, endpoints):  # [A, d], [A, 2], [A, K, 2]
        k = endpoints.shape[1]
        xb = self.fs.base(fused).unsqueeze(1).expand(-1, k, -1)
        xc = self.end(endpoints)
        x_g = self.fs.pair_features(xb, xc, endpoints - positions.unsqueeze(1))
        x = self.norm(fused.unsqueeze(1) + x_g)
        return self.cls(x).squeeze(-1)  # logits [A, K]


def to_padded(x, batch, local, num, n_max):
    if batch is None:
        return x.unsqueeze(0)
    out = x.new_zeros(num, n_max, x.shape[-1])
    return out.index_put((batch, local), x)


class HT(nn.Module):
    """The model of `cfg`; `priors`, the label counts of the data it is trained on (a label
    output's summary: htkit.shards.read_label_counts), set the initial biases of the decision
    heads to their base rates. They only initialise: a checkpoint's weights replace them."""

    def __init__(self, cfg: HTConfig, priors: LabelCounts | None = None):
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.agent_enc = AgentEncoder(cfg)
        self.lane_feat = nn.Sequential(nn.Linear(LANE_FEATURE_WIDTH, d), nn.ReLU(), nn.Linear(d, d))
        self.lane_pos = nn.Sequential(nn.Linear(2, d), nn.ReLU(), nn.Linear(d, d))
        self.lane_norm = nn.LayerNorm(d)
        self.static_gcn = nn.ModuleList([LaneGCNBlock(d) for _ in range(cfg.ng)])
        self.lane_from_agent = FeatureSelectionAttention(d)
        self.dynamic_gcn = nn.ModuleList([LaneGCNBlock(d) for _ in range(cfg.ng)])
        n_fs = 0 if cfg.feature_selection == "none" else cfg.na
        self.fs_lane = nn.ModuleList([FeatureSelectionAttention(d) for _ in range(n_fs)])
        self.fs_agent = nn.ModuleList([FeatureSelectionAttention(d) for _ in range(n_fs)])
        self.lane_att = LaneAttention(d, decision=cfg.lane_decision, bias=lane_bias(priors))
        self.traj = nn.ModuleList([nn.Sequential(LinearRes(d), nn.Linear(d, cfg.t_fut * 2)) for _ in range(cfg.k)])
        self.scorer = ModeScorer(d)
        self.maneuver = nn.Linear(d * max(1, 2 * n_fs), len(MANEUVERS))
        with torch.no_grad():   # start at the class prior (log frequencies), not uniform
            self.maneuver.bias.copy_(maneuver_bias(priors))

    def threshold(self, value):
        return None if self.cfg.feature_selection == "full" else value

    def forward(self, agent_features, agent_positions, lane_features, lane_positions, edges, layout=None):
        """layout: None for one scene, else a dict with agent_batch, lane_batch, agent_local,
        lane_local, num_scenes, a_max, v_max (data.collate)."""
        cfg = self.cfg
        ab = lb = None
        if layout is not None:
            ab, lb = layout["agent_batch"], layout["lane_batch"]
        agents = self.agent_enc(agent_features, agent_positions)
        lanes = torch.relu(self.lane_norm(self.lane_feat(lane_features) + self.lane_pos(lane_positions)))
        for blk in self.static_gcn:
            lanes = blk(lanes, edges)
        _, lanes = self.lane_from_agent(lanes, lane_positions, lb, agents, agent_positions, ab,
                                        self.threshold(cfg.th_lane_from_agent))
        for blk in self.dynamic_gcn:
            lanes = blk(lanes, edges)
        atts = []
        for fl, fa in zip(self.fs_lane, self.fs_agent, strict=True):
            att_l, agents = fl(agents, agent_positions, ab, lanes, lane_positions, lb,
                               self.threshold(cfg.th_agent_to_lane))
            att_a, agents = fa(agents, agent_positions, ab, agents, agent_positions, ab,
                               self.threshold(cfg.th_agent_to_agent), exclude_self=True)
            atts += [att_l, att_a]
        if layout is None:
            ap, lp, lmask = agents.unsqueeze(0), lanes.unsqueeze(0), None
        else:
            assert ab is not None and lb is not None
            ap = to_padded(agents, ab, layout["agent_local"], layout["num_scenes"], layout["a_max"])
            lp = to_padded(lanes, lb, layout["lane_local"], layout["num_scenes"], layout["v_max"])
            lmask = torch.zeros(layout["num_scenes"], layout["v_max"], dtype=torch.bool, device=lanes.device)
            lmask = lmask.index_put((lb, layout["lane_local"]), torch.ones_like(lb, dtype=torch.bool))
        lane_w, lane_logits, fused_p = self.lane_att(ap, lp, lmask)
        if layout is None:
            fused = fused_p[0]
        else:
            fused = fused_p[ab, layout["agent_local"]]
        traj = torch.stack([h(fused).reshape(-1, cfg.t_fut, 2) for h in self.traj], dim=1)
        # The paper's outputs are per-step displacements (Δx, Δy) (§3.1): positions are their
        # running sum from the agent's t = 0 position (the contract wants positions).
        traj = torch.cumsum(traj, dim=2) + agent_positions[:, None, None, :]
        mode_logits = self.scorer(fused, agent_positions, traj[:, :, -1].detach())
        man_in = torch.cat(atts, dim=-1) if atts else fused
        man_logits = self.maneuver(man_in)
        if not cfg.maneuver_decision:
            man_logits = torch.zeros_like(man_logits)  # uniform 1/6: no maneuver branch (Table 6)
        return {
            "trajectories": traj,                    # [A, K, t_fut, 2] absolute, scene frame
            "mode_logits": mode_logits,              # [A, K]
            "probabilities": torch.softmax(mode_logits, dim=-1),
            "maneuver_logits": man_logits,           # [A, 6]
            "lane_logits": lane_logits,              # [B, A_max, V_max]
            "lane_probabilities": lane_w,            # [B, A_max, V_max]
        }


def forward_batch(model: HT, batch: dict) -> dict:
    edges = {r: batch[r] for r in RELATIONS}
    layout = {k: batch[k]
              for k in ["agent_batch", "lane_batch", "agent_local", "lane_local", "num_scenes", "a_max", "v_max"]}
    return model(batch["agent_features"], batch["agent_positions"], batch["lane_features"], batch["lane_positions"],
                 edges, layout)


def batch_to(batch: dict, device) -> dict:
    return {k: (v.to(device, non_blocking=True) if torch.is_tensor(v) else v) for k, v in batch.items()}


def config_dict(cfg: HTConfig) -> dict:
    return asdict(cfg)
