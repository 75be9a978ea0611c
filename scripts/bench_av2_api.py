#!/usr/bin/env python3
"""Times av2-api's own loaders on AV2 scenario folders (<id>/scenario_<id>.parquet and
<id>/log_map_archive_<id>.json), one scenario after the other in this one process:
load_argoverse_scenario_parquet, ArgoverseStaticMap.from_json, and every lane's centerline
(get_lane_segment_centerline for each id of vector_lane_segments).

    python scripts/bench_av2_api.py SCENARIO_DIR [--sample N] [--json OUT]

Needs a python with the `av2` package. Pin it to one core (taskset -c 0) for a per-core figure:
pandas reads Parquet with several threads otherwise. The sample is N folders evenly spaced over
the folders sorted by name; one more folder is loaded first, untimed (warm-up). Each step is
timed in wall and in CPU seconds (time.process_time), the latter less affected by other load.
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

STEPS = ("scenario", "map", "centerlines")


def sample_folders(folders: list[Path], n: int) -> tuple[list[Path], Path]:
    """`n` of `folders` (sorted) evenly spaced, and a warm-up folder outside them where there is one."""
    n = min(n, len(folders))
    sample = [folders[i * len(folders) // n] for i in range(n)]
    warmup = next((f for f in folders if f not in set(sample)), sample[0])
    return sample, warmup


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario_dir", type=Path)
    ap.add_argument("--sample", type=int, default=200, help="scenario folders to time (default 200)")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args()

    t = time.perf_counter()
    from av2.datasets.motion_forecasting.scenario_serialization import load_argoverse_scenario_parquet
    from av2.map.map_api import ArgoverseStaticMap

    import_seconds = time.perf_counter() - t

    folders = sorted(p for p in args.scenario_dir.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not folders:
        sys.exit(f"{args.scenario_dir}: no scenario folders")
    sample, warmup = sample_folders(folders, args.sample)
    n = len(sample)

    def load(folder: Path) -> tuple[list[tuple[float, float]], int, int]:
        """(wall, CPU) seconds of each step, the scenario's tracks and the map's lanes."""
        marks = [(time.perf_counter(), time.process_time())]
        scenario = load_argoverse_scenario_parquet(folder / f"scenario_{folder.name}.parquet")
        marks.append((time.perf_counter(), time.process_time()))
        static_map = ArgoverseStaticMap.from_json(folder / f"log_map_archive_{folder.name}.json")
        marks.append((time.perf_counter(), time.process_time()))
        for lane_id in static_map.vector_lane_segments:
            static_map.get_lane_segment_centerline(lane_id)
        marks.append((time.perf_counter(), time.process_time()))
        steps = [(b[0] - a[0], b[1] - a[1]) for a, b in zip(marks, marks[1:], strict=False)]
        return steps, len(scenario.tracks), len(static_map.vector_lane_segments)

    load(warmup)
    wall: dict[str, list[float]] = {s: [] for s in STEPS}
    cpu: dict[str, list[float]] = {s: [] for s in STEPS}
    tracks = lanes = 0
    for folder in sample:
        steps, n_tracks, n_lanes = load(folder)
        for s, (w, c) in zip(STEPS, steps, strict=True):
            wall[s].append(w)
            cpu[s].append(c)
        tracks += n_tracks
        lanes += n_lanes

    total, total_cpu = sum(map(sum, wall.values())), sum(map(sum, cpu.values()))
    figures = {
        "scenarios": n,
        "seconds": total,
        "cpu_seconds": total_cpu,
        "scenarios_per_second": n / total,
        "scenarios_per_cpu_second": n / total_cpu,
        "import_seconds": import_seconds,
        "tracks_per_scenario": tracks / n,
        "lanes_per_scenario": lanes / n,
        "steps": {
            s: {
                "ms_per_scenario": 1000 * sum(wall[s]) / n,
                "median_ms": 1000 * statistics.median(wall[s]),
                "cpu_ms_per_scenario": 1000 * sum(cpu[s]) / n,
                "share": sum(wall[s]) / total,
            }
            for s in STEPS
        },
    }
    print(
        f"av2-api loading: {n} scenarios in {total:.2f} s = {figures['scenarios_per_second']:.1f} scenarios/s "
        f"on one process, {figures['scenarios_per_cpu_second']:.1f} per CPU second ({total_cpu:.2f} s CPU; "
        f"{figures['tracks_per_scenario']:.0f} tracks, {figures['lanes_per_scenario']:.0f} lanes per scenario; "
        f"imports {import_seconds:.2f} s, not counted)"
    )
    for s, f in figures["steps"].items():
        ms, median, cpu_ms, share = f["ms_per_scenario"], f["median_ms"], f["cpu_ms_per_scenario"], 100 * f["share"]
        print(f"  {s:<12} {ms:7.2f} ms/scenario (median {median:.2f}, CPU {cpu_ms:.2f}), {share:4.1f} %")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
