"""Reading htkit's output directories from Python: through their manifest, every shard checked.

An output of `htkit preprocess` (scene shards) or `htkit label` (label shards) is opened through
its `manifest.json`, which names the shards and holds what they mean: the dataset, the time
base (history / future steps, tick), the schema version. Before a byte of a shard is decoded,
its size and CRC-32 are checked against the digest its report (`<shard>.report.json`) recorded
when htkit wrote it, and its run identity against the manifest's, as every Rust reader does
(docs/reference.md §1.2); a flipped bit, a cut copy or a shard from another run is refused with
the file named. A directory written by an htkit of another schema version is refused by name.

    from htkit.shards import open_scenes
    out = open_scenes("out/numbered_1_to_200")        # labels: <dir>/labels when it exists
    out.dataset, out.time_base                          # "argoverse1", TimeBase(20, 30, ...)
    for scene in out.scenes(labels=True):               # dicts of numpy arrays, one per scene
        scene["agent_features"]                         # [A, t_hst, 4] float32
        scene["pre_1"]                                  # [E, 2] int32 edges (u, v)
        scene["labels"]["maneuver"]                     # the label rows of the scene

Columns are decoded by their schema (`htkit.schema`): nested list columns are flattened by
pyarrow into flat numpy buffers and cut per scene with the list offsets (no Python object per
element), and every inner length is checked against the schema's shape with the manifest's
time base (a clear error names the shard otherwise).

Every name of an output (the manifest's file name and keys, the shard and report file names,
the footer's metadata keys, each kind's identity keys and the command that makes it) is the
output layout's (`htkit.layout`, schemas/output_layout.json), which the Rust tests check
against the writers.
"""

from __future__ import annotations

import builtins
import contextlib
import json
import os
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from . import schema as _schema
from .layout import DEFAULT_LABELS, KINDS, LABEL_SUMMARY, MANIFEST, SHARD_METADATA, Kind, format_name, name_pattern
from .schema import MANEUVERS, RELATIONS, SCENE_SCHEMA_VERSION

__all__ = [
    "MANIFEST", "DigestError", "Digest", "LabelCounts", "LabelIndex", "LabelOutput", "ManifestError",
    "OutputManifest", "SceneOutput", "Shard", "ShardDataError", "ShardShapeError", "TimeBase", "decode_row_group",
    "open_labels",
    "open_scenes", "read_label_counts", "read_label_manifest", "read_manifest", "read_scene_manifest",
]

SCENES, LABELS = KINDS["scenes"], KINDS["labels"]
MADE_BY = {k.name: k.made_by for k in KINDS.values()}
AGAIN = {k.name: k.again for k in KINDS.values()}
WHAT = {k.name: k.what for k in KINDS.values()}
SCHEMA_VERSION = {k.name: k.schema for k in KINDS.values()}
# The footer keys read here, by role (`htkit.schema`, `htkit.dataset`, ...).
SCHEMA_KEY, DATASET_KEY, TIME_BASE_KEY, RUN_IDENTITY_KEY = (
    SHARD_METADATA[r].encode() for r in ("schema", "dataset", "time_base", "run_identity"))
# The manifest keys read here: the layout must list them for the kind.
_READS = {"scenes": ("kind", "schema", "htkit_version", "dataset", "time_base", "shards"),
          "labels": ("kind", "schema", "htkit_version", "dataset", "time_base", "scenes_identity_sha256", "shards")}
for _kind, _keys in _READS.items():
    if _kind not in KINDS or [k for k in _keys if k not in KINDS[_kind].manifest_keys]:
        raise RuntimeError(f"htkit/schemas/output_layout.json: the {_kind} manifest does not list the keys "
                           f"{list(_keys)} htkit.shards reads")

Json = dict[str, Any]


class ManifestError(ValueError):
    """An output directory htkit's Python side cannot use: not an output of the wanted kind, an
    older htkit's or another schema version's, or shards that disagree with their manifest."""


class DigestError(ManifestError):
    """A shard that is not the file htkit wrote: its size or CRC-32 differs from its report's."""


class ShardShapeError(ManifestError):
    """A shard's arrays do not have the shapes of its schema with its manifest's time base."""


class ShardDataError(ManifestError):
    """A shard whose bytes are those of its digest but whose data htkit did not write: pyarrow
    cannot decode it, or a float column holds a value that is not finite or beyond the column's
    bound (`max_abs` of the scene schema: what the readers let in, docs/reference.md §2.6)."""


@dataclass(frozen=True)
class TimeBase:
    """Steps of history (t = 0 included; the contract's t_hst) and of future (t_fut), and the
    tick as htkit wrote it ({"kind": "by_rank", "nominal_seconds": 0.1} for Argoverse 1)."""

    history_steps: int
    future_steps: int
    tick: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_json(cls, obj: object, where: str) -> TimeBase:
        if not isinstance(obj, dict):
            raise ManifestError(f"{where}: `time_base` is {obj!r}, not an object")
        steps = {}
        for k in ("history_steps", "future_steps"):
            v = obj.get(k)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ManifestError(f"{where}: `time_base.{k}` is {v!r}, not a positive number of steps")
            steps[k] = v
        return cls(steps["history_steps"], steps["future_steps"], dict(obj.get("tick") or {}))

    def to_json(self) -> Json:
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
class Digest:
    """What a shard file was when htkit wrote it (its report's `digest`)."""

    bytes: int
    crc32: str

    @classmethod
    def of(cls, data: builtins.bytes | memoryview) -> Digest:
        return cls(len(data), f"{zlib.crc32(data):08x}")

    def __str__(self) -> str:
        return f"{self.bytes} bytes, CRC-32 {self.crc32}"


@dataclass(frozen=True)
class OutputManifest:
    """What the Python side reads of an output's manifest.json."""

    path: Path
    kind: str
    dataset: str
    time_base: TimeBase
    schema: str = ""
    htkit_version: str = ""
    raw: Json = field(repr=False, compare=False, default_factory=dict)

    @property
    def directory(self) -> Path:
        return self.path.parent


def read_manifest(directory: str | os.PathLike[str], kind: str) -> OutputManifest:
    """The manifest of the `kind` ("scenes" or "labels") output `directory`; a directory that is
    not such an output, one written by an htkit older than the time base, or one of another
    schema version than this package reads, is refused by name."""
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
    version = m.get("schema")
    if version != SCHEMA_VERSION[kind]:
        by = f" by htkit {m['htkit_version']}" if m.get("htkit_version") else ""
        raise ManifestError(f"{path}: schema {version!r} (written{by}), this htkit package reads "
                            f"{SCHEMA_VERSION[kind]}: {AGAIN[kind]} with the htkit of this package, or install the "
                            f"htkit that wrote it")
    if "time_base" not in m:
        raise ManifestError(f"{path}: no `time_base`: written by an older htkit; {AGAIN[kind]} with this one")
    return OutputManifest(path, kind, str(m.get("dataset", "")), TimeBase.from_json(m["time_base"], str(path)),
                          str(version), str(m.get("htkit_version", "")), m)


def read_scene_manifest(directory: str | os.PathLike[str]) -> OutputManifest:
    return read_manifest(directory, "scenes")


def read_label_manifest(directory: str | os.PathLike[str]) -> OutputManifest:
    return read_manifest(directory, "labels")


def check_shard_metadata(shard: Path, key_value: Mapping[bytes, bytes] | None, manifest: OutputManifest) -> None:
    """A shard's schema, dataset and time base metadata (`htkit.schema`, `htkit.dataset`,
    `htkit.time_base`) must be its manifest's."""
    kv = key_value or {}
    version = kv.get(SCHEMA_KEY, b"").decode()
    if version != manifest.schema:
        raise ManifestError(f"{shard}: schema {version!r} in its metadata, {manifest.path} says {manifest.schema!r}: "
                            f"the shard and its manifest disagree; {AGAIN[manifest.kind]}")
    raw = kv.get(TIME_BASE_KEY)
    if raw is None:
        raise ManifestError(f"{shard}: no {TIME_BASE_KEY.decode()} in its metadata: written by an older htkit; "
                            f"{AGAIN[manifest.kind]} with this one")
    try:
        obj = json.loads(raw)
    except ValueError as e:
        raise ManifestError(f"{shard}: unreadable {TIME_BASE_KEY.decode()} metadata ({e})") from None
    tb = TimeBase.from_json(obj, f"{shard} (metadata {TIME_BASE_KEY.decode()})")
    if tb != manifest.time_base:
        mine, theirs = differing(tb, manifest.time_base)
        raise ManifestError(f"{shard}: time base {mine} in its metadata, {manifest.path} says {theirs}: "
                            f"the shard and its manifest disagree; {AGAIN[manifest.kind]}")
    dataset = kv.get(DATASET_KEY, b"").decode()
    if dataset != manifest.dataset:
        raise ManifestError(f"{shard}: dataset {dataset!r} in its metadata, {manifest.path} says "
                            f"{manifest.dataset!r}: the shard and its manifest disagree; {AGAIN[manifest.kind]}")


def kind_of_shard(shard: str) -> Kind:
    """The output kind whose shard file name `shard` is."""
    for kind in KINDS.values():
        if kind.shard_number(shard) is not None:
            return kind
    raise ValueError(f"{shard}: not an htkit shard name ({', '.join(k.shard for k in KINDS.values())})")


def report_name(shard: str) -> str:
    """`scenes-00003.parquet` -> `scenes-00003.report.json` (the shard's report)."""
    return kind_of_shard(shard).report_name(shard)


def label_name(scene_shard: str) -> str:
    """The label shard of a scene shard, of the same number: `scenes-00003.parquet` -> `labels-00003.parquet`."""
    number = SCENES.shard_number(scene_shard)
    if number is None:
        raise ValueError(f"{scene_shard}: not a scene shard name ({SCENES.shard})")
    return LABELS.shard_name(number)


# Shards verified in this process: path -> (size, mtime_ns, inode) when their digest matched.
# A DataLoader worker checks each shard once, then reads its row groups from the file while the
# file is the same one (same size, modification time, inode).
_VERIFIED: dict[str, tuple[int, int, int]] = {}


def _stat_key(path: Path) -> tuple[int, int, int]:
    st = os.stat(path)
    return st.st_size, st.st_mtime_ns, st.st_ino


class Shard:
    """One shard of an output: its file, its report, the digest and run identity it recorded."""

    def __init__(self, output: OutputManifest, file: str):
        self.manifest = output
        self.file = file
        self.path = output.directory / file
        self.report_path = output.directory / KINDS[output.kind].report_name(file)
        if not self.path.is_file():
            raise ManifestError(f"{self.path}: shard missing (its job not finished for it?); "
                                f"{output.path} lists it")
        try:
            report = json.loads(self.report_path.read_text())
        except (OSError, ValueError) as e:
            raise ManifestError(f"{self.path}: its report {self.report_path.name} is unreadable ({e})") from None
        self.report: Json = report
        d = report.get("digest")
        if not isinstance(d, dict) or not isinstance(d.get("bytes"), int) or not isinstance(d.get("crc32"), str):
            raise ManifestError(f"{self.report_path}: no shard digest (`digest`: bytes and crc32); it was written by "
                                f"an older htkit: run the job again into a new output")
        self.digest = Digest(int(d["bytes"]), str(d["crc32"]))
        self.run_identity = self._check_run_identity(report.get("run_identity"))

    def _check_run_identity(self, found: object) -> str:
        """The report's run identity must be this output's: the manifest's identity keys."""
        if not isinstance(found, dict) or not isinstance(found.get("identity"), dict):
            raise ManifestError(f"{self.path}: its report records no run identity: written by an older htkit or "
                                f"another tool; make this output again with this htkit "
                                f"(`{MADE_BY[self.manifest.kind]}` into a new --out)")
        # the identity keys of the kind, as the manifest gives them (a label output's `data`: its
        # dataset and time base)
        mine = KINDS[self.manifest.kind].identity(self.manifest.raw)
        theirs = found["identity"]
        differs = [k for k in [*mine, *(k for k in theirs if k not in mine)] if mine.get(k) != theirs.get(k)]
        if found.get("kind") != self.manifest.kind or differs:
            what = ", ".join(f"{k} differs" for k in differs) or f"kind {found.get('kind')!r}"
            raise ManifestError(f"{self.path}: written by another run ({what}): its report's run identity is not "
                                f"{self.manifest.path}'s; remove it and its report and rerun "
                                f"`{MADE_BY[self.manifest.kind]}`")
        return str(found.get("sha256", ""))

    def read_verified(self) -> bytes:
        """The whole file, checked against its digest (size first, then CRC-32)."""
        data = self.path.read_bytes()
        have = Digest.of(data)
        if have.bytes != self.digest.bytes:
            raise DigestError(f"{self.path}: {have.bytes} bytes, its report says {self.digest.bytes}: the shard is "
                              f"not the file htkit wrote (truncated or replaced); remove it and its report and run "
                              f"the job that wrote it again (it redoes only the missing shards)")
        if have.crc32 != self.digest.crc32:
            raise DigestError(f"{self.path}: checksum mismatch (CRC-32 {have.crc32}, its report says "
                              f"{self.digest.crc32}): the file changed after htkit wrote it (a disk or copy error); "
                              f"remove it and its report and run the job that wrote it again (it redoes only the "
                              f"missing shards)")
        return data

    def verify(self) -> None:
        """Checks the file against its digest now (whatever this process checked before)."""
        self.read_verified()
        _VERIFIED[str(self.path)] = _stat_key(self.path)

    def open(self) -> pq.ParquetFile:
        """The shard as a ParquetFile, checked: the first time in this process (or after the file
        changed) it is read whole and checked against its digest, and decoded from those bytes;
        then its footer's schema version, dataset, time base and run identity are checked."""
        key = str(self.path)
        with self.decoding("its footer"):
            if _VERIFIED.get(key) == _stat_key(self.path):
                f = pq.ParquetFile(self.path)
            else:
                data = self.read_verified()
                _VERIFIED[key] = _stat_key(self.path)
                f = pq.ParquetFile(pa.BufferReader(data))
        self.check_footer(f.metadata.metadata)
        return f

    @contextlib.contextmanager
    def opened(self) -> Iterator[pq.ParquetFile]:
        """The shard opened ([`open`]) for the block and closed after it, whatever happens: no
        pyarrow reader outlives its use, not even one an exception's traceback holds (a process
        that kept a decode error to its exit aborted there once, rc 134, as in apache/arrow#34314:
        a Parquet reader still alive at interpreter teardown)."""
        f = self.open()
        try:
            yield f
        finally:
            f.close()

    @contextlib.contextmanager
    def decoding(self, what: str) -> Iterator[None]:
        """pyarrow's errors while decoding `what` of this shard, as a ShardDataError naming the file."""
        try:
            yield
        except (pa.ArrowException, OSError) as e:
            raise ShardDataError(f"{self.path}: {what} cannot be decoded ({type(e).__name__}: {e}): the shard is not "
                                 f"the file htkit wrote; remove it and its report and run "
                                 f"`{MADE_BY[self.manifest.kind]}` again (it redoes only the missing shards)") from None

    def read_row_group(self, f: pq.ParquetFile, rg: int, columns: Sequence[str] | None = None) -> pa.Table:
        """Row group `rg` of the opened shard `f`, pyarrow's errors naming the file."""
        with self.decoding(f"row group {rg}"):
            return f.read_row_group(rg, columns=list(columns) if columns is not None else None)

    def metadata(self) -> pq.FileMetaData:
        """The shard's footer (not its data, which is checked where it is read), pyarrow's
        errors naming the file."""
        with self.decoding("its footer"), pq.ParquetFile(self.path) as f:
            return f.metadata

    def check_footer(self, key_value: Mapping[bytes, bytes] | None) -> None:
        """The footer's key-value metadata: schema version, dataset and time base as the manifest
        says, and the run identity its report records."""
        check_shard_metadata(self.path, key_value, self.manifest)
        found = (key_value or {}).get(RUN_IDENTITY_KEY, b"").decode()
        if found != self.run_identity:
            raise ManifestError(f"{self.path}: run identity {found[:12] or 'none'} in its Parquet metadata, its report "
                                f"says {self.run_identity[:12]}: written by another run; remove it and its report and "
                                f"rerun `{MADE_BY[self.manifest.kind]}`")

    def __repr__(self) -> str:
        return f"Shard({str(self.path)!r})"


# --- decoding columns by their schema ---------------------------------------------------------

_NUMPY = {"float32": np.float32, "float64": np.float64, "int8": np.int8, "int32": np.int32, "int64": np.int64,
          "bool": np.bool_}


@dataclass(frozen=True)
class ColumnShape:
    """A column's shape as its schema gives it, e.g. `[A, t_hst, 4]`: the per-row length (A),
    then the fixed inner lengths, resolved with a time base where they are steps."""

    name: str
    depth: int                  # list levels (0: a scalar per row)
    per_row: str                # the per-row dim as written: A (agents), V (vectors), T, 2E, ...
    leaf: str                   # the leaf type: float32, string, ...
    inner: tuple[str, ...]      # the fixed inner dims, as written
    pairs: bool                 # [2E]: flat (u, v) pairs, read as [E, 2]
    max_abs: float | None = None  # a float column's bound: every value finite and within ±max_abs
    nan: bool = False             # NaN is a value of the column ("not measured"), besides the bounded ones

    @classmethod
    def of(cls, spec: Mapping[str, Any]) -> ColumnShape:
        t = str(spec["type"])
        depth = t.count("list<")
        leaf = t[5 * depth:len(t) - depth]
        shape = str(spec.get("shape") or "").split(" or ")[0].strip()
        dims = tuple(d.strip() for d in shape.strip("[]").split(",")) if shape else ()
        if depth and len(dims) != depth:
            raise RuntimeError(f"htkit/schemas: column {spec['name']} has type {t} and shape {shape!r}")
        bound = spec.get("max_abs")
        return cls(str(spec["name"]), depth, dims[0] if dims else "", leaf, dims[1:], dims[:1] == ("2E",),
                   float(bound) if bound is not None else None, bool(spec.get("nan", False)))

    def sizes(self, time_base: TimeBase) -> list[int]:
        steps = {"t_hst": time_base.history_steps, "t_fut": time_base.future_steps,
                 "t_hst + t_fut": time_base.history_steps + time_base.future_steps}
        out = []
        for d in self.inner:
            if d.isdigit():
                out.append(int(d))
            elif d in steps:
                out.append(steps[d])
            else:
                raise RuntimeError(f"htkit/schemas: column {self.name}: unknown dimension {d!r}")
        return out

    def unit(self, level: int) -> str:
        """What the lists of `level` hold, for messages: "steps per agent", "values per step"."""
        if self.inner[level].startswith("t_"):
            return "steps per agent"
        above = "step" if level and self.inner[level - 1].startswith("t_") else \
            {"A": "agent", "V": "vector"}.get(self.per_row, "item") if level == 0 else "item"
        return f"values per {above}"

    def why(self, dim: str, time_base: TimeBase) -> str:
        if dim == "t_hst":
            return f" (history_steps of the time base, {time_base})"
        if dim == "t_fut":
            return f" (future_steps of the time base, {time_base})"
        return ""


def _shapes(kind: str) -> dict[str, ColumnShape]:
    return {c["name"]: ColumnShape.of(c) for c in _schema.columns(kind)}


SCENE_SHAPES = _shapes("scene")
LABEL_SHAPES = _shapes("label")


def _column(table: pa.Table, name: str) -> pa.Array:
    col = table.column(name)
    return col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col


def flat_column(table: pa.Table, shape: ColumnShape, time_base: TimeBase,
                dtype: npt.DTypeLike | None = None) -> tuple[npt.NDArray[np.int64] | None, np.ndarray]:
    """Per-row offsets (from 0, in items; None for a scalar column) and the values of a column,
    flattened and reshaped to [items, *inner] (edge lists: [E, 2], offsets in edges), every inner
    length checked."""
    arr = _column(table, shape.name)
    if shape.depth == 0:
        scalars = arr.to_numpy(zero_copy_only=False)
        _check_bounded(table, shape, scalars, None, 1)
        return None, scalars
    offsets = arr.offsets.to_numpy().astype(np.int64)
    offsets = offsets - offsets[0]
    sizes = shape.sizes(time_base)
    vals = arr
    for level in range(shape.depth):
        vals = vals.flatten()
        if level < len(sizes) and len(vals):
            want = sizes[level]
            lengths = pc.list_value_length(vals).to_numpy(zero_copy_only=False)
            bad = lengths != want
            if bad.any():
                got = sorted({int(x) for x in lengths[bad] if x == x})   # (NaN: a null list)
                raise ShardShapeError(f"{shape.name} has {'/'.join(map(str, got)) if got else 'null'} "
                                      f"{shape.unit(level)} "
                                      f"where {want} are expected{shape.why(shape.inner[level], time_base)}")
    values = vals.to_numpy(zero_copy_only=False)
    _check_bounded(table, shape, values, offsets, int(np.prod(sizes)) if sizes else 1)
    if shape.leaf == "bool":
        values = np.asarray(values, dtype=bool)
    if dtype is not None:
        values = values.astype(dtype, copy=False)
    if shape.pairs:
        if (offsets % 2).any():
            raise ShardShapeError(f"{shape.name} has an odd number of values in a row: not (u, v) pairs")
        offsets //= 2
        values = values.reshape(-1, 2)
    elif sizes:
        values = values.reshape(-1, *sizes)
    return offsets, values


def _check_bounded(table: pa.Table, shape: ColumnShape, values: np.ndarray, offsets: npt.NDArray[np.int64] | None,
                   per_item: int) -> None:
    """Every value of a bounded float column finite and within ±max_abs (ShardDataError naming the
    column, the scene and the value otherwise): what htkit writes. A shard changed behind a
    matching digest held a future of 5.5e35 m."""
    if shape.max_abs is None or not len(values):
        return
    within = np.abs(values) <= shape.max_abs        # False for NaN
    if shape.nan:
        within |= np.isnan(values)
    if within.all():
        return
    j = int(np.argmin(within))
    item = j // per_item
    row = item if offsets is None else int(np.searchsorted(offsets, item, side="right")) - 1
    scene = ""
    if "scene_id" in table.column_names:
        scene = f" of scene {table.column('scene_id')[row].as_py()}"
    unit = {"A": "agent", "V": "vector"}.get(shape.per_row, "item")
    at = "" if offsets is None else f" ({unit} {item - offsets[row]})"
    nan = " or NaN (not measured)" if shape.nan else ""
    raise ShardDataError(f"{shape.name}{scene}{at} holds {float(values[j]):g}, expected a finite value within "
                         f"±{shape.max_abs:g}{nan}: not what htkit writes (the shard changed behind its digest, or "
                         f"another writer made it)")


def decode_row_group(table: pa.Table, time_base: TimeBase, columns: Sequence[str] | None = None,
                     dtypes: Mapping[str, npt.DTypeLike] | None = None) -> list[dict[str, Any]]:
    """One dict per scene (row) of a scene row group: each column's value of that scene, a
    numpy array shaped as the schema says ([A, t_hst, 4], [E, 2], ...) or a scalar.
    dtypes: a numpy dtype to convert a column's values to (once, for the whole row group)."""
    names = list(columns) if columns is not None else table.column_names
    dtypes = dtypes or {}
    cols = [(n, *flat_column(table, SCENE_SHAPES[n], time_base, dtypes.get(n))) for n in names]
    out: list[dict[str, Any]] = []
    for i in range(table.num_rows):
        s: dict[str, Any] = {}
        for n, off, val in cols:
            s[n] = val[i] if off is None else val[off[i]:off[i + 1]]
        out.append(s)
    return out


class LabelIndex:
    """The rows of one label shard, found by scene_id (rows: scene order, then agent order)."""

    def __init__(self, table: pa.Table, time_base: TimeBase):
        self.columns: dict[str, tuple[npt.NDArray[np.int64] | None, np.ndarray]] = {
            n: flat_column(table, LABEL_SHAPES[n], time_base) for n in table.column_names}
        ids = self.columns["scene_id"][1]
        self.agent_index = self.columns["agent_index"][1] if "agent_index" in self.columns else None
        self._lanes64: np.ndarray | None = None
        self.rows: dict[str, tuple[int, int]] = {}
        start = 0
        for i in range(1, len(ids) + 1):
            if i == len(ids) or ids[i] != ids[start]:
                self.rows[str(ids[start])] = (start, i)
                start = i

    def table(self, scene_id: str) -> dict[str, Any]:
        """The label rows of a scene, column by column (list columns as a list of arrays)."""
        lo, hi = self.rows.get(scene_id, (0, 0))
        out: dict[str, Any] = {}
        for n, (off, val) in self.columns.items():
            if off is None:
                out[n] = val[lo:hi]
            else:
                out[n] = [val[off[r]:off[r + 1]] for r in range(lo, hi)]
        return out

    def per_agent(self, scene_id: str, num_agents: int) -> tuple[npt.NDArray[np.int64], list[np.ndarray]]:
        """maneuver_code [A] (-1 where an agent has no row) and the positive lane vectors of each agent."""
        maneuver = np.full(num_agents, -1, dtype=np.int64)
        positives = [np.zeros(0, dtype=np.int64) for _ in range(num_agents)]
        if scene_id not in self.rows or self.agent_index is None:
            return maneuver, positives
        codes = self.columns["maneuver_code"][1]
        off, lanes = self.columns["lane_positive"]
        assert off is not None
        if self._lanes64 is None:            # int64 once per label shard, not once per agent
            self._lanes64 = lanes.astype(np.int64)
        lanes = self._lanes64
        lo, hi = self.rows[scene_id]
        for r in range(lo, hi):
            a = int(self.agent_index[r])
            if 0 <= a < num_agents:
                maneuver[a] = codes[r]
                positives[a] = lanes[off[r]:off[r + 1]]
        return maneuver, positives


def listed_shards(manifest: OutputManifest) -> list[str]:
    """The shard files the manifest lists (`shards`: objects with a `file`), in order; a manifest
    without the list (a label output of an older htkit) is refused, naming the command that adds
    it."""
    entries = manifest.raw.get("shards")
    if not isinstance(entries, list) or not all(isinstance(e, dict) and isinstance(e.get("file"), str)
                                                for e in entries):
        again = AGAIN[manifest.kind]
        if manifest.kind == "labels":
            again = f"run `{_label_again(manifest)}` again (it lists them; finished shards are kept)"
        raise ManifestError(f"{manifest.path}: no shard list (`shards`): written by an older htkit; {again}")
    return [str(e["file"]) for e in entries]


def _label_again(manifest: OutputManifest) -> str:
    """The command that labels a label output's scenes again into it: the scene output it is the
    default directory of, else the scenes it recorded, with --out."""
    d = manifest.directory
    if d.name == DEFAULT_LABELS and (d.parent / MANIFEST).is_file():
        return f"htkit label --scenes {d.parent}"
    return f"htkit label --scenes {manifest.raw.get('scenes')} --out {d}"


def check_shard_list(manifest: OutputManifest, listed: Sequence[str]) -> None:
    """The shard files in the output's directory must be the ones its manifest lists: one there
    that it does not list (copied in, another run's) is refused (a missing listed one is refused
    where the shard is opened, `Shard`)."""
    known = set(listed)
    kind = KINDS[manifest.kind]
    extra = sorted(p.name for p in manifest.directory.glob(kind.shard_glob())
                   if kind.shard_number(p.name) is not None and p.name not in known)
    if extra:
        raise ManifestError(f"{manifest.directory / extra[0]}: a shard {manifest.path} does not list (copied in, or "
                            f"another run's; {len(extra)} such): remove it and its report, or make this output again "
                            f"with {MADE_BY[manifest.kind]}")


class _Output:
    kind = ""

    def __init__(self, directory: str | os.PathLike[str], manifest: OutputManifest, files: list[str]):
        self.directory = Path(directory)
        self.manifest = manifest
        check_shard_list(manifest, listed_shards(manifest))
        self.shards = [Shard(manifest, f) for f in files]

    @property
    def dataset(self) -> str:
        return self.manifest.dataset

    @property
    def time_base(self) -> TimeBase:
        return self.manifest.time_base

    @property
    def schema(self) -> str:
        return self.manifest.schema

    def verify(self) -> None:
        """Checks every shard against its digest and its footer against the manifest."""
        for s in self.shards:
            s.verify()
            with s.opened():
                pass

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({str(self.directory)!r}: {self.dataset}, {self.time_base}, "
                f"{len(self.shards)} shard(s), {self.schema})")


class LabelOutput(_Output):
    """An output of `htkit label`: one label shard per scene shard."""

    kind = "labels"

    def __init__(self, directory: str | os.PathLike[str], scene_files: list[str] | None = None):
        """The shards its manifest lists (every one present, no other there); with `scene_files`
        (a scene output's shards), the label shards of those, each of which it must list."""
        manifest = read_label_manifest(directory)
        listed = listed_shards(manifest)
        files = listed
        if scene_files is not None:
            files = [label_name(f) for f in scene_files]
            unlabelled = [f for f in files if f not in set(listed)]
            if unlabelled:
                raise ManifestError(f"{manifest.path}: lists no {unlabelled[0]} ({len(unlabelled)} of the {len(files)} "
                                    f"scene shards unlabelled): the scenes grew after they were labelled; run "
                                    f"`{_label_again(manifest)}` again")
        super().__init__(directory, manifest, files)
        self.maneuvers: list[str] = list(MANEUVERS)
        self._by_file = {s.file: s for s in self.shards}

    def shard_for(self, scene_file: str) -> Shard:
        """The label shard of a scene shard (by number: scenes-00003 -> labels-00003)."""
        return self._by_file[label_name(scene_file)]

    def index(self, scene_file: str, columns: Sequence[str] | None = None) -> LabelIndex:
        """The label rows of the label shard of `scene_file`, read (checked) once."""
        shard = self.shard_for(scene_file)
        with shard.opened() as f, shard.decoding("its rows"):
            table = f.read(columns=list(columns) if columns is not None else None)
        return LabelIndex(table, self.time_base)

    def counts(self) -> LabelCounts:
        """The label counts of the whole output, from its summary ([`read_label_counts`])."""
        return read_label_counts(self.directory)


@dataclass(frozen=True)
class LabelCounts:
    """What a label output's summary (`summary.json` of `htkit label`, or of `htkit merge` after a
    partitioned run) counts over all its shards: agents per maneuver class, in the class order
    (`MANEUVERS`: S N D F I U), and the (judged agent, lane vector) pairs of the lane decision,
    positive and negative. The HT model's decision heads start at these base rates."""

    maneuvers: tuple[int, ...]
    lane_pairs_positive: int
    lane_pairs_negative: int
    path: Path | None = None

    def maneuver_shares(self) -> list[float]:
        """Each class's share of the agents, add-one smoothed (a class no agent has is rare, not
        impossible): (n_c + 1) / (N + classes)."""
        total = sum(self.maneuvers) + len(self.maneuvers)
        return [(n + 1) / total for n in self.maneuvers]

    def lane_positive_rate(self) -> float:
        """The positive share of the lane pairs, add-one smoothed: (P + 1) / (P + N + 2)."""
        return (self.lane_pairs_positive + 1) / (self.lane_pairs_positive + self.lane_pairs_negative + 2)

    def to_json(self) -> Json:
        return {"maneuvers": dict(zip(MANEUVERS, self.maneuvers, strict=True)),
                "lane_pairs_positive": self.lane_pairs_positive, "lane_pairs_negative": self.lane_pairs_negative,
                "summary": str(self.path) if self.path else None}


def read_label_counts(directory: str | os.PathLike[str]) -> LabelCounts:
    """The counts of the label output `directory` (`LabelCounts`), from its summary: where the
    layout says (`htkit.layout.LABEL_SUMMARY`). A missing summary (the label run has not
    finished, or its partitions are not merged) or one without the counts is refused by name."""
    directory = Path(directory)
    path = directory / LABEL_SUMMARY.file
    if not path.is_file():
        # the partitions' summaries: the file's template in the layout, with a partition suffix
        templates = [t for t in LABELS.files if "{part}" in t and format_name(t) == LABEL_SUMMARY.file]
        parts = sorted(p.name for p in directory.glob("*") for t in templates
                       if (m := name_pattern(t).fullmatch(p.name)) and m.group("part"))
        why = (f"its partitions' summaries ({', '.join(parts)}) are not merged: run `htkit merge {directory}`" if parts
               else f"not a finished label output (make it with {LABELS.made_by}, or give another label directory)")
        raise ManifestError(f"{directory}: no {LABEL_SUMMARY.file}, which holds the label counts the model's decision "
                            f"heads start at: {why}")
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ManifestError(f"{path}: unreadable label summary ({e})") from None

    def at(keys: tuple[str, ...]) -> Any:
        v: Any = summary
        for k in keys:
            if not isinstance(v, dict) or k not in v:
                raise ManifestError(f"{path}: no `{'.'.join(keys)}` (the label counts): written by another htkit; "
                                    f"{AGAIN['labels']} with this one")
            v = v[k]
        return v

    def count(v: object, what: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ManifestError(f"{path}: `{what}` is {v!r}, not a count")
        return v

    classes = at(LABEL_SUMMARY.class_counts)
    where = ".".join(LABEL_SUMMARY.class_counts)
    if not isinstance(classes, dict) or sorted(classes) != sorted(MANEUVERS):
        got = sorted(classes) if isinstance(classes, dict) else classes
        raise ManifestError(f"{path}: `{where}` has the classes {got}, this package's are {MANEUVERS}")
    return LabelCounts(tuple(count(classes[m], f"{where}.{m}") for m in MANEUVERS),
                       count(at(LABEL_SUMMARY.lane_pairs_positive), ".".join(LABEL_SUMMARY.lane_pairs_positive)),
                       count(at(LABEL_SUMMARY.lane_pairs_negative), ".".join(LABEL_SUMMARY.lane_pairs_negative)),
                       path)


class SceneOutput(_Output):
    """An output of `htkit preprocess`: its manifest, its shards (in the manifest's order) and,
    where given or found in <dir>/labels, its labels.

    `relations` are the 16 edge-list columns, `maneuvers` the class order of the labels'
    `maneuver_code`, both from the package's schema files; `dataset` and `time_base` from the
    manifest."""

    kind = "scenes"

    def __init__(self, directory: str | os.PathLike[str], labels: str | os.PathLike[str] | bool | None = None):
        manifest = read_scene_manifest(directory)
        files = listed_shards(manifest)
        if not files:
            raise ManifestError(f"{manifest.path}: no scene shards (no input was planned)")
        super().__init__(directory, manifest, files)
        self.relations: list[str] = list(RELATIONS)
        self.maneuvers: list[str] = list(MANEUVERS)
        where: Path | None
        if labels is None:
            where = self.directory / DEFAULT_LABELS if (self.directory / DEFAULT_LABELS / MANIFEST).is_file() else None
        elif labels is False:
            where = None
        elif labels is True:
            where = self.directory / DEFAULT_LABELS
        else:
            where = Path(labels)
        self.labels: LabelOutput | None = None
        if where is not None:
            self.labels = LabelOutput(where, files)
            lm = self.labels.manifest
            if lm.time_base != self.time_base or lm.dataset != self.dataset:
                theirs, mine = differing(lm.time_base, self.time_base)
                raise ManifestError(f"{lm.path}: labels of {lm.dataset}, {theirs}, but the scenes {manifest.path} "
                                    f"are {self.dataset}, {mine}: label these scenes")
            recorded = lm.raw.get("scenes_identity_sha256")
            if isinstance(recorded, str) and recorded != self.shards[0].run_identity:
                raise ManifestError(f"{lm.path}: labels of other scenes (scene identity {recorded[:12]}, "
                                    f"{manifest.path} is {self.shards[0].run_identity[:12]}): label these scenes")
            for scene_shard in self.shards:
                label_shard = self.labels.shard_for(scene_shard.file)
                made_from = label_shard.report.get("scene_shard")
                if made_from != {"bytes": scene_shard.digest.bytes, "crc32": scene_shard.digest.crc32}:
                    # The scene shard's report may be what changed (edited, another run's copied
                    # in): a scene shard that is not the file its report describes is named as such.
                    have = Digest.of(scene_shard.path.read_bytes())
                    if have != scene_shard.digest:
                        raise DigestError(f"{scene_shard.path}: its report {scene_shard.report_path.name} says "
                                          f"{scene_shard.digest}, the file is {have}: the shard or its report changed "
                                          f"after htkit wrote them (the labels were made from {made_from}); remove "
                                          f"the shard and its report and preprocess again")
                    raise ManifestError(f"{label_shard.path}: made from another version of {scene_shard.path} "
                                        f"(its report records {made_from}, the scene shard's report "
                                        f"{scene_shard.digest}): label these scenes again")

    def num_scenes(self) -> int:
        """Scenes in all shards (from the footers)."""
        n = 0
        for s in self.shards:
            with s.opened() as f:
                n += f.metadata.num_rows
        return n

    def scenes(self, columns: Sequence[str] | None = None, labels: bool = False,
               label_columns: Sequence[str] | None = None) -> Iterator[dict[str, Any]]:
        """Every scene, shard by shard, row group by row group, as a dict of numpy arrays
        (columns: default every column of the scene schema). labels=True adds `labels`: the
        scene's label rows, column by column (needs a label output)."""
        names = list(columns) if columns is not None else list(SCENE_SHAPES)
        unknown = [n for n in names if n not in SCENE_SHAPES]
        if unknown:
            raise KeyError(f"not columns of {SCENE_SCHEMA_VERSION}: {', '.join(unknown)}")
        if labels and self.labels is None:
            raise ManifestError(f"{self.directory}: no labels (no {self.directory / DEFAULT_LABELS / MANIFEST}; "
                                f"give labels= or run htkit label)")
        for shard in self.shards:
            index = self.labels.index(shard.file, label_columns) if labels and self.labels else None
            # closed when the shard is done, on an error, or when the caller drops this iterator
            with shard.opened() as f:
                for rg in range(f.metadata.num_row_groups):
                    table = shard.read_row_group(f, rg, columns=names if "scene_id" in names or not index
                                                 else [*names, "scene_id"])
                    try:
                        rows = decode_row_group(table, self.time_base)
                    except ShardShapeError as e:
                        raise ShardShapeError(f"{shard.path} (row group {rg}): {e}: the shard's arrays do not match "
                                              f"{self.manifest.path}; preprocess again") from None
                    except ShardDataError as e:
                        raise ShardDataError(f"{shard.path} (row group {rg}): {e}; preprocess again") from None
                    for s in rows:
                        if index is not None:
                            s["labels"] = index.table(str(s["scene_id"]))
                        yield s


def open_scenes(directory: str | os.PathLike[str], labels: str | os.PathLike[str] | bool | None = None) -> SceneOutput:
    """The scene output `directory` (of `htkit preprocess`), with its labels: `labels` a label
    output, True for <dir>/labels, False for none, None (default) for <dir>/labels if it exists."""
    return SceneOutput(directory, labels)


def open_labels(directory: str | os.PathLike[str]) -> LabelOutput:
    """The label output `directory` (of `htkit label`), the shards its manifest lists, in its order
    (every one present, no other label shard in the directory)."""
    return LabelOutput(directory)


def shard_number(path: str | os.PathLike[str]) -> str:
    """The number of a scene or label shard file, as its name writes it (`00003`)."""
    name = Path(path).name
    for kind in KINDS.values():
        m = name_pattern(kind.shard).fullmatch(name)
        if m:
            return m.group("shard")
    raise ValueError(f"{path}: not an htkit shard name ({', '.join(k.shard for k in KINDS.values())})")
