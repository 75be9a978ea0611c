"""Holistic Transformer (HT) reference implementation on htkit shards (issue 12).

Modules: manifest (the time base of a scene output), data (Dataset + collate over scene / label
shards), model (paper §3.2), losses (eqs. 26-31), train, export (ONNX in
schemas/model.contract.json).

Nothing here copies what the schemas say: the 16 relations (the contract's int64 [E, 2] inputs,
in its order) and the maneuver order are read from schemas/model.contract.json of this
repository, and the history / future steps from the manifest of the shards (manifest.TimeBase).
"""

import json
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCHEMAS = REPO / "schemas"
CONTRACT = json.loads((SCHEMAS / "model.contract.json").read_text())


def _relations(contract: dict) -> list[str]:
    """The edge-list inputs of the contract (int64 [E, 2]), in order; they must be the [2E]
    edge-list columns of the scene schema, in the same order."""
    names = [s["name"] for s in contract["inputs"] if s["dtype"] == "int64" and s["shape"] == ["E", "2"]]
    scene = json.loads((SCHEMAS / "scene.schema.json").read_text())
    columns = [c["name"] for c in scene["columns"] if c.get("shape") == "[2E]"]
    if not names or names != columns:
        raise RuntimeError(f"{SCHEMAS}: the model contract's edge inputs {names} are not the scene schema's "
                           f"edge-list columns {columns}")
    return names


RELATIONS = _relations(CONTRACT)
MANEUVERS = list(CONTRACT["maneuver_order"])
