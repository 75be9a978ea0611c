"""The names of htkit's output directories, as the installed htkit writes them.

The package carries `schemas/output_layout.json` of the repository it was built from (checked
against the Rust writers and against real outputs by tests/output_layout.rs), so that
`htkit.shards` and `htkit.ht` copy no file name, metadata key or manifest rule by hand:

- `MANIFEST`: the manifest's file name (`manifest.json`);
- `KINDS`: the output kinds (`scenes`, `labels`) as `Kind`s: which command makes each, the
  schema version of its shards, the shard and report file names, the files and directories of
  the output, its manifest keys, its identity keys and how the manifest gives them;
- `SHARD_METADATA`, `MODEL_METADATA`: the Parquet footer keys of every shard and the ONNX
  metadata keys of an exported model, by role (`SHARD_METADATA["run_identity"]`);
- `DEFAULT_LABELS`: the label directory inside a scene output (`labels`);
- `LABEL_SUMMARY`: where a label output's summary holds the class counts and lane pairs.

A file name is a template: `{shard}` is the shard number (five digits or more), `{part}` the
partition suffix (empty, or `.part-<i>-of-<n>`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

from . import schema as _schema

__all__ = ["DEFAULT_LABELS", "KINDS", "LABEL_SUMMARY", "LAYOUT", "LAYOUT_VERSION", "MANIFEST", "MODEL_METADATA",
           "SHARD_METADATA", "Kind", "LabelSummaryKeys", "format_name", "name_pattern", "partition_suffix"]

LAYOUT: dict[str, Any] = _schema.load("layout")
LAYOUT_VERSION: str = str(LAYOUT["layout"])
MANIFEST: str = str(LAYOUT["manifest"])
SHARD_DIGITS: int = int(LAYOUT["placeholders"]["shard"]["digits"])
PART_TEMPLATE: str = str(LAYOUT["placeholders"]["part"]["template"])
SHARD_METADATA: dict[str, str] = {str(k): str(v) for k, v in LAYOUT["shard_metadata"]["keys"].items()}
MODEL_METADATA: dict[str, str] = {str(k): str(v) for k, v in LAYOUT["model_metadata"]["keys"].items()}

_PLACEHOLDER = re.compile(r"\{(shard|part)\}")


def partition_suffix(index: int, count: int) -> str:
    """`{part}` of partition `index` of `count`: empty for a whole run."""
    return "" if count == 1 else PART_TEMPLATE.replace("{i}", str(index)).replace("{n}", str(count))


@cache
def name_pattern(template: str) -> re.Pattern[str]:
    """The file names a template stands for, as a regular expression (groups `shard`, `part`)."""
    part = re.escape(PART_TEMPLATE).replace(r"\{i\}", "[0-9]+").replace(r"\{n\}", "[0-9]+")
    fill = {"shard": f"(?P<shard>[0-9]{{{SHARD_DIGITS},}})", "part": f"(?P<part>(?:{part})?)"}
    pieces, at = [], 0
    for m in _PLACEHOLDER.finditer(template):
        pieces += [re.escape(template[at:m.start()]), fill[m.group(1)]]
        at = m.end()
    pieces.append(re.escape(template[at:]))
    return re.compile("".join(pieces))


def format_name(template: str, shard: int | None = None, part: str = "") -> str:
    """A template with its placeholders filled in."""
    if "{shard}" in template and shard is None:
        raise ValueError(f"{template}: needs a shard number")
    number = "" if shard is None else f"{shard:0{SHARD_DIGITS}d}"
    return template.replace("{shard}", number).replace("{part}", part)


@dataclass(frozen=True)
class Kind:
    """One output kind of the layout (`scenes`, `labels`)."""

    name: str                               # the manifest's `kind`
    what: str                               # "scene", for messages
    made_by: str                            # "htkit preprocess"
    again: str                              # "preprocess again"
    schema: str                             # the schema version of its shards (htkit.scene/3)
    shard: str                              # the shard file template
    report: str                             # the shard report template
    files: tuple[str, ...]                  # every file template of the output
    directories: tuple[str, ...]            # the directories inside it
    manifest_keys: tuple[str, ...]          # the keys every manifest of the kind has
    optional_manifest_keys: tuple[str, ...]
    identity_keys: tuple[str, ...]          # the keys of its run identity
    identity_groups: Mapping[str, tuple[str, ...]]   # identity key -> the manifest keys it holds

    @classmethod
    def of(cls, name: str, spec: Mapping[str, Any]) -> Kind:
        columns = {"scene.schema.json": "scene", "label.schema.json": "label"}[str(spec["columns"])]
        return cls(name, str(spec["what"]), str(spec["made_by"]), str(spec["again"]),
                   str(_schema.load(columns)["schema"]), str(spec["shard"]), str(spec["report"]),
                   tuple(spec["files"]), tuple(spec["directories"]), tuple(spec["manifest_keys"]),
                   tuple(spec["optional_manifest_keys"]), tuple(spec["identity_keys"]),
                   {str(k): tuple(v) for k, v in spec["identity_groups"].items()})

    def shard_number(self, file: str) -> int | None:
        """The number of a shard file of this kind, None for another name."""
        m = name_pattern(self.shard).fullmatch(file)
        return int(m.group("shard")) if m else None

    def shard_name(self, number: int) -> str:
        return format_name(self.shard, number)

    def report_name(self, shard_file: str) -> str:
        """The report beside a shard: `scenes-00003.parquet` -> `scenes-00003.report.json`."""
        number = self.shard_number(shard_file)
        if number is None:
            raise ValueError(f"{shard_file}: not a {self.what} shard name ({self.shard})")
        return format_name(self.report, number)

    def shard_glob(self) -> str:
        """The shard files as a glob (`labels-*.parquet`)."""
        return self.shard.replace("{shard}", "*")

    def identity(self, manifest: Mapping[str, Any]) -> dict[str, Any]:
        """The run identity a manifest of this kind gives its shards, key by key: an identity key
        that groups manifest keys (a label output's `data`: dataset and time base) is the object
        of those."""
        return {k: {g: manifest.get(g) for g in self.identity_groups[k]} if k in self.identity_groups
                else manifest.get(k) for k in self.identity_keys}

    def missing_keys(self, manifest: Mapping[str, Any], keys: Sequence[str] | None = None) -> list[str]:
        """The keys (default: every manifest key of the kind) a manifest lacks."""
        return [k for k in (self.manifest_keys if keys is None else keys) if k not in manifest]


KINDS: dict[str, Kind] = {str(k): Kind.of(str(k), v) for k, v in LAYOUT["kinds"].items()}
# Where `htkit label` writes without --out, and where readers look for a scene output's labels.
DEFAULT_LABELS: str = str(LAYOUT["kinds"]["labels"]["default_directory"])
if DEFAULT_LABELS not in KINDS["scenes"].directories:
    raise RuntimeError(f"htkit/schemas/output_layout.json: the labels' default directory {DEFAULT_LABELS!r} is not a "
                       f"directory of a scene output {KINDS['scenes'].directories}")


@dataclass(frozen=True)
class LabelSummaryKeys:
    """Where a label output's summary holds its counts: each a path of keys into the JSON."""

    file: str
    class_counts: tuple[str, ...]
    lane_pairs_positive: tuple[str, ...]
    lane_pairs_negative: tuple[str, ...]


def _summary_keys(spec: Mapping[str, Any]) -> LabelSummaryKeys:
    return LabelSummaryKeys(str(spec["file"]), tuple(spec["class_counts"]), tuple(spec["lane_pairs_positive"]),
                            tuple(spec["lane_pairs_negative"]))


LABEL_SUMMARY: LabelSummaryKeys = _summary_keys(LAYOUT["kinds"]["labels"]["summary"])
