"""Trains the HT model on htkit scene shards (+ label shards).

    python -m htkit.ht.train --scenes <dir> [--labels <dir>] --out runs/x [--epochs N]
        [--device cuda] [--config tiny|paper] [--ablation ht|vanilla_attention|...]
        [--val-scenes <dir>] [--resume] [--max-minutes M] [--threads N] [--lane-lr LR]

Adam, lr 1e-3, batch 32 (paper §4.1). Writes <out>/last.pt after every epoch (and when the
time budget ends an epoch early), <out>/best.pt at the best validation K=6 minFDE of the AGENT
(--val-scenes) or else the best mean training loss, <out>/log.jsonl. --resume continues from
<out>/last.pt (model, optimizer, epoch, RNG states). Labels default to <scenes>/labels when it
exists (as htkit eval); --no-labels trains the trajectory terms only. --lane-lr gives the lane
decision's Q, K and bias (eq. 26) their own Adam rate (the CPU fixture's choice, README).

The model's history / future steps (HTConfig.t_hist, t_fut) are the time base of --scenes (its
manifest.json); --val-scenes and a resumed checkpoint must have the same. Every checkpoint holds
them in its `config` (and the scenes' dataset and time base in `data`), so export and
load_model rebuild the same model.

The decision heads start at the base rates of the labels trained on: the class counts and lane
pairs of the label output's summary.json (`htkit label`, or `htkit merge` after a partitioned
run; htkit.shards.read_label_counts), recorded in the checkpoint's `data.label_counts`. A label
output without its summary is refused; with --no-labels the heads start neutral.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..layout import DEFAULT_LABELS
from ..shards import LabelCounts, ManifestError, read_label_counts
from ..torch import ShardDataset, collate
from . import MANEUVERS
from .losses import ht_loss
from .model import ABLATIONS, CONFIGS, HT, HTConfig, batch_to, config_dict, forward_batch, make_config


def seed_all(seed: int):
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def loader(ds, batch_size, workers, device):
    return torch.utils.data.DataLoader(
        ds, batch_size=batch_size, num_workers=workers, collate_fn=collate,
        pin_memory=device.type == "cuda", persistent_workers=False,
        prefetch_factor=4 if workers > 0 else None)


@torch.no_grad()
def evaluate(model, dl, device) -> dict:
    """K=6 minADE / minFDE (Argoverse rule: best mode by FDE) and K=1 of the AGENT of every
    scene with a full future."""
    model.eval()
    ade6, fde6, ade1, fde1 = [], [], [], []
    for batch in dl:
        batch = batch_to(batch, device)
        out = forward_batch(model, batch)
        target = batch["agent_local"] == 0
        full = batch["future_valid"].all(dim=1) & target
        if not full.any():
            continue
        traj, gt = out["trajectories"][full], batch["future"][full]
        err = (traj - gt[:, None]).norm(dim=-1)            # [N, K, t_fut]
        best = err[:, :, -1].argmin(dim=1)
        rows = torch.arange(len(best), device=device)
        ade6.append(err[rows, best].mean(dim=1))
        fde6.append(err[rows, best, -1])
        top = out["probabilities"][full].argmax(dim=1)
        ade1.append(err[rows, top].mean(dim=1))
        fde1.append(err[rows, top, -1])
    model.train()
    if not ade6:
        return {}

    def cat(xs):
        return float(torch.cat(xs).mean())

    return {"min_ade_k6": cat(ade6), "min_fde_k6": cat(fde6), "ade_k1": cat(ade1), "fde_k1": cat(fde1),
            "agents": int(sum(len(x) for x in ade6))}


def make_optimizer(model: HT, lr: float, lane_lr: float | None = None) -> torch.optim.Adam:
    """Adam; with lane_lr, the lane decision's Q, K and bias (eq. 26) in a group of their own."""
    if not lane_lr:
        return torch.optim.Adam(model.parameters(), lr=lr)
    lane = [p for n, p in model.named_parameters() if n.startswith(("lane_att.q.", "lane_att.k.", "lane_att.bias"))]
    ids = {id(p) for p in lane}
    rest = [p for p in model.parameters() if id(p) not in ids]
    return torch.optim.Adam([{"params": rest, "lr": lr}, {"params": lane, "lr": lane_lr}])


def save(path: Path, **state):
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def config_of(state: dict, where) -> HTConfig:
    """The HTConfig saved in a checkpoint; it must name its time base (t_hist, t_fut)."""
    missing = [k for k in ("t_hist", "t_fut") if k not in state["config"]]
    if missing:
        raise ManifestError(f"{where}: its config has no {' / '.join(missing)} (the time base it was trained on)")
    return HTConfig(**state["config"])


def check_time_base(cfg: HTConfig, ds: ShardDataset, what: str):
    """The scenes of ds must have the model's history / future steps."""
    tb = ds.time_base
    if (cfg.t_hist, cfg.t_fut) != (tb.history_steps, tb.future_steps):
        raise ManifestError(f"{what}: the model has t_hist {cfg.t_hist}, t_fut {cfg.t_fut}; {ds.manifest.path} "
                            f"has {tb} ({ds.dataset})")


def load_model(checkpoint: str | Path, map_location="cpu") -> tuple[HT, dict]:
    state = torch.load(checkpoint, map_location=map_location, weights_only=False)
    model = HT(config_of(state, checkpoint))
    model.load_state_dict(state["model"])
    model.eval()
    return model, state


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenes", required=True, help="output directory of `htkit preprocess`")
    p.add_argument("--labels", help="output directory of `htkit label` (default: <scenes>/labels if it exists)")
    p.add_argument("--no-labels", action="store_true", help="train the trajectory terms only")
    p.add_argument("--val-scenes", help="scenes to choose best.pt on (K=6 minFDE of the AGENT)")
    p.add_argument("--out", required=True)
    p.add_argument("--config", default="tiny", choices=sorted(CONFIGS))
    p.add_argument("--ablation", default="ht", choices=list(ABLATIONS))
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--lane-lr", type=float, help="learning rate of the lane decision's Q, K, bias (default: --lr)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--limit", type=int, help="use the first N scenes only")
    p.add_argument("--max-minutes", type=float, help="stop (and checkpoint) after this much training time")
    p.add_argument("--resume", action="store_true", help="continue from <out>/last.pt")
    p.add_argument("--threads", type=int, help="torch.set_num_threads (default: torch's)")
    p.add_argument("--log-every", type=int, default=1, help="steps between progress lines")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    device = torch.device(args.device)
    if args.threads:
        torch.set_num_threads(args.threads)
    if device.type == "cuda" and not torch.cuda.is_available():
        sys.exit("--device cuda: no CUDA device visible to torch")
    labels = None
    if not args.no_labels:
        default = Path(args.scenes) / DEFAULT_LABELS
        labels = args.labels or (str(default) if default.is_dir() else None)
    seed_all(args.seed)
    ds = ShardDataset(args.scenes, labels=labels, shuffle=True, seed=args.seed, limit=args.limit)
    tb = ds.time_base
    val_dl = None
    if args.val_scenes:
        val_ds = ShardDataset(args.val_scenes)
        if val_ds.time_base != tb or val_ds.dataset != ds.dataset:
            raise ManifestError(f"--val-scenes {args.val_scenes}: {val_ds.dataset}, {val_ds.time_base}; --scenes "
                                f"{args.scenes}: {ds.dataset}, {tb}: validate on scenes of the same time base")
        val_dl = loader(val_ds, args.batch_size, 0, device)

    start_epoch, step, best, history = 0, 0, math.inf, []
    counts: LabelCounts | None = None
    if args.resume:
        state = torch.load(out / "last.pt", map_location=device, weights_only=False)
        cfg = config_of(state, out / "last.pt")
        counts = state.get("data", {}).get("label_counts")
        check_time_base(cfg, ds, f"--resume {out / 'last.pt'}")
        model = HT(cfg).to(device)
        model.load_state_dict(state["model"])
        opt = make_optimizer(model, args.lr, args.lane_lr)
        opt.load_state_dict(state["optimizer"])
        start_epoch, step, best = state["epoch"], state["step"], state["best"]
        torch.set_rng_state(state["rng"]["torch"])
        np.random.set_state(state["rng"]["numpy"])
        random.setstate(state["rng"]["python"])
        print(f"resumed {out / 'last.pt'}: epoch {start_epoch}, step {step}", flush=True)
    else:
        cfg = make_config(args.config, args.ablation, t_hist=tb.history_steps, t_fut=tb.future_steps)
        # the decision heads start at the labels' base rates (their summary; refused without it)
        counts = read_label_counts(ds.labels) if ds.labels is not None else None
        model = HT(cfg, priors=counts).to(device)
        opt = make_optimizer(model, args.lr, args.lane_lr)
    n_params = sum(p.numel() for p in model.parameters())
    print(f"HT {args.config}/{args.ablation}: {n_params:,} parameters; {len(ds)} scenes from {args.scenes}"
          f" ({ds.dataset}, {tb})"
          f" ({'labels ' + labels if labels else 'no labels'}); device {device}", flush=True)
    if isinstance(counts, LabelCounts):
        shares = " ".join(f"{m} {p:.3f}" for m, p in zip(MANEUVERS, counts.maneuver_shares(), strict=True))
        print(f"decision heads start at the label base rates of {counts.path}: {shares}; lane pairs 1:"
              f"{1 / counts.lane_positive_rate() - 1:.0f} positive:negative", flush=True)

    def state_dict(epoch):
        return dict(model=model.state_dict(), optimizer=opt.state_dict(), config=config_dict(cfg),
                    data={"dataset": ds.dataset, "time_base": tb.to_json(),
                          "label_counts": counts.to_json() if isinstance(counts, LabelCounts) else counts},
                    epoch=epoch, step=step, best=best, args=vars(args),
                    rng={"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()})

    t0 = time.time()
    first_loss = last_loss = None
    stopped = False
    epoch = start_epoch
    model.train()
    for epoch in range(start_epoch, args.epochs):
        ds.set_epoch(epoch)
        sums: dict[str, float] = {}
        n_batches, n_scenes, te = 0, 0, time.time()
        for batch in loader(ds, args.batch_size, args.workers, device):
            batch = batch_to(batch, device)
            outp = forward_batch(model, batch)
            terms = ht_loss(outp, batch, cfg)
            opt.zero_grad(set_to_none=True)
            terms["total"].backward()
            opt.step()
            step += 1
            n_batches += 1
            n_scenes += batch["num_scenes"]
            for k, v in terms.items():
                sums[k] = sums.get(k, 0.0) + float(v.detach())
            if step % args.log_every == 0:
                parts = " ".join(f"{k} {float(v.detach()):.3f}" for k, v in terms.items())
                print(f"epoch {epoch + 1}/{args.epochs} step {step} [{n_scenes}/{len(ds)}] {parts}"
                      f" ({n_scenes / (time.time() - te):.1f} scenes/s)", flush=True)
            if args.max_minutes and time.time() - t0 > 60 * args.max_minutes:
                stopped = True
                break
        mean = {k: v / max(1, n_batches) for k, v in sums.items()}
        first_loss = mean.get("total") if first_loss is None else first_loss
        last_loss = mean.get("total")
        record: dict[str, Any] = {"epoch": epoch + 1, "step": step, "train": mean, "seconds": time.time() - t0}
        score = mean.get("total", math.inf)
        if val_dl is not None:
            record["val"] = evaluate(model, val_dl, device)
            score = record["val"].get("min_fde_k6", score)
        history.append(record)
        with open(out / "log.jsonl", "a") as f:
            f.write(json.dumps(record) + "\n")
        print(f"epoch {epoch + 1} done: " + json.dumps({k: (round(v, 4) if isinstance(v, float) else v)
                                                         for k, v in {**mean, **record.get('val', {})}.items()}),
              flush=True)
        if score < best:
            best = score
            save(out / "best.pt", **state_dict(epoch + 1))
        save(out / "last.pt", **state_dict(epoch + 1))
        if stopped:
            break
    minutes = (time.time() - t0) / 60
    what = "best val minFDE6" if val_dl is not None else "best train loss"
    print(f"trained HT {cfg.d_model}d ({args.config}/{args.ablation}) to epoch {epoch + 1}/{args.epochs}, step {step},"
          f" {minutes:.1f} min{' (time budget)' if stopped else ''}:"
          f" loss {first_loss if first_loss is None else round(first_loss, 3)}"
          f" -> {last_loss if last_loss is None else round(last_loss, 3)}, {what} {best:.3f} -> {out / 'best.pt'}",
          flush=True)


if __name__ == "__main__":
    main()
