"""Throughput of the HT dataset (scenes/s): decoding alone, and DataLoader + collate with workers.

    python -m htkit.ht.bench_data --scenes <dir> [--labels <dir>] [--workers 0 1 2] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

import torch

from ..torch import ShardDataset, collate


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scenes", required=True)
    p.add_argument("--labels")
    p.add_argument("--workers", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--repeat", type=int, default=5, help="epochs per measurement (after one warm-up epoch)")
    p.add_argument("--batch-size", type=int, default=32)
    args = p.parse_args(argv)
    ds = ShardDataset(args.scenes, labels=args.labels, shuffle=True)
    print(f"{len(ds)} scenes of {ds.dataset} ({ds.time_base}, from {ds.manifest.path})", flush=True)
    results = {}
    t = time.perf_counter()
    n = sum(1 for _ in range(args.repeat) for _ in ds)
    results["decode, 1 process"] = n / (time.perf_counter() - t)
    print(f"decode only, 1 process: {results['decode, 1 process']:.0f} scenes/s ({n} scenes)", flush=True)
    for w in args.workers:
        dl = torch.utils.data.DataLoader(ds, batch_size=args.batch_size, num_workers=w, collate_fn=collate,
                                         persistent_workers=w > 0)
        for _ in dl:  # warm-up: worker start
            pass
        t = time.perf_counter()
        n = 0
        for e in range(args.repeat):
            ds.set_epoch(e)
            for b in dl:
                n += b["num_scenes"]
        rate = n / (time.perf_counter() - t)
        results[f"DataLoader+collate, {w} workers"] = rate
        print(f"DataLoader + collate, batch {args.batch_size}, {w} workers: {rate:.0f} scenes/s ({n} scenes)",
              flush=True)
    print("throughput: " + ", ".join(f"{k} {v:.0f}/s" for k, v in results.items()))


if __name__ == "__main__":
    main()
