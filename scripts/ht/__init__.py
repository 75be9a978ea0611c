"""Holistic Transformer (HT) reference implementation on htkit shards (issue 12).

Modules: data (Dataset + collate over scene / label shards), model (paper §3.2),
losses (eqs. 26-31), train, export (ONNX in schemas/model.contract.json).
"""

RELATIONS = ([f"pre_{k}" for k in range(1, 7)] + [f"suc_{k}" for k in range(1, 7)]
             + ["left", "right", "merge", "overlap"])
MANEUVERS = ["S", "N", "D", "F", "I", "U"]
T_HIST, T_FUT = 20, 30
