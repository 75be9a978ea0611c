"""Writes an ONNX model in the htkit model contract with the cost of a Holistic-Transformer-sized
network but random weights: for measuring eval's time outside inference on a realistic model
(the 5 % target was set on the CV fixture, whose inference is nearly free).

Per scene: a LaneGCN-style lane encoder (d = 128, 4 blocks; each block a linear map per
relation of all 16 edge lists, gathered at v and scatter-added at u), an agent MLP over the
t_hst x 4 history, one agent-lane attention, and the contract's four heads. The inputs and the
relations are the contract's (make_onnx_fixtures); t_hst / t_fut default to Argoverse 1's 20 and
30 (make_onnx_fixtures.AV1_TIME_BASE), the time base of the shared sample it is timed on.

    .venv/bin/python scripts/make_cost_model.py OUT.onnx [D] [BLOCKS]
"""

import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from make_onnx_fixtures import RELATIONS, T_FUT, T_HIST, contract_inputs

K = 6


def cost_model(d=128, blocks=4, seed=0, t_hist=T_HIST, t_fut=T_FUT):
    horizon = t_fut
    rng = np.random.default_rng(seed)
    inits = []

    def w(name, *shape):
        inits.append(numpy_helper.from_array((rng.standard_normal(shape) / np.sqrt(shape[0])).astype(np.float32), name))
        return name

    def i64(name, values):
        inits.append(numpy_helper.from_array(np.asarray(values, dtype=np.int64), name))
        return name

    inputs = contract_inputs(t_hist)
    n = []
    n.append(helper.make_node("Concat", ["lane_features", "lane_positions"], ["lane_in"], axis=1))
    n.append(helper.make_node("MatMul", ["lane_in", w("w_lane_in", 8, d)], ["l0_pre"]))
    n.append(helper.make_node("Relu", ["l0_pre"], ["l0"]))
    i64("zero", [0])
    i64("one", [1])
    i64("two", [2])
    i64("ax1", [1])
    for r in RELATIONS:
        n.append(helper.make_node("Slice", [r, "zero", "one", "ax1"], [f"{r}_u2"]))
        n.append(helper.make_node("Slice", [r, "one", "two", "ax1"], [f"{r}_v2"]))
        n.append(helper.make_node("Squeeze", [f"{r}_v2", "ax1"], [f"{r}_v"]))
    h = "l0"
    for b in range(blocks):
        acc = f"b{b}_self"
        n.append(helper.make_node("MatMul", [h, w(f"w{b}_self", d, d)], [acc]))
        for r in RELATIONS:
            n.append(helper.make_node("MatMul", [h, w(f"w{b}_{r}", d, d)], [f"b{b}_{r}_h"]))
            n.append(helper.make_node("Gather", [f"b{b}_{r}_h", f"{r}_v"], [f"b{b}_{r}_g"], axis=0))
            n.append(helper.make_node("ScatterND", [acc, f"{r}_u2", f"b{b}_{r}_g"], [f"b{b}_{r}_acc"], reduction="add"))
            acc = f"b{b}_{r}_acc"
        n.append(helper.make_node("Relu", [acc], [f"b{b}_out_pre"]))
        n.append(helper.make_node("Add", [f"b{b}_out_pre", h], [f"b{b}_out"]))
        h = f"b{b}_out"
    i64("shape_a_flat", [-1, 4 * t_hist])
    n.append(helper.make_node("Reshape", ["agent_features", "shape_a_flat"], ["a_flat"]))
    n.append(helper.make_node("MatMul", ["a_flat", w("w_a1", 4 * t_hist, d)], ["a1_pre"]))
    n.append(helper.make_node("Relu", ["a1_pre"], ["a1"]))
    n.append(helper.make_node("MatMul", ["a1", w("w_a2", d, d)], ["a2_pre"]))
    n.append(helper.make_node("Relu", ["a2_pre"], ["agent_h"]))
    n.append(helper.make_node("Transpose", [h], ["lane_t"], perm=[1, 0]))
    n.append(helper.make_node("MatMul", ["agent_h", "lane_t"], ["scores"]))
    n.append(helper.make_node("Softmax", ["scores"], ["attn"], axis=1))
    n.append(helper.make_node("MatMul", ["attn", h], ["ctx_l"]))
    n.append(helper.make_node("Add", ["ctx_l", "agent_h"], ["ctx"]))
    n.append(helper.make_node("MatMul", ["ctx", w("w_traj", d, K * horizon * 2)], ["traj_flat"]))
    i64("shape_traj", [-1, K, horizon, 2])
    i64("shape_a112", [-1, 1, 1, 2])
    n.append(helper.make_node("Reshape", ["traj_flat", "shape_traj"], ["traj_rel"]))
    n.append(helper.make_node("Reshape", ["agent_positions", "shape_a112"], ["pos"]))
    n.append(helper.make_node("Add", ["traj_rel", "pos"], ["trajectories"]))
    n.append(helper.make_node("MatMul", ["ctx", w("w_prob", d, K)], ["prob_logits"]))
    n.append(helper.make_node("Softmax", ["prob_logits"], ["probabilities"], axis=1))
    n.append(helper.make_node("MatMul", ["ctx", w("w_man", d, 6)], ["man_logits"]))
    n.append(helper.make_node("Softmax", ["man_logits"], ["maneuver_probabilities"], axis=1))
    n.append(helper.make_node("Sigmoid", ["scores"], ["lane_probabilities"]))
    outputs = [
        helper.make_tensor_value_info("trajectories", TensorProto.FLOAT, ["A", K, horizon, 2]),
        helper.make_tensor_value_info("probabilities", TensorProto.FLOAT, ["A", K]),
        helper.make_tensor_value_info("maneuver_probabilities", TensorProto.FLOAT, ["A", 6]),
        helper.make_tensor_value_info("lane_probabilities", TensorProto.FLOAT, ["A", "V"]),
    ]
    graph = helper.make_graph(n, "htkit_cost_model", inputs, outputs, initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)],
                              producer_name="htkit scripts/make_cost_model.py")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


if __name__ == "__main__":
    d = int(sys.argv[2]) if len(sys.argv) > 2 else 128
    blocks = int(sys.argv[3]) if len(sys.argv) > 3 else 4
    onnx.save(cost_model(d, blocks), sys.argv[1])
    print(f"wrote {sys.argv[1]} (d = {d}, {blocks} blocks)")
