"""htkit's AV2 metrics equal av2-api's own per-track and world functions
(`av2.datasets.motion_forecasting.eval.metrics`) on the same predictions: the AV2 HT fixture's,
recomputed here with onnxruntime on the same scene inputs. Runs where the `av2` package is
installed (scripts/setup_av2.sh; the test command installs it), skipped elsewhere."""

from ht_common import REPO  # noqa: I001  (first: skips the module without torch)

import json
import os
import subprocess

import numpy as np
import onnxruntime as ort
import pyarrow.parquet as pq
import pytest

from htkit.torch import ShardDataset, contract_inputs
from scripts.htkit_bin import htkit_bin

metrics = pytest.importorskip("av2.datasets.motion_forecasting.eval.metrics", reason="av2-api not installed")

FIXTURE = REPO / "tests" / "fixtures" / "ht_tiny_av2.onnx"
BIN = os.environ.get("HTKIT_BIN") or htkit_bin()
FOCAL, SCORED = 3, 2


def predictions(scenes):
    """The fixture's outputs on every scene, as htkit runs it (one thread)."""
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    session = ort.InferenceSession(str(FIXTURE), opts, providers=["CPUExecutionProvider"])
    out = {}
    for s in ShardDataset(scenes):
        traj, prob, _, _ = session.run(None, contract_inputs(s))
        out[s["scene_id"]] = (
            traj.astype(np.float64),
            prob.astype(np.float64),
            s["future"].astype(np.float64),
            s["future_valid"],
        )
    return out


def eval_report(scenes, out, agents):
    subprocess.run(
        [
            BIN,
            "eval",
            "--scenes",
            str(scenes),
            "--model",
            str(FIXTURE),
            "--agents",
            agents,
            "--out",
            str(out),
            "--quiet",
        ],
        check=True,
    )
    return json.loads((out / "report.json").read_text())["results"][0], pq.read_table(
        out / "agents.parquet"
    ).to_pylist()


def single_agent(traj, prob, gt):
    """The single-agent challenge's figures of one track with av2-api's functions: the 6 most
    probable modes, the best of least FDE, its ADE, miss and probability-weighted FDE."""
    top = np.argsort(-prob, kind="stable")[:6]
    traj, prob = traj[top], prob[top]
    fde = metrics.compute_fde(traj, gt)
    best = int(np.argmin(fde))
    return {
        "min_ade_k6": float(metrics.compute_ade(traj, gt)[best]),
        "min_fde_k6": float(fde[best]),
        "miss_k6": bool(metrics.compute_is_missed_prediction(traj, gt, 2.0)[best]),
        "brier_min_fde_k6": float(metrics.compute_brier_fde(traj, gt, prob, normalize=True)[best]),
    }


def test_focal_track_metrics_equal_av2_apis(av2_shards, tmp_path):
    preds = predictions(av2_shards)
    _, rows = eval_report(av2_shards, tmp_path / "target", "target")
    assert len(rows) == 22
    for r in rows:
        traj, prob, fut, valid = preds[r["scene_id"]]
        a = r["agent_index"]
        assert a == 0 and valid[a].all()
        want = single_agent(traj[a], prob[a], fut[a])
        for k, v in want.items():
            assert r[k] == pytest.approx(v, abs=1e-9, rel=1e-9), (r["scene_id"], k)


def test_world_metrics_equal_av2_apis(av2_shards, tmp_path):
    preds = predictions(av2_shards)
    result, _ = eval_report(av2_shards, tmp_path / "scored", "scored")
    categories = {
        r["scene_id"]: r["agent_category"]
        for r in pq.read_table(av2_shards / "scenes-00000.parquet", columns=["scene_id", "agent_category"]).to_pylist()
    }
    worlds = []
    for sid, (traj, prob, fut, valid) in preds.items():
        actors = [a for a, c in enumerate(categories[sid]) if (a == 0 or c in (FOCAL, SCORED)) and valid[a].all()]
        if not actors:
            continue
        world_traj = traj[actors]  # (M, K, 60, 2): world k = every actor's k-th mode
        gt = fut[actors]
        p = prob[actors] / prob[actors].sum(axis=1, keepdims=True)
        world_prob = p.mean(axis=0) / p.mean(axis=0).sum()
        fde = metrics.compute_world_fde(world_traj, gt)
        best = int(np.argmin(fde))
        worlds.append(
            (
                len(actors),
                float(metrics.compute_world_ade(world_traj, gt)[best]),
                float(fde[best]),
                int(metrics.compute_world_misses(world_traj, gt, 2.0)[:, best].sum()),
                float(metrics.compute_world_brier_fde(world_traj, gt, world_prob, normalize=True)[best]),
            )
        )
    w = result["world"]
    assert (w["scenes"], w["actors"]) == (len(worlds), sum(x[0] for x in worlds)) == (22, 83)
    assert w["avg_min_ade"]["mean"] == pytest.approx(np.mean([x[1] for x in worlds]), abs=1e-9)
    assert w["avg_min_fde"]["mean"] == pytest.approx(np.mean([x[2] for x in worlds]), abs=1e-9)
    assert w["actor_mr"] == pytest.approx(sum(x[3] for x in worlds) / w["actors"], abs=1e-12)
    assert w["avg_brier_min_fde"]["mean"] == pytest.approx(np.mean([x[4] for x in worlds]), abs=1e-9)
