"""The loss of paper §3.3, eqs. 26-31: J = J_M + J_C^traj + J_S + J_C^lane + J_C^agent.

k* is each agent's best mode: the least distance to the ground truth at the agent's last valid
future frame (the paper's "k* = argmax P_traj^pred" is the pseudo label's positive: the mode
the probabilities should point to; README). Agents without a valid future frame take no
trajectory loss; agents without a label row (or with no labels) take no decision loss, and the
lane loss (eq. 29) uses the judged agents (label not U), over the lane vectors of their scene.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from ..schema import MANEUVERS
from ..torch import lane_target

U_CODE = MANEUVERS.index("U")   # too short or too broken to judge: no decision loss


def best_mode(traj, future, valid):
    """k* per agent: least endpoint error at the last valid frame; and the agents that have one."""
    has = valid.any(dim=1)
    t = torch.arange(valid.shape[1], device=valid.device)
    last = torch.where(valid, t, torch.full_like(t, -1)).amax(dim=1).clamp(min=0)   # [A]
    idx = last.view(-1, 1, 1, 1).expand(-1, traj.shape[1], 1, 2)
    end_pred = traj.gather(2, idx).squeeze(2)                                       # [A, K, 2]
    end_gt = future.gather(1, last.view(-1, 1, 1).expand(-1, 1, 2))                 # [A, 1, 2]
    return (end_pred - end_gt).norm(dim=-1).argmin(dim=1), has


def max_margin(probs, kstar, eps=0.2):
    """Eq. 26: mean over agents and k != k* of max(0, p_k - p_k* + eps)."""
    k = probs.shape[1]
    pk = probs.gather(1, kstar[:, None])
    margin = torch.relu(probs - pk + eps)
    others = torch.ones_like(probs).scatter(1, kstar[:, None], 0.0)
    return (margin * others).sum(1).mean() / (k - 1)


def pseudo_label_ce(mode_logits, kstar):
    """Eq. 27: cross-entropy of the softmax mode probabilities with the one-hot label at k*."""
    return F.cross_entropy(mode_logits, kstar)


def smooth_l1_best(traj, future, valid, kstar):
    """Eq. 28: per agent the sum over valid frames of the Huber function of the Euclidean error
    of mode k* (0.5 e^2 below 1 m, e - 0.5 above), averaged over agents."""
    best = traj[torch.arange(traj.shape[0], device=traj.device), kstar]             # [A, t_fut, 2]
    e = (best - future).norm(dim=-1)
    h = torch.where(e < 1.0, 0.5 * e * e, e - 0.5)
    return (h * valid).sum(1).mean()


def lane_bce(lane_logits, lane_target, pair_mask):
    """Eq. 29: binary cross-entropy of the sigmoid lane weights, mean over the (agent, vector)
    pairs of pair_mask."""
    loss = F.binary_cross_entropy_with_logits(lane_logits, lane_target, reduction="none")
    return (loss * pair_mask).sum() / pair_mask.sum().clamp(min=1)


def maneuver_ce(man_logits, maneuver):
    """Eq. 30: cross-entropy over the 6 classes S N D F I U; agents without a label (-1) left out."""
    keep = maneuver >= 0
    if not keep.any():
        return man_logits.sum() * 0.0
    return F.cross_entropy(man_logits[keep], maneuver[keep])


def ht_loss(out: dict, batch: dict, cfg, eps: float = 0.2) -> dict[str, torch.Tensor]:
    traj, future, valid = out["trajectories"], batch["future"], batch["future_valid"]
    kstar, has = best_mode(traj.detach(), future, valid)
    zero = traj.sum() * 0.0
    terms = {}
    if has.any():
        terms["max_margin"] = max_margin(out["probabilities"][has], kstar[has], eps)
        terms["mode_ce"] = pseudo_label_ce(out["mode_logits"][has], kstar[has])
        terms["smooth_l1"] = smooth_l1_best(traj[has], future[has], valid[has].float(), kstar[has])
    else:
        terms["max_margin"] = terms["mode_ce"] = terms["smooth_l1"] = zero
    if "maneuver" in batch and cfg.lane_decision:
        man = batch["maneuver"]
        judged = (man >= 0) & (man != U_CODE)
        b, a_max, v_max = out["lane_logits"].shape
        agent_judged = torch.zeros(b, a_max, dtype=torch.bool, device=traj.device)
        agent_judged[batch["agent_batch"], batch["agent_local"]] = judged
        lane_valid = torch.zeros(b, v_max, dtype=torch.bool, device=traj.device)
        lane_valid[batch["lane_batch"], batch["lane_local"]] = True
        pair_mask = (agent_judged.unsqueeze(2) & lane_valid.unsqueeze(1)).float()
        terms["lane_bce"] = lane_bce(out["lane_logits"], lane_target(batch), pair_mask)
    if "maneuver" in batch and cfg.maneuver_decision:
        terms["maneuver_ce"] = maneuver_ce(out["maneuver_logits"], batch["maneuver"])
    terms["total"] = sum(terms.values())
    return terms
