"""PyTorch Dataset + collate over htkit scene shards (and their label shards). Needs PyTorch
(`pip install htkit[torch]`, or scripts/setup_ht.sh); nothing else in the package imports it.

Shards are opened through their output's manifest and checked as `htkit.shards` checks them
(size and CRC-32 against the report, once per process and file; schema version, dataset, time
base and run identity against the manifest). A scene shard is read one row group at a time
(`output.row_group_size` scenes, 100 by default), the model's columns only; nested list columns
are flattened by pyarrow into flat numpy buffers and cut per scene with the list offsets. The
label shard of the same number is read once per scene shard (5 columns) and joined on
scene_id / agent_index.

The number of history and future steps (the contract's t_hst, t_fut) is the output's time base,
`ds.time_base`; every agent's arrays must have those lengths. Nothing here assumes 20 or 30.

Work is split into units (shard, row group); each DataLoader worker takes every n-th unit of the
(per-epoch shuffled) unit list, so several workers stream different row groups at once.

    ds = ShardDataset("out/numbered_1_to_200", labels="out/numbered_1_to_200/labels", shuffle=True)
    dl = torch.utils.data.DataLoader(ds, batch_size=32, num_workers=2, collate_fn=collate)
    cfg = make_config("tiny", t_hist=ds.time_base.history_steps, t_fut=ds.time_base.future_steps)
"""

from __future__ import annotations

import contextlib
import os
import random
from collections.abc import Iterator
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

try:
    import torch
except ModuleNotFoundError as _e:   # say what to install, not just "No module named 'torch'"
    from . import torch_missing
    raise torch_missing(__name__, _e) from None

from .schema import RELATIONS
from .shards import (
    SCENE_SHAPES,
    LabelIndex,
    ManifestError,
    OutputManifest,
    SceneOutput,
    ShardDataError,
    ShardShapeError,
    TimeBase,
    flat_column,
)

__all__ = ["SCENE_COLUMNS", "LABEL_COLUMNS", "ShardDataset", "collate", "contract_inputs", "decode_for_model",
           "lane_target"]

# Scene columns the model reads, and the names it knows them by (the contract's inputs, targets).
MODEL_NAMES = {
    "agent_features": "agent_features", "agent_position": "agent_positions", "vector_features": "lane_features",
    "vector_position": "lane_positions", "agent_future": "future", "agent_future_valid": "future_valid",
}
SCENE_COLUMNS = ["scene_id", *MODEL_NAMES, *RELATIONS]
LABEL_COLUMNS = ["scene_id", "agent_index", "maneuver_code", "parked", "lane_positive"]


def decode_for_model(table: pa.Table, time_base: TimeBase, labels: LabelIndex | None = None) -> list[dict[str, Any]]:
    """One dict of numpy arrays per scene of a row group (the model contract's inputs + targets,
    float32 / int64), the history / future arrays of `time_base`'s lengths (ShardShapeError if not)."""
    ids = table.column("scene_id").to_numpy(zero_copy_only=False)
    flat = {name: flat_column(table, SCENE_SHAPES[col], time_base, np.float32)
            for col, name in MODEL_NAMES.items() if name != "future_valid"}
    flat["future_valid"] = flat_column(table, SCENE_SHAPES["agent_future_valid"], time_base)
    edges = {r: flat_column(table, SCENE_SHAPES[r], time_base, np.int64) for r in RELATIONS}
    a_off = flat["agent_features"][0]
    v_off = flat["lane_features"][0]
    assert a_off is not None and v_off is not None
    per_agent = [(k, v) for k, (_, v) in flat.items() if k not in ("lane_features", "lane_positions")]
    per_vector = [(k, flat[k][1]) for k in ("lane_features", "lane_positions")]
    out = []
    for i, sid in enumerate(ids):
        a0, a1 = a_off[i], a_off[i + 1]
        v0, v1 = v_off[i], v_off[i + 1]
        s: dict[str, Any] = {"scene_id": sid}
        for k, v in per_agent:
            s[k] = v[a0:a1]
        for k, v in per_vector:
            s[k] = v[v0:v1]
        for r, (off, val) in edges.items():
            assert off is not None
            s[r] = val[off[i]:off[i + 1]]
        if labels is not None:
            s["maneuver"], s["lane_positive"] = labels.per_agent(str(sid), int(a1 - a0))
        out.append(s)
    return out


def contract_inputs(scene: dict[str, Any]) -> dict[str, np.ndarray]:
    """The ONNX model contract's inputs (schemas/model.contract.json) of one decoded scene."""
    inputs: dict[str, np.ndarray] = {k: np.ascontiguousarray(scene[k], dtype=np.float32)
              for k in ["agent_features", "agent_positions", "lane_features", "lane_positions"]}
    for r in RELATIONS:
        inputs[r] = np.ascontiguousarray(scene[r], dtype=np.int64).reshape(-1, 2)
    return inputs


class ShardDataset(torch.utils.data.IterableDataset):  # type: ignore[type-arg]
    """Streams scenes from htkit scene shards (+ label shards), shard by shard, row group by
    row group; with several DataLoader workers each takes every n-th (shard, row group).

    `time_base` (history_steps, future_steps, tick) and `dataset` are the scene output's, from
    its manifest.json: a directory that is not a scene output, one written before htkit
    recorded the time base or by another schema version, is refused (ManifestError), as are
    shards whose digest, metadata or arrays disagree with it and labels made for another time
    base or other scenes."""

    def __init__(self, scenes: str | os.PathLike[str], labels: str | os.PathLike[str] | None = None,
                 shuffle: bool = False, seed: int = 0, limit: int | None = None):
        self.output = SceneOutput(scenes, labels=labels if labels else False)
        self.manifest: OutputManifest = self.output.manifest
        self.time_base: TimeBase = self.manifest.time_base
        self.dataset: str = self.manifest.dataset
        self.files = [s.path for s in self.output.shards]
        self.labels = self.output.labels.directory if self.output.labels else None
        self.shuffle = shuffle
        self.seed = seed
        self.epoch = 0
        self.limit = limit
        self.units: list[tuple[int, int]] = []
        self.rows: dict[tuple[int, int], int] = {}
        self.num_scenes = 0
        for fi, shard in enumerate(self.output.shards):
            md = shard.metadata()   # the footer; the data is checked where it is read
            shard.check_footer(md.metadata)
            for rg in range(md.num_row_groups):
                self.units.append((fi, rg))
                self.rows[(fi, rg)] = md.row_group(rg).num_rows
                self.num_scenes += md.row_group(rg).num_rows
        if limit is not None:
            self.num_scenes = min(self.num_scenes, limit)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return self.num_scenes

    def __iter__(self) -> Iterator[dict[str, Any]]:
        info = torch.utils.data.get_worker_info()
        wid, nw = (info.id, info.num_workers) if info else (0, 1)
        units = list(self.units)
        rng = random.Random(self.seed * 1000003 + self.epoch)
        if self.shuffle:
            rng.shuffle(units)
        kept: list[tuple[tuple[int, int], int | None]]
        if self.limit is not None:
            # A limit takes the first scenes in unit order; every worker sees the same cut.
            kept, n = [], 0
            for u in units:
                if n >= self.limit:
                    break
                rows = self.rows[u]
                kept.append((u, min(rows, self.limit - n)))
                n += rows
        else:
            kept = [(u, None) for u in units]
        shards = self.output.shards
        cached: tuple[int, LabelIndex | None] = (-1, None)
        # One shard open at a time, closed when the next is opened, on an error, or when the
        # caller drops this iterator (Shard.opened: no pyarrow reader outlives its use).
        with contextlib.ExitStack() as stack:
            open_file: tuple[int, pq.ParquetFile | None] = (-1, None)
            for (fi, rg), take in kept[wid::nw]:
                if open_file[0] != fi:
                    stack.close()
                    open_file = (fi, stack.enter_context(shards[fi].opened()))
                if cached[0] != fi:
                    lo = self.output.labels
                    cached = (fi, lo.index(shards[fi].file, LABEL_COLUMNS) if lo else None)
                f = open_file[1]
                assert f is not None
                table = shards[fi].read_row_group(f, rg, columns=SCENE_COLUMNS)
                if take is not None:
                    table = table.slice(0, take)
                try:
                    scenes = decode_for_model(table, self.time_base, cached[1])
                except ShardShapeError as e:
                    raise ShardShapeError(f"{self.files[fi]} (row group {rg}): {e}: the shard's arrays do not "
                                          f"match {self.manifest.path}; preprocess again") from None
                except ShardDataError as e:
                    raise ShardDataError(f"{self.files[fi]} (row group {rg}): {e}; preprocess again") from None
                if self.shuffle:
                    rng.shuffle(scenes)
                yield from scenes


def collate(scenes: list[dict[str, Any]]) -> dict[str, Any]:
    """Concatenates scenes into one batch: agents and lane vectors of all scenes stacked, edge
    indices shifted by each scene's lane offset, with the scene of every agent / vector."""
    a_counts = [len(s["agent_features"]) for s in scenes]
    v_counts = [len(s["lane_features"]) for s in scenes]
    v_off = np.concatenate([[0], np.cumsum(v_counts)])

    def cat(k: str) -> torch.Tensor:
        return torch.from_numpy(np.concatenate([s[k] for s in scenes]))

    batch: dict[str, Any] = {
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


def lane_target(batch: dict[str, Any]) -> torch.Tensor:
    """Dense lane-decision target [B, A_max, V_max] (1 at the positive vectors) of a collated batch."""
    t = torch.zeros(batch["num_scenes"], batch["a_max"], batch["v_max"], device=batch["lane_positive"].device)
    p = batch["lane_positive"]
    t[p[:, 0], p[:, 1], p[:, 2]] = 1.0
    return t


__all__ += ["ManifestError", "ShardDataError", "ShardShapeError", "TimeBase"]
