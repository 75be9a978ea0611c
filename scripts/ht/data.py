"""Dataset + collate over htkit scene shards (and optional label shards), pyarrow only.

A scene shard (`scenes-NNNNN.parquet`, schemas/scene.schema.json) is read one row group at a
time (`output.row_group_size` scenes, 100 by default); the nested list columns are flattened
with pyarrow into flat numpy buffers and cut per scene with the list offsets (no Python lists
per element). The label shard of the same number (`labels/labels-NNNNN.parquet`,
schemas/label.schema.json) is read once per scene shard (a few columns) and joined on scene_id.

The number of history and future steps (the contract's t_hst, t_fut) is the scene output's
time base, read from its manifest.json (`time_base`, scripts/ht/manifest.py) and exposed as
`ds.time_base`; every shard's metadata must say the same, and every agent's arrays must have
those lengths (a clear error names the shard otherwise). Nothing here assumes 20 or 30.

Work is split into units (shard, row group); each DataLoader worker takes every n-th unit of
the (per-epoch shuffled) unit list, so several workers stream different row groups at once.

    ds = ShardDataset("/tmp/ht-data/numbered_1_to_200", labels="/tmp/ht-data/.../labels", shuffle=True)
    dl = torch.utils.data.DataLoader(ds, batch_size=32, num_workers=2, collate_fn=collate)
    cfg = make_config("tiny", t_hist=ds.time_base.history_steps, t_fut=ds.time_base.future_steps)
"""

from __future__ import annotations

import random
import re
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import torch

from . import RELATIONS
from .manifest import ManifestError, TimeBase, check_shard_metadata, differing, read_label_manifest, read_scene_manifest

SCENE_COLUMNS = [
    "scene_id", "agent_features", "agent_position", "agent_future", "agent_future_valid",
    "vector_features", "vector_position",
] + RELATIONS
LABEL_COLUMNS = ["scene_id", "agent_index", "maneuver_code", "parked", "lane_positive"]


def _arr(table: pa.Table, name: str) -> pa.Array:
    col = table.column(name)
    return col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col


class ShardShapeError(ManifestError):
    """A shard's arrays do not have the shapes of the scene schema with its manifest's time base."""


def _flat(table: pa.Table, name: str, depth: int, dtype=None, inner: tuple = ()):
    """Top-level offsets (from 0) and the fully flattened values of a nested list column.
    inner: (length, unit[, why]) that every list below the top level must have, level by level,
    e.g. ((t_hst, "steps per agent", ...), (4, "values per step")) for agent_features [A, t_hst, 4]."""
    arr = _arr(table, name)
    offsets = arr.offsets.to_numpy().astype(np.int64)
    offsets = offsets - offsets[0]
    vals = arr
    for level in range(depth):
        vals = vals.flatten()
        if level < len(inner) and len(vals):
            want, unit, *why = inner[level]
            lengths = pc.list_value_length(vals).to_numpy(zero_copy_only=False)
            bad = lengths != want
            if bad.any():
                got = sorted({int(x) for x in lengths[bad] if x == x})   # (NaN: a null list)
                raise ShardShapeError(f"{name} has {'/'.join(map(str, got)) if got else 'null'} {unit} where {want}"
                                      f" are expected" + (f" ({why[0]})" if why else ""))
    values = vals.to_numpy(zero_copy_only=False)
    if dtype is not None:
        values = values.astype(dtype, copy=False)
    return offsets, values


def scene_shards(scenes: str | Path) -> list[Path]:
    files = sorted(Path(scenes).glob("scenes-*.parquet"))
    if not files:
        raise FileNotFoundError(f"no scenes-*.parquet in {scenes} (make them with `htkit preprocess`)")
    return files


def label_shard_for(scene_file: Path, labels: Path | None) -> Path | None:
    if labels is None:
        return None
    number = re.search(r"scenes-(\d+)\.parquet$", scene_file.name).group(1)
    path = Path(labels) / f"labels-{number}.parquet"
    if not path.exists():
        raise FileNotFoundError(f"{path} missing: label shards must match scene shards (`htkit label`)")
    return path


class LabelIndex:
    """The label rows of one label shard, found by scene_id (rows: scene order then agent order)."""

    def __init__(self, path: Path):
        t = pq.read_table(path, columns=LABEL_COLUMNS)
        ids = t.column("scene_id").to_numpy(zero_copy_only=False)
        self.agent_index = t.column("agent_index").to_numpy()
        self.maneuver = t.column("maneuver_code").to_numpy().astype(np.int64)
        self.parked = t.column("parked").to_numpy(zero_copy_only=False)
        self.lane_offsets, self.lane_values = _flat(t, "lane_positive", 1, np.int64)
        self.rows: dict[str, tuple[int, int]] = {}
        start = 0
        for i in range(1, len(ids) + 1):
            if i == len(ids) or ids[i] != ids[start]:
                self.rows[ids[start]] = (start, i)
                start = i

    def scene(self, scene_id: str, num_agents: int):
        """maneuver [A] (-1 where no row) and the positive lane vectors of each agent."""
        maneuver = np.full(num_agents, -1, dtype=np.int64)
        positives = [np.zeros(0, dtype=np.int64) for _ in range(num_agents)]
        if scene_id not in self.rows:
            return maneuver, positives
        lo, hi = self.rows[scene_id]
        for r in range(lo, hi):
            a = int(self.agent_index[r])
            if 0 <= a < num_agents:
                maneuver[a] = self.maneuver[r]
                positives[a] = self.lane_values[self.lane_offsets[r]:self.lane_offsets[r + 1]]
        return maneuver, positives


def decode_row_group(table: pa.Table, time_base: TimeBase, labels: LabelIndex | None = None) -> list[dict]:
    """One dict of numpy arrays per scene of a row group (the model contract's inputs + targets),
    the history / future arrays of `time_base`'s lengths (ShardShapeError if they are not)."""
    t_hist, t_fut = time_base.history_steps, time_base.future_steps
    hist = (t_hist, "steps per agent", f"history_steps of the time base, {time_base}")
    futr = (t_fut, "steps per agent", f"future_steps of the time base, {time_base}")
    xy = (2, "values per step")
    ids = table.column("scene_id").to_numpy(zero_copy_only=False)
    a_off, feats = _flat(table, "agent_features", 3, np.float32, inner=(hist, (4, "values per step")))
    _, pos = _flat(table, "agent_position", 2, np.float32, inner=((2, "values per agent"),))
    _, fut = _flat(table, "agent_future", 3, np.float32, inner=(futr, xy))
    _, fut_valid = _flat(table, "agent_future_valid", 2, inner=(futr,))
    v_off, vfeat = _flat(table, "vector_features", 2, np.float32, inner=((6, "values per vector"),))
    _, vpos = _flat(table, "vector_position", 2, np.float32, inner=((2, "values per vector"),))
    edges = {r: _flat(table, r, 1, np.int64) for r in RELATIONS}
    feats = feats.reshape(-1, t_hist, 4)
    pos = pos.reshape(-1, 2)
    fut = fut.reshape(-1, t_fut, 2)
    fut_valid = np.asarray(fut_valid, dtype=bool).reshape(-1, t_fut)
    vfeat = vfeat.reshape(-1, 6)
    vpos = vpos.reshape(-1, 2)
    out = []
    for i, sid in enumerate(ids):
        a0, a1 = a_off[i], a_off[i + 1]
        v0, v1 = v_off[i], v_off[i + 1]
        s = {
            "scene_id": sid,
            "agent_features": feats[a0:a1],
            "agent_positions": pos[a0:a1],
            "lane_features": vfeat[v0:v1],
            "lane_positions": vpos[v0:v1],
            "future": fut[a0:a1],
            "future_valid": fut_valid[a0:a1],
        }
        for r, (off, val) in edges.items():
            s[r] = val[off[i]:off[i + 1]].reshape(-1, 2)
        if labels is not None:
            s["maneuver"], s["lane_positive"] = labels.scene(sid, int(a1 - a0))
        out.append(s)
    return out


def contract_inputs(scene: dict) -> dict[str, np.ndarray]:
    """The ONNX model contract's inputs (schemas/model.contract.json) of one decoded scene."""
    inputs = {k: np.ascontiguousarray(scene[k], dtype=np.float32)
              for k in ["agent_features", "agent_positions", "lane_features", "lane_positions"]}
    for r in RELATIONS:
        inputs[r] = np.ascontiguousarray(scene[r], dtype=np.int64).reshape(-1, 2)
    return inputs


class ShardDataset(torch.utils.data.IterableDataset):
    """Streams scenes from htkit scene shards (+ label shards), shard by shard, row group by
    row group; with several DataLoader workers each takes every n-th (shard, row group).

    `time_base` (history_steps, future_steps, tick) and `dataset` are the scene output's, from
    its manifest.json: a directory that is not a scene output, or one written before htkit
    recorded the time base, is refused (ManifestError), as are shards whose metadata or arrays
    disagree with it and labels made for another time base."""

    def __init__(self, scenes, labels=None, shuffle=False, seed=0, limit=None):
        self.manifest = read_scene_manifest(scenes)
        self.time_base: TimeBase = self.manifest.time_base
        self.dataset: str = self.manifest.dataset
        self.files = scene_shards(scenes)
        self.labels = Path(labels) if labels else None
        if self.labels is not None:
            lm = read_label_manifest(self.labels)
            if lm.time_base != self.time_base or lm.dataset != self.dataset:
                theirs, mine = differing(lm.time_base, self.time_base)
                raise ManifestError(f"{lm.path}: labels of {lm.dataset}, {theirs}, but the scenes {self.manifest.path} "
                                    f"are {self.dataset}, {mine}: label these scenes")
        self.shuffle = shuffle
        self.seed = seed
        self.epoch = 0
        self.limit = limit
        self.units = []
        self.num_scenes = 0
        for fi, f in enumerate(self.files):
            md = pq.ParquetFile(f).metadata
            check_shard_metadata(f, md.metadata, self.manifest)
            for rg in range(md.num_row_groups):
                self.units.append((fi, rg))
                self.num_scenes += md.row_group(rg).num_rows
        if limit is not None:
            self.num_scenes = min(self.num_scenes, limit)
        for f in self.files:
            label_shard_for(f, self.labels)  # fail early when a label shard is missing

    def set_epoch(self, epoch: int):
        self.epoch = epoch

    def __len__(self):
        return self.num_scenes

    def __iter__(self):
        info = torch.utils.data.get_worker_info()
        wid, nw = (info.id, info.num_workers) if info else (0, 1)
        units = list(self.units)
        rng = random.Random(self.seed * 1000003 + self.epoch)
        if self.shuffle:
            rng.shuffle(units)
        if self.limit is not None:
            # A limit takes the first scenes in unit order; every worker sees the same cut.
            kept, n = [], 0
            for u in units:
                if n >= self.limit:
                    break
                rows = pq.ParquetFile(self.files[u[0]]).metadata.row_group(u[1]).num_rows
                kept.append((u, min(rows, self.limit - n)))
                n += rows
        else:
            kept = [(u, None) for u in units]
        cached: tuple[int, LabelIndex | None] = (-1, None)
        open_file: tuple[int, pq.ParquetFile | None] = (-1, None)
        for (fi, rg), take in kept[wid::nw]:
            if open_file[0] != fi:
                open_file = (fi, pq.ParquetFile(self.files[fi]))
            if cached[0] != fi:
                lf = label_shard_for(self.files[fi], self.labels)
                cached = (fi, LabelIndex(lf) if lf else None)
            table = open_file[1].read_row_group(rg, columns=SCENE_COLUMNS)
            if take is not None:
                table = table.slice(0, take)
            try:
                scenes = decode_row_group(table, self.time_base, cached[1])
            except ShardShapeError as e:
                raise ShardShapeError(f"{self.files[fi]} (row group {rg}): {e}: the shard's arrays do not match "
                                       f"{self.manifest.path}; preprocess again") from None
            if self.shuffle:
                rng.shuffle(scenes)
            yield from scenes


def collate(scenes: list[dict]) -> dict:
    """Concatenates scenes into one batch: agents and lane vectors of all scenes stacked, edge
    indices shifted by each scene's lane offset, with the scene of every agent / vector."""
    a_counts = [len(s["agent_features"]) for s in scenes]
    v_counts = [len(s["lane_features"]) for s in scenes]
    v_off = np.concatenate([[0], np.cumsum(v_counts)])

    def cat(k):
        return torch.from_numpy(np.concatenate([s[k] for s in scenes]))

    batch = {
        "scene_ids": [s["scene_id"] for s in scenes],
        "agent_features": cat("agent_features"),
        "agent_positions": cat("agent_positions"),
        "lane_features": cat("lane_features"),
        "lane_positions": cat("lane_positions"),
        "future": cat("future"),
        "future_valid": cat("future_valid"),
        "agent_batch": torch.from_numpy(np.repeat(np.arange(len(scenes)), a_counts)),
        "lane_batch": torch.from_numpy(np.repeat(np.arange(len(scenes)), v_counts)),
        "agent_local": torch.from_numpy(np.concatenate([np.arange(n) for n in a_counts])),
        "lane_local": torch.from_numpy(np.concatenate([np.arange(n) for n in v_counts])),
        "num_scenes": len(scenes),
        "a_max": max(a_counts),
        "v_max": max(v_counts),
    }
    for r in RELATIONS:
        batch[r] = torch.from_numpy(np.concatenate(
            [s[r].reshape(-1, 2) + v_off[i] for i, s in enumerate(scenes)]).astype(np.int64).reshape(-1, 2))
    if "maneuver" in scenes[0]:
        batch["maneuver"] = cat("maneuver")
        # Sparse (scene, agent, vector) triples of the positive lane vectors; the dense
        # [B, A_max, V_max] target is built where the loss runs (lane_target()), so workers
        # do not ship megabytes of zeros.
        trip = []
        for i, s in enumerate(scenes):
            for a, p in enumerate(s["lane_positive"]):
                p = p[(p >= 0) & (p < v_counts[i])]
                if len(p):
                    trip.append(np.stack([np.full(len(p), i), np.full(len(p), a), p], axis=1))
        batch["lane_positive"] = torch.from_numpy(
            np.concatenate(trip).astype(np.int64) if trip else np.zeros((0, 3), dtype=np.int64))
    return batch


def lane_target(batch: dict) -> torch.Tensor:
    """Dense lane-decision target [B, A_max, V_max] (1 at the positive vectors) of a collated batch."""
    t = torch.zeros(batch["num_scenes"], batch["a_max"], batch["v_max"], device=batch["lane_positive"].device)
    p = batch["lane_positive"]
    t[p[:, 0], p[:, 1], p[:, 2]] = 1.0
    return t
