"""The ONNX fixtures follow the model contract and compute constant velocity; they are made for
Argoverse 1's time base (20 / 30 steps), and the scripts make them for another one as well."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort

REPO = Path(__file__).resolve().parents[2]
FIXTURES = REPO / "tests" / "fixtures"
CONTRACT = json.loads((REPO / "schemas" / "model.contract.json").read_text())


def toy_inputs(a=2, v=3, t_hist=20):
    feats = np.zeros((a, t_hist, 4), dtype=np.float32)
    feats[:, t_hist - 1, 0] = [1.0, 0.5]   # dx at t = 0
    feats[:, t_hist - 1, 1] = [0.0, -0.25]
    feats[:, :, 3] = 1.0
    inputs = {
        "agent_features": feats,
        "agent_positions": np.array([[0, 0], [10, 0]], dtype=np.float32),
        "lane_features": np.zeros((v, 6), dtype=np.float32),
        "lane_positions": np.array([[5, 1], [100, 100], [12, -1]], dtype=np.float32),
    }
    for spec in CONTRACT["inputs"][4:]:
        inputs[spec["name"]] = np.zeros((0, 2), dtype=np.int64)
    return inputs


def test_fixtures_are_what_the_script_writes(tmp_path):
    subprocess.run([sys.executable, str(REPO / "scripts" / "make_onnx_fixtures.py"), str(tmp_path)], check=True)
    for name in ["cv_k6.onnx", "bad_shape.onnx", "nan_outputs.onnx"]:
        assert (tmp_path / name).read_bytes() == (FIXTURES / name).read_bytes(), f"regenerate {name}"


def test_cv_fixture_follows_the_contract_and_extrapolates():
    model = onnx.load(FIXTURES / "cv_k6.onnx")
    assert [i.name for i in model.graph.input] == [s["name"] for s in CONTRACT["inputs"]]
    assert [o.name for o in model.graph.output] == [s["name"] for s in CONTRACT["outputs"]]
    sess = ort.InferenceSession(str(FIXTURES / "cv_k6.onnx"))
    traj, prob, man, lane = sess.run(None, toy_inputs())
    assert traj.shape == (2, 6, 30, 2) and prob.shape == (2, 6) and man.shape == (2, 6) and lane.shape == (2, 3)
    np.testing.assert_allclose(traj[0, 0, 29], [30.0, 0.0])
    np.testing.assert_allclose(traj[1, 0, 0], [10.5, -0.25])
    np.testing.assert_allclose(traj[0, 5, 29], [15.0, 0.0])        # the 0.5-speed mode
    np.testing.assert_allclose(prob[0], [0.5, 0.1, 0.1, 0.1, 0.1, 0.1], rtol=1e-6)
    assert man.argmax(axis=1).tolist() == [4, 4]                  # I
    assert lane.tolist() == [[1.0, 0.0, 1.0], [0.0, 0.0, 1.0]]       # (12, -1) is 1 m off agent 0's path


def test_bad_fixture_has_the_wrong_trajectory_shape():
    sess = ort.InferenceSession(str(FIXTURES / "bad_shape.onnx"))
    traj = sess.run(["trajectories"], toy_inputs())[0]
    assert traj.shape == (2, 6, 30, 3)


def test_nan_fixture_keeps_the_shapes_and_outputs_nan():
    sess = ort.InferenceSession(str(FIXTURES / "nan_outputs.onnx"))
    traj, prob, man, lane = sess.run(None, toy_inputs())
    assert traj.shape == (2, 6, 30, 2) and np.isnan(traj).all()
    assert np.isfinite(prob).all() and np.isfinite(lane).all()


def test_cost_model_follows_the_contract_and_uses_the_edges(tmp_path):
    sys.path.insert(0, str(REPO / "scripts"))
    from make_cost_model import cost_model

    path = tmp_path / "cost.onnx"
    onnx.save(cost_model(d=16, blocks=1), path)
    model = onnx.load(path)
    assert [i.name for i in model.graph.input] == [s["name"] for s in CONTRACT["inputs"]]
    assert [o.name for o in model.graph.output] == [s["name"] for s in CONTRACT["outputs"]]
    sess = ort.InferenceSession(str(path))
    inputs = toy_inputs()
    traj, prob, man, lane = sess.run(None, inputs)
    assert traj.shape == (2, 6, 30, 2) and lane.shape == (2, 3)
    np.testing.assert_allclose(prob.sum(axis=1), [1.0, 1.0], rtol=1e-5)
    np.testing.assert_allclose(man.sum(axis=1), [1.0, 1.0], rtol=1e-5)
    # An edge changes the lane encoding, hence the outputs: the relations are really used.
    inputs["pre_1"] = np.array([[0, 2]], dtype=np.int64)
    assert not np.allclose(sess.run(["lane_probabilities"], inputs)[0], lane)


def test_the_scripts_take_their_relations_from_the_contract_and_make_other_time_bases(tmp_path):
    sys.path.insert(0, str(REPO / "scripts"))
    from make_cost_model import cost_model
    from make_onnx_fixtures import AV1_TIME_BASE, RELATIONS, cv_model

    assert RELATIONS == [s["name"] for s in CONTRACT["inputs"][4:]] and len(RELATIONS) == 16
    assert AV1_TIME_BASE == {"history_steps": 20, "future_steps": 30}
    models = [("cv", cv_model(t_hist=50, t_fut=60)), ("cost", cost_model(d=16, blocks=1, t_hist=50, t_fut=60))]
    for name, model in models:
        path = tmp_path / f"{name}.onnx"
        onnx.save(model, path)
        dims = [d.dim_value for d in model.graph.input[0].type.tensor_type.shape.dim]
        assert dims[1:] == [50, 4], name
        traj = ort.InferenceSession(str(path)).run(["trajectories"], toy_inputs(t_hist=50))[0]
        assert traj.shape == (2, 6, 60, 2), name
        if name == "cv":
            np.testing.assert_allclose(traj[0, 0, 59], [60.0, 0.0])
