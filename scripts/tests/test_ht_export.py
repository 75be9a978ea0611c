"""HT ONNX export: the graph follows schemas/model.contract.json with dynamic A, V, E and agrees
with PyTorch; the committed tests/fixtures/ht_tiny.onnx follows the contract and htkit eval
scores it."""

from ht_common import BIN, REPO  # noqa: I001  (first: skips the module without torch)

import json
import subprocess

import numpy as np
import onnx
import onnxruntime as ort
import torch

from scripts.ht.data import ShardDataset, contract_inputs
from scripts.ht.export import export, htkit_env, parity
from scripts.ht.model import HT, make_config

CONTRACT = json.loads((REPO / "schemas" / "model.contract.json").read_text())
FIXTURE = REPO / "tests" / "fixtures" / "ht_tiny.onnx"
DTYPES = {"float32": onnx.TensorProto.FLOAT, "int64": onnx.TensorProto.INT64}


def check_contract(model):
    for values, specs in [(model.graph.input, CONTRACT["inputs"]), (model.graph.output, CONTRACT["outputs"])]:
        assert [v.name for v in values] == [s["name"] for s in specs]
        for v, s in zip(values, specs, strict=True):
            assert v.type.tensor_type.elem_type == DTYPES[s["dtype"]], v.name
            dims = v.type.tensor_type.shape.dim
            assert len(dims) == len(s["shape"]), v.name
            for d, want in zip(dims, s["shape"], strict=True):
                if want.isdigit():
                    assert d.dim_value == int(want), (v.name, want)
                elif want != "K":
                    assert d.dim_param and not d.dim_value, (v.name, want)   # dynamic A, V, E


def test_export_follows_the_contract_and_agrees_with_pytorch(tmp_path, ht_shards):
    d = ht_shards("forecasting_sample")
    scenes = list(ShardDataset(d))
    torch.manual_seed(0)
    model = HT(make_config("tiny", d_model=16, heads=2)).eval()
    path = tmp_path / "ht.onnx"
    export(model, path, contract_inputs(scenes[0]))
    check_contract(onnx.load(path))
    assert len({len(s["agent_features"]) for s in scenes}) > 1 and len({len(s["lane_features"]) for s in scenes}) > 1
    res = parity(model, path, scenes)              # 5 scenes + one with E = 0 for every relation
    assert res["scenes"] == 6
    assert max(res["max_abs_diff"].values()) < 1e-3, res


def test_committed_fixture_follows_the_contract_and_htkit_scores_it(tmp_path, ht_shards):
    check_contract(onnx.load(FIXTURE))
    assert FIXTURE.stat().st_size < 5e6
    d = ht_shards("forecasting_sample")
    sess = ort.InferenceSession(str(FIXTURE), providers=["CPUExecutionProvider"])
    for s in ShardDataset(d):
        traj, prob, man, lane = sess.run(None, contract_inputs(s))
        a, v = len(s["agent_features"]), len(s["lane_features"])
        assert traj.shape == (a, 6, 30, 2) and lane.shape == (a, v)
        np.testing.assert_allclose(prob.sum(1), 1.0, rtol=1e-5)
        np.testing.assert_allclose(man.sum(1), 1.0, rtol=1e-5)
        assert np.isfinite(traj).all() and lane.min() >= 0 and lane.max() <= 1
    out = tmp_path / "report"
    subprocess.run([BIN, "eval", "--scenes", str(d), "--model", str(FIXTURE), "--model", "cv", "--out", str(out)],
                   check=True, env=htkit_env())
    report = json.loads((out / "report.json").read_text())
    text = json.dumps(report)
    assert "ht_tiny" in text and (out / "agents.parquet").exists()


def test_export_cli_checks_parity_and_htkit_eval_and_leaves_no_profiles(tmp_path, ht_shards, monkeypatch, capsys):
    from scripts.ht.export import main as export_main

    d = ht_shards("forecasting_sample")
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "tiny.onnx"
    export_main(["--config", "tiny", "--scenes", str(d), "--out", str(out), "--parity-scenes", "2",
                 "--htkit", BIN, "--eval-out", str(tmp_path / "report")])
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith(f"wrote {out}") and "htkit eval accepted it" in last, last
    check_contract(onnx.load(out))
    assert (tmp_path / "report" / "report.md").exists()
    # neither onnxruntime (Python) nor htkit's ORT session may leave profiles behind
    assert not list(tmp_path.glob("onnxruntime_profile_*")) and not list(REPO.glob("onnxruntime_profile_*"))
