"""Each loss term of eqs. 26-31 (htkit.ht.losses) on a hand-computed case."""

import ht_common  # noqa: F401, I001  (first: skips the module without torch; repo on sys.path)

import math

import torch

from htkit.ht.losses import best_mode, lane_bce, maneuver_ce, max_margin, pseudo_label_ce, smooth_l1_best


def test_best_mode_is_the_least_error_at_the_last_valid_frame():
    traj = torch.zeros(1, 2, 30, 2)
    traj[0, 0, :, 0] = torch.arange(1, 31.0)     # mode 0 ends at x = 30
    traj[0, 1, :, 0] = 2 * torch.arange(1, 31.0)  # mode 1 ends at x = 60
    fut = torch.zeros(1, 30, 2)
    fut[0, :, 0] = 2 * torch.arange(1, 31.0)
    valid = torch.ones(1, 30, dtype=torch.bool)
    assert best_mode(traj, fut, valid)[0].tolist() == [1]
    valid[0, 1:] = False                           # last valid frame 0: x 1 vs 2, gt 2
    assert best_mode(traj, fut, valid)[0].tolist() == [1]
    fut[0, 0, 0] = 1.0
    assert best_mode(traj, fut, valid)[0].tolist() == [0]


def test_max_margin_eq_26():
    p = torch.tensor([[0.5, 0.3, 0.2], [0.5, 0.3, 0.2]])
    # agent 0, k* = 0: max(0, .3-.5+.2) + max(0, .2-.5+.2) = 0
    # agent 1, k* = 2: max(0, .5-.2+.2) + max(0, .3-.2+.2) = 0.8;  / ((Ns+1)(K-1)) = 0.8 / 4
    got = max_margin(p, torch.tensor([0, 2]), eps=0.2)
    assert math.isclose(got.item(), 0.8 / 4, rel_tol=1e-6)


def test_pseudo_label_cross_entropy_eq_27():
    logits = torch.log(torch.tensor([[0.7, 0.2, 0.1], [0.25, 0.25, 0.5]]))
    got = pseudo_label_ce(logits, torch.tensor([0, 2]))
    assert math.isclose(got.item(), -(math.log(0.7) + math.log(0.5)) / 2, rel_tol=1e-6)


def test_smooth_l1_of_the_best_mode_eq_28():
    traj = torch.zeros(2, 2, 30, 2)
    fut = torch.zeros(2, 30, 2)
    traj[0, 1, 0] = torch.tensor([0.3, 0.4])      # error 0.5 -> 0.125
    traj[0, 1, 1] = torch.tensor([3.0, 0.0])      # error 3   -> 2.5
    traj[0, 1, 2] = torch.tensor([9.0, 9.0])      # masked frame
    traj[0, 0] = 100.0                            # mode 0 is not k*
    traj[1, 0, 5] = torch.tensor([0.0, 2.0])      # agent 1, k* = 0: error 2 -> 1.5
    valid = torch.ones(2, 30)
    valid[0, 2] = 0
    got = smooth_l1_best(traj, fut, valid, torch.tensor([1, 0]))
    assert math.isclose(got.item(), (0.125 + 2.5 + 1.5) / 2, rel_tol=1e-6)


def test_lane_bce_eq_29():
    logits = torch.logit(torch.tensor([[[0.9, 0.2, 0.5]]]))
    target = torch.tensor([[[1.0, 0.0, 1.0]]])
    mask = torch.tensor([[[1.0, 1.0, 0.0]]])      # the third pair is padding
    got = lane_bce(logits, target, mask)
    assert math.isclose(got.item(), -(math.log(0.9) + math.log(0.8)) / 2, rel_tol=1e-5)


def test_maneuver_cross_entropy_eq_30_leaves_unlabelled_agents_out():
    probs = torch.tensor([[0.5, 0.1, 0.1, 0.1, 0.1, 0.1], [0.1, 0.1, 0.1, 0.1, 0.4, 0.2], [1, 1, 1, 1, 1, 1.0] ])
    got = maneuver_ce(torch.log(probs), torch.tensor([0, 4, -1]))
    assert math.isclose(got.item(), -(math.log(0.5) + math.log(0.4)) / 2, rel_tol=1e-5)
