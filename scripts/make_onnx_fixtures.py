"""Writes the ONNX test fixtures of htkit eval (committed under tests/fixtures/).

cv_k6.onnx      follows the model contract (schemas/model.contract.json): the built-in `cv`
                predictor as an ONNX graph, so `htkit eval --model tests/fixtures/cv_k6.onnx`
                must give the same figures as `--model cv`.
bad_shape.onnx  the same, but `trajectories` is [A, 6, 30, 3]: htkit must refuse it clearly.
nan_outputs.onnx  the contract's shapes, but every trajectory is NaN: htkit must refuse to
                score it (a NaN trajectory would otherwise count as no miss).

    .venv/bin/python scripts/make_onnx_fixtures.py [OUT_DIR]

The inputs (names, dtypes, shapes, the 16 relations in order) are the contract's, read from
schemas/model.contract.json. The contract leaves the history / future steps (t_hst, t_fut) to
the shards' time base; these fixtures fix them to Argoverse 1's (AV1_TIME_BASE below), since
they are made for the Argoverse 1 sample the tests score them on. cv_model() takes others.
"""

import json
import sys
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

CONTRACT = json.loads((Path(__file__).resolve().parents[1] / "schemas" / "model.contract.json").read_text())
# The edge-list inputs: the contract's int64 [E, 2] inputs, in its order.
RELATIONS = [s["name"] for s in CONTRACT["inputs"] if s["dtype"] == "int64" and s["shape"] == ["E", "2"]]
# Argoverse 1's time base (its manifest.json `time_base`: 20 history steps, t = 0 included, and
# 30 future steps, 0.1 s apart): a default for these fixtures, which are made for the AV1 sample,
# not a size of htkit's (Argoverse 2 has 50 + 60).
AV1_TIME_BASE = {"history_steps": 20, "future_steps": 30}
T_HIST, T_FUT = AV1_TIME_BASE["history_steps"], AV1_TIME_BASE["future_steps"]
DTYPES = {"float32": TensorProto.FLOAT, "int64": TensorProto.INT64}
# Must match src/predict/baselines.rs.
CV_SCALES = np.array([1.0, 0.9, 1.1, 0.75, 1.25, 0.5], dtype=np.float32)
CV_PROBABILITIES = np.array([0.5, 0.1, 0.1, 0.1, 0.1, 0.1], dtype=np.float32)
LANE_RADIUS = np.float32(2.0)


def const(name, array):
    return helper.make_node("Constant", [], [name], value=numpy_helper.from_array(np.asarray(array), name=name))


def contract_inputs(t_hist=T_HIST):
    """The model contract's inputs (schemas/model.contract.json) with dynamic A, V and E (one
    E_<relation> per edge list) and t_hst = t_hist."""
    def dim(x, name):
        if x.isdigit():
            return int(x)
        return {"t_hst": t_hist, "E": f"E_{name}"}.get(x, x)

    return [helper.make_tensor_value_info(s["name"], DTYPES[s["dtype"]], [dim(x, s["name"]) for x in s["shape"]])
            for s in CONTRACT["inputs"]]


def cv_model(last_dim=2, nan=False, t_hist=T_HIST, t_fut=T_FUT):
    inputs = contract_inputs(t_hist)
    horizon = t_fut
    # c[k, t] = (t + 1) * scale[k] in float32, exactly as the Rust baseline computes it.
    steps = np.arange(1, horizon + 1, dtype=np.float32)
    c = (steps[None, :] * CV_SCALES[:, None]).astype(np.float32).reshape(1, 6, horizon, 1)
    nodes = [
        # the velocity: agent_features[:, t = 0 (step t_hist - 1), 0:2]
        const("starts", np.array([t_hist - 1, 0], dtype=np.int64)),
        const("ends", np.array([t_hist, 2], dtype=np.int64)),
        const("axes", np.array([1, 2], dtype=np.int64)),
        helper.make_node("Slice", ["agent_features", "starts", "ends", "axes"], ["v19"]),
        const("shape_a112", np.array([-1, 1, 1, 2], dtype=np.int64)),
        helper.make_node("Reshape", ["v19", "shape_a112"], ["v"]),
        helper.make_node("Reshape", ["agent_positions", "shape_a112"], ["p"]),
        const("c", c),
        helper.make_node("Mul", ["c", "v"], ["cv"]),
        helper.make_node("Add", ["p", "cv"], ["traj"]),
        # [A] for the per-agent constants.
        helper.make_node("Shape", ["agent_positions"], ["pos_shape"]),
        const("zero", np.array([0], dtype=np.int64)),
        const("one", np.array([1], dtype=np.int64)),
        helper.make_node("Slice", ["pos_shape", "zero", "one"], ["a"]),
        const("six", np.array([6], dtype=np.int64)),
        helper.make_node("Concat", ["a", "six"], ["a6"], axis=0),
        const("probs", CV_PROBABILITIES.reshape(1, 6)),
        helper.make_node("Expand", ["probs", "a6"], ["probabilities"]),
        const("onehot_i", np.array([[0, 0, 0, 0, 1, 0]], dtype=np.float32)),
        helper.make_node("Expand", ["onehot_i", "a6"], ["maneuver_probabilities"]),
        # Lane output: 1 where a lane midpoint comes within 2 m of mode 0.
        const("k0s", np.array([0], dtype=np.int64)),
        const("k0e", np.array([1], dtype=np.int64)),
        helper.make_node("Slice", ["traj", "k0s", "k0e", "one"], ["mode0"]),
        const("shape_a_t_1_2", np.array([-1, horizon, 1, 2], dtype=np.int64)),
        helper.make_node("Reshape", ["mode0", "shape_a_t_1_2"], ["m0"]),
        const("shape_11v2", np.array([1, 1, -1, 2], dtype=np.int64)),
        helper.make_node("Reshape", ["lane_positions", "shape_11v2"], ["lp"]),
        helper.make_node("Sub", ["m0", "lp"], ["d"]),
        helper.make_node("Mul", ["d", "d"], ["d2"]),
        const("ax3", np.array([3], dtype=np.int64)),
        helper.make_node("ReduceSum", ["d2", "ax3"], ["dist2"], keepdims=0),
        const("r2", np.array(LANE_RADIUS * LANE_RADIUS, dtype=np.float32)),
        helper.make_node("Less", ["dist2", "r2"], ["near"]),
        helper.make_node("Cast", ["near"], ["nearf"], to=TensorProto.FLOAT),
        helper.make_node("ReduceMax", ["nearf"], ["lane_probabilities"], axes=[1], keepdims=0),
    ]
    traj_out = "traj"
    if nan:
        nodes.append(const("nan", np.array(np.nan, dtype=np.float32)))
        nodes.append(helper.make_node("Mul", ["traj", "nan"], ["traj_nan"]))
        traj_out = "traj_nan"
    if last_dim != 2:
        nodes.append(helper.make_node("Concat", ["traj", "traj"], ["traj_wide"], axis=3))
        nodes.append(const("w_s", np.array([0], dtype=np.int64)))
        nodes.append(const("w_e", np.array([last_dim], dtype=np.int64)))
        nodes.append(const("w_a", np.array([3], dtype=np.int64)))
        nodes.append(helper.make_node("Slice", ["traj_wide", "w_s", "w_e", "w_a"], ["traj_bad"]))
        traj_out = "traj_bad"
    nodes.append(helper.make_node("Identity", [traj_out], ["trajectories"]))
    outputs = [
        helper.make_tensor_value_info("trajectories", TensorProto.FLOAT, ["A", 6, horizon, last_dim]),
        helper.make_tensor_value_info("probabilities", TensorProto.FLOAT, ["A", 6]),
        helper.make_tensor_value_info("maneuver_probabilities", TensorProto.FLOAT, ["A", 6]),
        helper.make_tensor_value_info("lane_probabilities", TensorProto.FLOAT, ["A", "V"]),
    ]
    graph = helper.make_graph(nodes, "htkit_cv_k6", inputs, outputs)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)],
                              producer_name="htkit scripts/make_onnx_fixtures.py")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def main():
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "tests" / "fixtures"
    out.mkdir(parents=True, exist_ok=True)
    onnx.save(cv_model(), out / "cv_k6.onnx")
    onnx.save(cv_model(last_dim=3), out / "bad_shape.onnx")
    onnx.save(cv_model(nan=True), out / "nan_outputs.onnx")
    print(f"wrote {out / 'cv_k6.onnx'}, {out / 'bad_shape.onnx'} and {out / 'nan_outputs.onnx'}")


if __name__ == "__main__":
    main()
