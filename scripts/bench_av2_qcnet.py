#!/usr/bin/env python3
"""Times QCNet's own Argoverse 2 preprocessing (ArgoverseV2Dataset.process of
github.com/ZikangZhou/QCNet: av2-api's map loader, pandas for the scenario, agent and map
features as tensors, one pickle per scenario) on SAMPLE scenario folders, in this one process.

    python scripts/bench_av2_qcnet.py QCNET_CHECKOUT SCENARIO_DIR [--sample N]

Needs a python with torch, torch_geometric, tqdm and the `av2` package (its map loader). Pin it
to one core (taskset -c 0; torch is held to one thread here) for a per-core figure. The sample is
N folders chosen as scripts/bench_av2_api.py chooses them, so both time the same scenarios; one
more is processed first, untimed.
The pickles go to a temporary directory, removed at the end.
"""

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("qcnet", type=Path, help="a checkout of github.com/ZikangZhou/QCNet")
    ap.add_argument("scenario_dir", type=Path)
    ap.add_argument("--sample", type=int, default=200, help="scenario folders to time (default 200)")
    args = ap.parse_args()
    if not (args.qcnet / "datasets" / "argoverse_v2_dataset.py").is_file():
        sys.exit(f"{args.qcnet}: not a QCNet checkout (no datasets/argoverse_v2_dataset.py)")
    from bench_av2_api import sample_folders  # this script's directory is on sys.path

    sys.path.insert(0, str(args.qcnet.resolve()))
    import torch
    from datasets.argoverse_v2_dataset import ArgoverseV2Dataset

    torch.set_num_threads(1)

    class Timed(ArgoverseV2Dataset):  # no download, no processing on construction
        def _download(self) -> None:
            pass

        def _process(self) -> None:
            pass

    folders = sorted(p for p in args.scenario_dir.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not folders:
        sys.exit(f"{args.scenario_dir}: no scenario folders")
    sample, warmup = sample_folders(folders, args.sample)  # as bench_av2_api.py's
    out = tempfile.mkdtemp(prefix="qcnet-bench-")
    try:
        processed = os.path.join(out, "processed")
        ds = Timed(root=out, split="train", raw_dir=str(args.scenario_dir), processed_dir=processed)
        os.makedirs(ds.processed_dir, exist_ok=True)
        ds._raw_file_names = [warmup.name]
        ds.process()
        warm = {f.name for f in Path(ds.processed_dir).iterdir()}
        ds._raw_file_names = [f.name for f in sample]
        wall, cpu = time.perf_counter(), time.process_time()
        ds.process()
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        n = len(sample)
        size = sum(f.stat().st_size for f in Path(ds.processed_dir).iterdir() if f.name not in warm)
        print(
            f"QCNet ArgoverseV2Dataset.process: {n} scenarios in {wall:.2f} s = {n / wall:.2f} scenarios/s, "
            f"{n / cpu:.2f} per CPU second; {size / n / 1024:.0f} KiB of pickle per scenario"
        )
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
