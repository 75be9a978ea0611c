"""The layouts htkit writes and the model contract it scores, as the installed htkit defines them.

The package carries `schemas/scene.schema.json`, `label.schema.json` and `model.contract.json`
of the repository it was built from (the files `htkit schema scene|label|model` prints, checked
against the Rust code by its tests), so nothing below is copied by hand. (It carries
`output_layout.json` too, the names of the output directories: `htkit.layout` reads it.)

- `RELATIONS`: the 16 lane-graph relations, the contract's int64 [E, 2] inputs in its order,
  checked at import to be the scene schema's [2E] edge-list columns in the same order;
- `MANEUVERS`: the maneuver class order (S N D F I U), the contract's `maneuver_order`, whose
  index is the label shards' `maneuver_code`;
- `SCENE_SCHEMA_VERSION`, `LABEL_SCHEMA_VERSION`: what `htkit.shards` accepts (`htkit.scene/3`).

The time base (history / future steps) is not here: it is the data's, read from each output's
manifest (`htkit.shards.TimeBase`).
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

_FILES = {"scene": "scene.schema.json", "label": "label.schema.json", "model": "model.contract.json",
          "layout": "output_layout.json"}


@cache
def load(kind: str) -> dict[str, Any]:
    """The bundled `schemas/<file>` of `kind` ("scene", "label", "model" or "layout": the output
    layout, read by `htkit.layout`), parsed."""
    if kind not in _FILES:
        raise ValueError(f"unknown schema {kind!r} (expected one of {', '.join(_FILES)})")
    text = resources.files("htkit").joinpath("schemas").joinpath(_FILES[kind]).read_text(encoding="utf-8")
    obj = json.loads(text)
    if not isinstance(obj, dict):
        raise RuntimeError(f"htkit/schemas/{_FILES[kind]}: not a JSON object")
    return obj


def columns(kind: str) -> list[dict[str, Any]]:
    """The column specs (name, type, shape, doc) of the scene or label schema, in file order."""
    return list(load(kind)["columns"])


def _relations(contract: dict[str, Any], scene: dict[str, Any]) -> list[str]:
    """The edge-list inputs of the contract (int64 [E, 2]), in order; they must be the [2E]
    edge-list columns of the scene schema, in the same order."""
    names = [str(s["name"]) for s in contract["inputs"] if s["dtype"] == "int64" and s["shape"] == ["E", "2"]]
    cols = [str(c["name"]) for c in scene["columns"] if c.get("shape") == "[2E]"]
    if not names or names != cols:
        raise RuntimeError(f"htkit/schemas: the model contract's edge inputs {names} are not the scene schema's "
                           f"edge-list columns {cols}")
    return names


def _input_width(contract: dict[str, Any], name: str) -> int:
    """The last (feature) dimension of the contract's input `name`, a fixed number."""
    spec = next((s for s in contract["inputs"] if s["name"] == name), None)
    if spec is None or not str(spec["shape"][-1]).isdigit():
        raise RuntimeError(f"htkit/schemas: the model contract has no input {name} with a fixed last dimension")
    return int(spec["shape"][-1])


CONTRACT: dict[str, Any] = load("model")
RELATIONS: list[str] = _relations(CONTRACT, load("scene"))
# Values per agent step (dx, dy, class, flag) and per lane vector (dx, dy, heading, turn, traf,
# intersect): the widths of the contract's agent_features and lane_features.
AGENT_FEATURE_WIDTH: int = _input_width(CONTRACT, "agent_features")
LANE_FEATURE_WIDTH: int = _input_width(CONTRACT, "lane_features")
MANEUVERS: list[str] = [str(m) for m in CONTRACT["maneuver_order"]]
SCENE_SCHEMA_VERSION: str = str(load("scene")["schema"])
LABEL_SCHEMA_VERSION: str = str(load("label")["schema"])
CONTRACT_VERSION: str = str(CONTRACT["contract"])
