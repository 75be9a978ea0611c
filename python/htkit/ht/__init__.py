"""Holistic Transformer (HT) reference implementation on htkit shards. Needs PyTorch.

Modules: model (paper §3.2), losses (eqs. 26-31), train (`python -m htkit.ht.train`), export
(`python -m htkit.ht.export`: ONNX in the model contract), bench_data (the Dataset's
throughput). The data side is `htkit.torch` (Dataset + collate) over `htkit.shards`.

Nothing here copies what the schemas say: the 16 relations (the contract's int64 [E, 2] inputs,
in its order), the maneuver order and the feature widths of agent_features and lane_features
come from the package's schema files (`htkit.schema`),
and the history / future steps from the manifest of the shards (`htkit.shards.TimeBase`).
"""

from ..schema import AGENT_FEATURE_WIDTH, CONTRACT, LANE_FEATURE_WIDTH, MANEUVERS, RELATIONS

try:
    import torch  # noqa: F401  (every module of htkit.ht needs it: say what to install where it is missing)
except ModuleNotFoundError as _e:
    from .. import torch_missing
    raise torch_missing(__name__, _e) from None

__all__ = ["AGENT_FEATURE_WIDTH", "CONTRACT", "LANE_FEATURE_WIDTH", "MANEUVERS", "RELATIONS"]
