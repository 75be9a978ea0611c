"""The Dataset's throughput, an old one against the installed htkit.torch, in one run.

    git archive <old commit> scripts/ht schemas scripts/htkit_bin.py | tar -x -C <old root>
    .venv/bin/python scripts/bench_dataset.py <old root> <scenes> <labels> [ROUNDS]

The old Dataset is `scripts.ht.data` under the old root, a directory given on the command line
(scripts/ht of dc454f3 and before, extracted as above; there is no default). Each measurement
(decode alone in 1 process; DataLoader + collate, batch 32, 0/1/2 workers) is taken old, new,
new, old, ... alternately, REPEAT epochs each after a warm-up, so that a slow spell of the shared
machine hits both; decode also as scenes per CPU second of the process. Prints a Markdown table
of medians and ranges (python/README.md, "Measured")."""
import argparse
import importlib
import statistics
import sys
import time
from pathlib import Path

REPEAT = 5


def parse_args(argv=None):
    p = argparse.ArgumentParser(
        description="The Dataset's throughput, the old scripts.ht.data against the installed htkit.torch.",
        epilog="The old root: git archive <old commit> scripts/ht schemas scripts/htkit_bin.py | tar -x -C <old root>")
    p.add_argument("old_root", type=Path, help="the tree holding the old Dataset (<old root>/scripts/ht/data.py)")
    p.add_argument("scenes", help="a scene output (htkit preprocess)")
    p.add_argument("labels", help="its label output (htkit label)")
    p.add_argument("rounds", nargs="?", type=int, default=6, help="rounds of measurements (default 6)")
    args = p.parse_args(argv)
    if not (args.old_root / "scripts" / "ht" / "data.py").is_file():
        p.error(f"{args.old_root}: no scripts/ht/data.py (the old Dataset): extract it there with "
                f"`git archive <old commit> scripts/ht schemas scripts/htkit_bin.py | tar -x -C {args.old_root}`")
    return args


ARGS = parse_args()   # before torch is imported: a usage error is quick
sys.path.insert(0, str(ARGS.old_root))
old = importlib.import_module("scripts.ht.data")   # the old tree's scripts package, first on sys.path
import torch  # noqa: E402

import htkit.torch as new  # noqa: E402

SCENES, LABELS, ROUNDS = ARGS.scenes, ARGS.labels, ARGS.rounds
print("old:", old.__file__, "\nnew:", new.__file__, flush=True)


def decode(mod):
    ds = mod.ShardDataset(SCENES, labels=LABELS, shuffle=True)
    sum(1 for _ in ds)      # warm-up (the new one checks the shard's CRC here, once per process)
    t, c = time.perf_counter(), time.process_time()
    n = sum(1 for _ in range(REPEAT) for _ in ds)
    return n / (time.perf_counter() - t), n / (time.process_time() - c)


def loader(mod, w):
    ds = mod.ShardDataset(SCENES, labels=LABELS, shuffle=True)
    dl = torch.utils.data.DataLoader(ds, batch_size=32, num_workers=w, collate_fn=mod.collate, persistent_workers=w > 0)
    for _ in dl:
        pass
    t = time.perf_counter()
    n = 0
    for e in range(REPEAT):
        ds.set_epoch(e)
        for b in dl:
            n += b["num_scenes"]
    return n / (time.perf_counter() - t)


rows = {}
for r in range(ROUNDS):
    order = (("old", old), ("new", new)) if r % 2 == 0 else (("new", new), ("old", old))
    for name, mod in order:
        wall, cpu = decode(mod)
        rows.setdefault("decode alone, 1 process (wall)", {}).setdefault(name, []).append(wall)
        rows.setdefault("decode alone, 1 process (per CPU second)", {}).setdefault(name, []).append(cpu)
    for w in (0, 1, 2):
        for name, mod in order:
            key = f"DataLoader + collate, batch 32, {w} workers"
            rows.setdefault(key, {}).setdefault(name, []).append(loader(mod, w))
    print(f"round {r + 1}: " + "; ".join(f"{k}: old {v['old'][-1]:.0f}, new {v['new'][-1]:.0f}"
                                          for k, v in rows.items()), flush=True)
print(f"\n| scenes/s, median [range] of {ROUNDS} rounds | old (scripts.ht.data) | new (htkit.torch, installed) "
      f"| new/old |")
print("| --- | --- | --- | --- |")
for k, v in rows.items():
    o, n = v["old"], v["new"]
    print(f"| {k} | {statistics.median(o):.0f} [{min(o):.0f}–{max(o):.0f}] | {statistics.median(n):.0f} "
          f"[{min(n):.0f}–{max(n):.0f}] | {statistics.median(n) / statistics.median(o):.2f} |")
