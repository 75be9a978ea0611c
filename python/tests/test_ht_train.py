"""HT training on the shared scenes: the loss decreases over a few steps; the train CLI
checkpoints and resumes; its decision heads start at the label output's summary."""

from ht_common import AV1_STEPS  # noqa: I001  (first: skips the module without torch; repo on sys.path)

import json
import math
import shutil

import pytest
import torch

from htkit.schema import MANEUVERS
from htkit.shards import ManifestError, read_label_counts
from htkit.torch import ShardDataset, collate
from htkit.ht.losses import ht_loss
from htkit.ht.model import HT, forward_batch, make_config
from htkit.ht.train import main as train_main, make_optimizer


def test_loss_decreases_over_a_few_steps_on_shared_scenes(ht_shards):
    d = ht_shards("forecasting_sample")
    ds = ShardDataset(d, labels=d / "labels")
    batch = collate(list(ds))
    torch.manual_seed(0)
    cfg = make_config("tiny", d_model=16, heads=2, t_hist=ds.time_base.history_steps, t_fut=ds.time_base.future_steps)
    model = HT(cfg, priors=read_label_counts(d / "labels"))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(8):
        terms = ht_loss(forward_batch(model, batch), batch, cfg)
        assert set(terms) == {"max_margin", "mode_ce", "smooth_l1", "lane_bce", "maneuver_ce", "total"}
        opt.zero_grad()
        terms["total"].backward()
        opt.step()
        losses.append(terms["total"].item())
    assert losses[-1] < 0.8 * losses[0], losses


def test_train_cli_checkpoints_and_resumes(tmp_path, capsys, ht_shards):
    d = ht_shards("forecasting_sample")
    args = ["--scenes", str(d), "--out", str(tmp_path), "--workers", "0", "--batch-size", "5", "--lane-lr", "1e-2"]
    train_main(args + ["--epochs", "1"])
    first = torch.load(tmp_path / "last.pt", weights_only=False)
    assert first["epoch"] == 1 and first["step"] == 1
    assert (first["config"]["t_hist"], first["config"]["t_fut"]) == (20, 30)        # the shards' time base
    assert first["data"]["dataset"] == "argoverse1" and first["data"]["time_base"]["history_steps"] == 20
    train_main(args + ["--epochs", "2", "--resume"])
    out = capsys.readouterr().out
    assert "resumed" in out and out.strip().splitlines()[-1].startswith("trained HT")
    last = torch.load(tmp_path / "last.pt", weights_only=False)
    assert last["epoch"] == 2 and last["step"] == 2
    assert (tmp_path / "best.pt").exists() and len((tmp_path / "log.jsonl").read_text().splitlines()) == 2
    assert [g["lr"] for g in last["optimizer"]["param_groups"]] == [1e-3, 1e-2]


def test_training_starts_the_decision_heads_at_the_label_summary(tmp_path, capsys, ht_shards):
    d = tmp_path / "scenes"
    shutil.copytree(ht_shards("forecasting_sample"), d)
    summary = json.loads((d / "labels" / "summary.json").read_text())["all"]
    # lr 0: the checkpoint holds the initial weights
    args = ["--scenes", str(d), "--workers", "0", "--batch-size", "5", "--epochs", "1", "--lr", "0"]
    train_main(args + ["--out", str(tmp_path / "run")])
    state = torch.load(tmp_path / "run" / "last.pt", weights_only=False)
    classes = [summary["classes"][m] for m in MANEUVERS]
    shares = torch.tensor([(n + 1) / (sum(classes) + len(classes)) for n in classes])
    torch.testing.assert_close(torch.softmax(state["model"]["maneuver.bias"], 0), shares)
    pos, neg = summary["lane_pairs_positive"], summary["lane_pairs_negative"]
    rate = (pos + 1) / (pos + neg + 2)
    assert float(state["model"]["lane_att.bias"]) == pytest.approx(math.log(rate / (1 - rate)), abs=1e-5)
    recorded = state["data"]["label_counts"]
    assert recorded["maneuvers"] == summary["classes"] and recorded["lane_pairs_positive"] == pos
    assert "decision heads start at the label base rates" in capsys.readouterr().out
    # without the summary (a label run not finished, or its partitions not merged) training is refused
    (d / "labels" / "summary.json").rename(d / "labels" / "summary.part-0-of-2.json")
    with pytest.raises(ManifestError, match=r"labels: no summary\.json, which holds the label counts .* are not "
                                            r"merged: run `htkit merge"):
        train_main(args + ["--out", str(tmp_path / "run2")])
    (d / "labels" / "summary.part-0-of-2.json").unlink()
    with pytest.raises(ManifestError, match=r"no summary\.json.*not a finished label output"):
        train_main(args + ["--out", str(tmp_path / "run3")])
    train_main(args + ["--out", str(tmp_path / "run4"), "--no-labels"])     # no labels: neutral heads
    state = torch.load(tmp_path / "run4" / "last.pt", weights_only=False)
    assert float(state["model"]["lane_att.bias"]) == 0.0 and state["data"]["label_counts"] is None


def test_lane_lr_puts_the_lane_decision_in_its_own_group():
    model = HT(make_config("tiny", d_model=16, heads=2, **AV1_STEPS))
    assert len(make_optimizer(model, 1e-3).param_groups) == 1
    rest, lane = make_optimizer(model, 1e-3, 1e-2).param_groups
    assert lane["lr"] == 1e-2 and rest["lr"] == 1e-3
    att = model.lane_att
    assert {id(p) for p in lane["params"]} == {id(p) for p in [*att.q.parameters(), *att.k.parameters(), att.bias]}
    assert len(rest["params"]) + len(lane["params"]) == len(list(model.parameters()))


def test_the_clis_run_as_modules_of_the_installed_package(tmp_path):
    import subprocess
    import sys

    for module in ("htkit.ht.train", "htkit.ht.export", "htkit.ht.bench_data"):
        p = subprocess.run([sys.executable, "-m", module, "--help"], cwd=tmp_path, capture_output=True, text=True)
        assert p.returncode == 0 and "--scenes" in p.stdout, (module, p.stderr)
