"""HT ONNX export: the graph follows schemas/model.contract.json with dynamic A, V, E and the
time base's t_hst / t_fut, and agrees with PyTorch; the committed tests/fixtures/ht_tiny.onnx
(Argoverse 1: 20 / 30) follows the contract and htkit eval scores it; the time base goes from
the shards' manifest through training and the checkpoint into the exported graph."""

from ht_common import BIN, REPO, retimed_copy  # noqa: I001  (first: skips the module without torch)

import json
import subprocess

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from htkit.torch import ShardDataset, contract_inputs
from htkit.ht.export import export, htkit_env, parity
from htkit.ht.export import main as export_main
from htkit.layout import MODEL_METADATA
from htkit.shards import ManifestError
from htkit.ht.model import HT, make_config
from htkit.ht.train import load_model
from htkit.ht.train import main as train_main

CONTRACT = json.loads((REPO / "schemas" / "model.contract.json").read_text())
FIXTURE = REPO / "tests" / "fixtures" / "ht_tiny.onnx"
WOMD_FIXTURE = REPO / "tests" / "fixtures" / "ht_tiny_womd.onnx"
DTYPES = {"float32": onnx.TensorProto.FLOAT, "int64": onnx.TensorProto.INT64}


def check_contract(model, time_base, k=6):
    """The graph has the contract's names, dtypes and shapes, t_hst / t_fut those of time_base
    (as htkit eval resolves them) and K = k fixed, A, V and E dynamic."""
    sizes = {"t_hst": time_base.history_steps, "t_fut": time_base.future_steps, "K": k}
    for values, specs in [(model.graph.input, CONTRACT["inputs"]), (model.graph.output, CONTRACT["outputs"])]:
        assert [v.name for v in values] == [s["name"] for s in specs]
        for v, s in zip(values, specs, strict=True):
            assert v.type.tensor_type.elem_type == DTYPES[s["dtype"]], v.name
            dims = v.type.tensor_type.shape.dim
            assert len(dims) == len(s["shape"]), v.name
            for d, want in zip(dims, s["shape"], strict=True):
                if want.isdigit() or want in sizes:
                    assert d.dim_value == (int(want) if want.isdigit() else sizes[want]), (v.name, want)
                else:
                    assert d.dim_param and not d.dim_value, (v.name, want)   # dynamic A, V, E


def test_export_follows_the_contract_and_agrees_with_pytorch(tmp_path, ht_shards):
    d = ht_shards("forecasting_sample")
    ds = ShardDataset(d)
    scenes = list(ds)
    torch.manual_seed(0)
    tb = ds.time_base
    model = HT(make_config("tiny", d_model=16, heads=2, t_hist=tb.history_steps, t_fut=tb.future_steps)).eval()
    path = tmp_path / "ht.onnx"
    export(model, path, contract_inputs(scenes[0]))
    check_contract(onnx.load(path), tb)
    assert len({len(s["agent_features"]) for s in scenes}) > 1 and len({len(s["lane_features"]) for s in scenes}) > 1
    res = parity(model, path, scenes)              # 5 scenes + one with E = 0 for every relation
    assert res["scenes"] == 6
    assert max(res["max_abs_diff"].values()) < 1e-3, res


def test_committed_fixture_follows_the_contract_and_htkit_scores_it(tmp_path, ht_shards):
    d = ht_shards("forecasting_sample")
    ds = ShardDataset(d)
    check_contract(onnx.load(FIXTURE), ds.time_base)       # exported from Argoverse 1 shards: 20 / 30
    assert FIXTURE.stat().st_size < 5e6
    sess = ort.InferenceSession(str(FIXTURE), providers=["CPUExecutionProvider"])
    for s in ds:
        traj, prob, man, lane = sess.run(None, contract_inputs(s))
        a, v = len(s["agent_features"]), len(s["lane_features"])
        assert traj.shape == (a, 6, ds.time_base.future_steps, 2) and lane.shape == (a, v)
        np.testing.assert_allclose(prob.sum(1), 1.0, rtol=1e-5)
        np.testing.assert_allclose(man.sum(1), 1.0, rtol=1e-5)
        assert np.isfinite(traj).all() and lane.min() >= 0 and lane.max() <= 1
    out = tmp_path / "report"
    subprocess.run([BIN, "eval", "--scenes", str(d), "--model", str(FIXTURE), "--model", "cv", "--out", str(out)],
                   check=True, env=htkit_env())
    report = json.loads((out / "report.json").read_text())
    text = json.dumps(report)
    assert "ht_tiny" in text and (out / "agents.parquet").exists()


def test_committed_womd_fixture_follows_the_contract_at_eleven_eighty_and_names_womd(womd_shards):
    """tests/fixtures/ht_tiny_womd.onnx (python/README.md "WOMD"): exported from the shards of the
    two shared WOMD scenarios, its graph fixes t_hst 11, t_fut 80 and its metadata names womd and
    that time base (htkit eval refuses it on other shards by that name)."""
    ds = ShardDataset(womd_shards)
    assert (ds.dataset, ds.time_base.history_steps, ds.time_base.future_steps) == ("womd", 11, 80)
    model = onnx.load(WOMD_FIXTURE)
    check_contract(model, ds.time_base)
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta[MODEL_METADATA["dataset"]] == "womd", meta
    tb = json.loads(meta[MODEL_METADATA["time_base"]])
    assert (tb["history_steps"], tb["future_steps"]) == (11, 80), tb
    assert WOMD_FIXTURE.stat().st_size < 2e6
    sess = ort.InferenceSession(str(WOMD_FIXTURE), providers=["CPUExecutionProvider"])
    scenes = list(ds)
    assert len(scenes) == 2
    for s in scenes:
        traj, prob, man, lane = sess.run(None, contract_inputs(s))
        a, v = len(s["agent_features"]), len(s["lane_features"])
        assert traj.shape == (a, 6, 80, 2) and prob.shape == (a, 6) and lane.shape == (a, v)
        np.testing.assert_allclose(prob.sum(1), 1.0, rtol=1e-5)
        np.testing.assert_allclose(man.sum(1), 1.0, rtol=1e-5)
        assert np.isfinite(traj).all() and lane.min() >= 0 and lane.max() <= 1


def test_export_cli_checks_parity_and_htkit_eval_and_leaves_no_profiles(tmp_path, ht_shards, monkeypatch, capsys):
    d = ht_shards("forecasting_sample")
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "tiny.onnx"
    export_main(["--config", "tiny", "--scenes", str(d), "--out", str(out), "--parity-scenes", "2",
                 "--htkit", BIN, "--eval-out", str(tmp_path / "report")])
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith(f"wrote {out}") and "htkit eval accepted it" in last, last
    check_contract(onnx.load(out), ShardDataset(d).time_base)
    assert (tmp_path / "report" / "report.md").exists()
    # neither onnxruntime (Python) nor htkit's ORT session may leave profiles behind
    assert not list(tmp_path.glob("onnxruntime_profile_*")) and not list(REPO.glob("onnxruntime_profile_*"))


def test_the_eval_check_names_no_report_it_deletes(tmp_path, ht_shards, capfd):
    """Without --eval-out the check's report is in a temporary directory removed at once: its
    path was printed (by htkit eval) all the same."""
    d = ht_shards("forecasting_sample")
    out = tmp_path / "tiny.onnx"
    export_main(["--config", "tiny", "--scenes", str(d), "--out", str(out), "--parity-scenes", "2", "--htkit", BIN])
    captured = capfd.readouterr()
    assert "report in" not in captured.err and "/report" not in captured.out, captured
    last = captured.out.strip().splitlines()[-1]
    want = "htkit eval accepted it (5 agents scored; its report is not kept: --eval-out <dir> keeps it)"
    assert last.endswith(want), last


def test_the_time_base_flows_from_the_manifest_through_the_checkpoint_into_the_graph(tmp_path, ht_shards, capsys):
    """Shards of 50 history and 60 future steps (the sample, padded, with manifests that say so):
    train sizes the model from them, the checkpoint keeps them, export rebuilds that model and
    fixes t_hst = 50, t_fut = 60 in the graph; shards of another time base are refused."""
    d = ht_shards("forecasting_sample")
    d50 = retimed_copy(d, tmp_path / "scenes-50-60", 50, 60)
    run = tmp_path / "run"
    train_main(["--scenes", str(d50), "--out", str(run), "--workers", "0", "--batch-size", "2", "--limit", "2",
                "--epochs", "1"])
    state = torch.load(run / "last.pt", weights_only=False)
    assert (state["config"]["t_hist"], state["config"]["t_fut"]) == (50, 60)
    assert state["data"]["time_base"]["history_steps"] == 50 and state["data"]["time_base"]["future_steps"] == 60
    model, _ = load_model(run / "last.pt")
    assert (model.cfg.t_hist, model.cfg.t_fut) == (50, 60) and model.agent_enc.pe.pe.shape[0] == 50
    out = tmp_path / "ht-50-60.onnx"
    export_main(["--checkpoint", str(run / "last.pt"), "--out", str(out), "--parity-scenes", "2", "--no-eval"])
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith(f"wrote {out}")
    ds = ShardDataset(d50)
    check_contract(onnx.load(out), ds.time_base)
    s = next(iter(ds))
    traj, prob, _, lane = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"]).run(
        None, contract_inputs(s))
    a, v = len(s["agent_features"]), len(s["lane_features"])
    assert traj.shape == (a, 6, 60, 2) and prob.shape == (a, 6) and lane.shape == (a, v)
    with pytest.raises(ManifestError, match=r"the model has t_hist 50, t_fut 60; .*manifest\.json has t_hst 20, "
                                            r"t_fut 30 \(argoverse1\)"):
        export_main(["--checkpoint", str(run / "last.pt"), "--scenes", str(d), "--out", str(tmp_path / "x.onnx"),
                     "--no-eval"])
    with pytest.raises(ManifestError, match=r"--resume .*last\.pt: the model has t_hist 50, t_fut 60"):
        train_main(["--scenes", str(d), "--out", str(run), "--workers", "0", "--epochs", "2", "--resume"])
    with pytest.raises(ManifestError, match=r"--val-scenes .*: argoverse1, t_hst 20, t_fut 30; --scenes"):
        train_main(["--scenes", str(d50), "--val-scenes", str(d), "--out", str(tmp_path / "run2"), "--workers", "0"])
