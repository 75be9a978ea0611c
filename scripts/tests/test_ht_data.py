"""The HT dataset (scripts/ht/data.py) reads htkit shards with pyarrow exactly, joins labels,
splits work over DataLoader workers, and collates scenes with shifted edge indices."""

import ht_common  # noqa: F401, I001  (first: skips the module without torch; repo on sys.path)

import numpy as np
import pyarrow.parquet as pq
import torch

from scripts.ht import RELATIONS
from scripts.ht.data import ShardDataset, collate, lane_target


def test_scenes_match_the_shard_rows(ht_shards):
    d = ht_shards("forecasting_sample")
    rows = pq.read_table(d / "scenes-00000.parquet").to_pylist()
    scenes = list(ShardDataset(d))
    assert [s["scene_id"] for s in scenes] == [r["scene_id"] for r in rows]
    for s, r in zip(scenes, rows, strict=True):
        np.testing.assert_array_equal(s["agent_features"], np.asarray(r["agent_features"], dtype=np.float32))
        np.testing.assert_array_equal(s["agent_positions"], np.asarray(r["agent_position"], dtype=np.float32))
        np.testing.assert_array_equal(s["lane_features"], np.asarray(r["vector_features"], dtype=np.float32))
        np.testing.assert_array_equal(s["lane_positions"], np.asarray(r["vector_position"], dtype=np.float32))
        np.testing.assert_array_equal(s["future_valid"], np.asarray(r["agent_future_valid"]))
        for rel in RELATIONS:
            np.testing.assert_array_equal(s[rel], np.asarray(r[rel], dtype=np.int64).reshape(-1, 2))


def test_labels_join_on_scene_and_agent(ht_shards):
    d = ht_shards("forecasting_sample")
    labels = pq.read_table(d / "labels" / "labels-00000.parquet").to_pylist()
    want = {(r["scene_id"], r["agent_index"]): (r["maneuver_code"], sorted(r["lane_positive"])) for r in labels}
    n = 0
    for s in ShardDataset(d, labels=d / "labels"):
        for a in range(len(s["agent_features"])):
            code, pos = want[(s["scene_id"], a)]
            assert s["maneuver"][a] == code and sorted(s["lane_positive"][a].tolist()) == pos
            n += 1
    assert n == len(labels)


def test_workers_share_the_row_groups_and_see_every_scene_once(ht_shards):
    d = ht_shards("forecasting_sample", row_group_size=2)      # 5 scenes in row groups of 2, 2, 1
    ds = ShardDataset(d, labels=d / "labels", shuffle=True, seed=3)
    assert len(ds.units) == 3
    dl = torch.utils.data.DataLoader(ds, batch_size=2, num_workers=2, collate_fn=collate)
    epoch0 = [sid for b in dl for sid in b["scene_ids"]]
    assert len(epoch0) == len(set(epoch0)) == 5
    ds.set_epoch(1)
    epoch1 = [sid for b in dl for sid in b["scene_ids"]]
    assert sorted(epoch1) == sorted(epoch0) and epoch1 != epoch0     # every epoch reshuffles (seed 3)
    assert len(list(ShardDataset(d, limit=3))) == 3


def test_collate_shifts_edges_into_each_scenes_vectors(ht_shards):
    d = ht_shards("forecasting_sample")
    scenes = list(ShardDataset(d, labels=d / "labels"))[:3]
    b = collate(scenes)
    v0 = len(scenes[0]["lane_features"])
    v1 = len(scenes[1]["lane_features"])
    e0 = len(scenes[0]["pre_1"])
    e1 = len(scenes[1]["pre_1"])
    np.testing.assert_array_equal(b["pre_1"][e0:e0 + e1].numpy(), scenes[1]["pre_1"] + v0)
    assert torch.all(b["lane_batch"][b["pre_1"][e0:e0 + e1]] == 1)
    t = lane_target(b)
    assert t.shape == (3, b["a_max"], b["v_max"])
    assert t[1, :, v1:].sum() == 0
    a = int(np.argmax([len(p) for p in scenes[1]["lane_positive"]]))
    assert t[1, a].nonzero().flatten().tolist() == sorted(scenes[1]["lane_positive"][a].tolist())
    assert t.sum() == sum(len(p) for s in scenes for p in s["lane_positive"])
