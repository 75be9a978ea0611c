"""The time base of htkit outputs, read from their `manifest.json` and shard metadata.

Every htkit output directory has a manifest.json with `kind` ("scenes": `htkit preprocess`,
"labels": `htkit label`), `dataset` (e.g. "argoverse1") and `time_base`
({"history_steps", "future_steps", "tick"}; Argoverse 1: 20 and 30 steps); every shard holds
the same in its key-value metadata (`htkit.dataset`, `htkit.time_base`). The history / future
steps are the model contract's t_hst / t_fut (schemas/model.contract.json, "time_base"); no
stage below these readers assumes a number of steps.

    tb = read_scene_manifest("/tmp/ht-data/val").time_base    # TimeBase(history_steps=20, ...)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

MANIFEST = "manifest.json"
MADE_BY = {"scenes": "htkit preprocess", "labels": "htkit label"}
AGAIN = {"scenes": "preprocess again", "labels": "label again"}
WHAT = {"scenes": "scene", "labels": "label"}


class ManifestError(ValueError):
    """An output directory htkit's Python side cannot use: not an output of the wanted kind, an
    older htkit's, or shards that disagree with their manifest."""


@dataclass(frozen=True)
class TimeBase:
    """Steps of history (t = 0 included; the contract's t_hst) and of future (t_fut), and the
    tick as htkit wrote it ({"kind": "by_rank", "nominal_seconds": 0.1} for Argoverse 1)."""

    history_steps: int
    future_steps: int
    tick: dict = field(default_factory=dict)

    @classmethod
    def from_json(cls, obj, where: str) -> TimeBase:
        if not isinstance(obj, dict):
            raise ManifestError(f"{where}: `time_base` is {obj!r}, not an object")
        steps = {}
        for k in ("history_steps", "future_steps"):
            v = obj.get(k)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ManifestError(f"{where}: `time_base.{k}` is {v!r}, not a positive number of steps")
            steps[k] = v
        return cls(steps["history_steps"], steps["future_steps"], dict(obj.get("tick") or {}))

    def to_json(self) -> dict:
        return {"history_steps": self.history_steps, "future_steps": self.future_steps, "tick": dict(self.tick)}

    def __str__(self) -> str:
        return f"t_hst {self.history_steps}, t_fut {self.future_steps}"


def differing(a: TimeBase, b: TimeBase) -> tuple[str, str]:
    """Two time bases as a message shows them: the steps, and the ticks where only they differ."""
    if str(a) != str(b):
        return str(a), str(b)
    return (f"{a}, tick {json.dumps(a.tick, separators=(',', ':'))}",
            f"{b}, tick {json.dumps(b.tick, separators=(',', ':'))}")


@dataclass(frozen=True)
class OutputManifest:
    """What the Python side reads of an output's manifest.json."""

    path: Path
    kind: str
    dataset: str
    time_base: TimeBase
    raw: dict = field(repr=False, compare=False, default_factory=dict)


def read_manifest(directory: str | Path, kind: str) -> OutputManifest:
    """The manifest of the `kind` ("scenes" or "labels") output `directory`; a directory that is
    not such an output, or one written by an htkit older than the time base, is refused by name."""
    directory = Path(directory)
    path = directory / MANIFEST
    what, made_by = WHAT[kind], MADE_BY[kind]
    if not directory.is_dir():
        raise ManifestError(f"{directory}: no such directory (expected a {what} output, made by {made_by})")
    if not path.is_file():
        raise ManifestError(f"{directory}: not a {what} output: no {MANIFEST} (make it with {made_by})")
    try:
        m = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ManifestError(f"{path}: unreadable manifest ({e})") from None
    if not isinstance(m, dict):
        raise ManifestError(f"{path}: unreadable manifest (not a JSON object)")
    got = m.get("kind")
    if got is None:
        raise ManifestError(f"{path}: no `kind`: written by an older htkit; {AGAIN[kind]} with this one")
    if got != kind:
        other = f"a {WHAT[got]} output (made by {MADE_BY[got]})" if got in WHAT else f"an output of kind {got!r}"
        raise ManifestError(f"{path}: {other}, not a {what} output (made by {made_by})")
    if "time_base" not in m:
        raise ManifestError(f"{path}: no `time_base`: written by an older htkit; {AGAIN[kind]} with this one")
    return OutputManifest(path, kind, str(m.get("dataset", "")), TimeBase.from_json(m["time_base"], str(path)), m)


def read_scene_manifest(directory: str | Path) -> OutputManifest:
    return read_manifest(directory, "scenes")


def read_label_manifest(directory: str | Path) -> OutputManifest:
    return read_manifest(directory, "labels")


def check_shard_metadata(shard: Path, key_value: dict | None, manifest: OutputManifest):
    """A shard's `htkit.dataset` / `htkit.time_base` metadata must be its manifest's."""
    kv = key_value or {}
    raw = kv.get(b"htkit.time_base")
    if raw is None:
        raise ManifestError(f"{shard}: no htkit.time_base in its metadata: written by an older htkit; "
                            f"{AGAIN[manifest.kind]} with this one")
    try:
        obj = json.loads(raw)
    except ValueError as e:
        raise ManifestError(f"{shard}: unreadable htkit.time_base metadata ({e})") from None
    tb = TimeBase.from_json(obj, f"{shard} (metadata htkit.time_base)")
    if tb != manifest.time_base:
        mine, theirs = differing(tb, manifest.time_base)
        raise ManifestError(f"{shard}: time base {mine} in its metadata, {manifest.path} says {theirs}: "
                            f"the shard and its manifest disagree; {AGAIN[manifest.kind]}")
    dataset = kv.get(b"htkit.dataset", b"").decode()
    if dataset != manifest.dataset:
        raise ManifestError(f"{shard}: dataset {dataset!r} in its metadata, {manifest.path} says "
                            f"{manifest.dataset!r}: the shard and its manifest disagree; {AGAIN[manifest.kind]}")
