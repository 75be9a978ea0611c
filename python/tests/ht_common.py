"""Shared helpers of the tests of the package's PyTorch side (python/tests/test_ht_*.py,
test_av2_metrics_parity.py). Import it before torch: without PyTorch in .venv these test modules
are skipped with the reason below (HT_REQUIRE_TORCH=1 turns that into a failure, for CI). Their
shards come from the `ht_shards` fixture (the repository's conftest.py: made with $HTKIT_BIN in
pytest's temporary directory)."""

import os
import sys
from pathlib import Path

import pytest

REASON = "PyTorch is not in .venv: run scripts/setup_ht.sh to run the HT tests (python/README.md)"
if os.environ.get("HT_REQUIRE_TORCH") == "1":
    import torch  # noqa: F401  (an ImportError here is the failure asked for)
else:
    pytest.importorskip("torch", reason=REASON)

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
from scripts.htkit_bin import htkit_bin  # noqa: E402  (needs REPO on sys.path)

BIN = os.environ.get("HTKIT_BIN") or htkit_bin("debug")

# Argoverse 1's time base (20 history steps, t = 0 included, 30 future steps): the sizes of the
# toy scenes of the model / loss tests, which have no shards to read it from.
AV1_STEPS = {"t_hist": 20, "t_fut": 30}


def retimed_copy(src: Path, dst: Path, t_hist: int, t_fut: int, metadata: bool = True, arrays: bool = True) -> Path:
    """A copy of the scene output src (and its labels/) whose manifests say t_hist / t_fut steps;
    metadata: the shards' htkit.time_base says so too; arrays: the shards' history arrays are
    padded (zeros, unobserved) or cut at the start and the future arrays at the end, to those
    lengths, as a dataset of that time base would have them. Without arrays the shards keep
    their own lengths (and disagree with the manifest). The shards' reports are rewritten as
    htkit would have written them (the run identity's time base, the digest of the new bytes),
    so that the readers get past the digest and identity checks to the time base ones."""
    import json
    import shutil

    import pyarrow as pa
    import pyarrow.parquet as pq

    shutil.copytree(src, dst)
    for manifest in [dst / "manifest.json", *dst.glob("labels/manifest.json")]:
        m = json.loads(manifest.read_text())
        m["time_base"]["history_steps"], m["time_base"]["future_steps"] = t_hist, t_fut
        manifest.write_text(json.dumps(m, indent=2))
    if not (metadata or arrays):
        return fix_reports(dst)

    def fit(rows, n, zero, at_start):
        out = []
        for agents in rows:
            new = []
            for steps in agents:
                if at_start:
                    steps = ([zero] * max(0, n - len(steps)) + steps)[-n:]
                else:
                    steps = (steps + [zero] * max(0, n - len(steps)))[:n]
                new.append(steps)
            out.append(new)
        return out

    for shard in dst.glob("scenes-*.parquet"):
        f = pq.ParquetFile(shard)
        kv = dict(f.metadata.metadata)
        table = f.read()
        if arrays:
            cols = {"agent_features": (t_hist, [0.0] * 4, True), "agent_history": (t_hist, [0.0, 0.0], True),
                    "agent_history_valid": (t_hist, False, True), "agent_future": (t_fut, [0.0, 0.0], False),
                    "agent_future_valid": (t_fut, False, False)}
            for name, (n, zero, at_start) in cols.items():
                i = table.schema.get_field_index(name)
                new = fit(table.column(name).to_pylist(), n, zero, at_start)
                table = table.set_column(i, table.schema.field(i), pa.array(new, type=table.schema.field(i).type))
            tick = json.loads(kv[b"htkit.time_base"]).get("tick", {}).get("nominal_seconds", 0.1)
            ts = [[round(tick * (k - (t_hist - 1)), 6) for k in range(t_hist + (t_fut if has else 0))]
                  for has in table.column("has_future").to_pylist()]
            i = table.schema.get_field_index("timestamps")
            table = table.set_column(i, table.schema.field(i), pa.array(ts, type=table.schema.field(i).type))
        if metadata:
            tb = json.loads(kv[b"htkit.time_base"])
            tb["history_steps"], tb["future_steps"] = t_hist, t_fut
            kv[b"htkit.time_base"] = json.dumps(tb, separators=(",", ":")).encode()
        kv.pop(b"ARROW:schema", None)
        pq.write_table(table.replace_schema_metadata(kv), shard, compression="zstd",
                       row_group_size=f.metadata.row_group(0).num_rows if f.metadata.num_row_groups else None)
    if metadata:
        for shard in dst.glob("labels/labels-*.parquet"):
            f = pq.ParquetFile(shard)
            kv = dict(f.metadata.metadata)
            tb = json.loads(kv[b"htkit.time_base"])
            tb["history_steps"], tb["future_steps"] = t_hist, t_fut
            kv[b"htkit.time_base"] = json.dumps(tb, separators=(",", ":")).encode()
            kv.pop(b"ARROW:schema", None)
            pq.write_table(f.read().replace_schema_metadata(kv), shard, compression="zstd")
    return fix_reports(dst)


def fix_reports(out: Path) -> Path:
    """Rewrites the shard reports of a scene output (and of its labels/) after its files were
    changed on purpose: each report's digest becomes its shard's, its run identity's time base
    the manifest's."""
    import json
    import zlib

    for manifest in [out / "manifest.json", *out.glob("labels/manifest.json")]:
        tb = json.loads(manifest.read_text())["time_base"]
        for report in manifest.parent.glob("*.report.json"):
            r = json.loads(report.read_text())
            data = (manifest.parent / report.name.replace(".report.json", ".parquet")).read_bytes()
            r["digest"] = {"bytes": len(data), "crc32": f"{zlib.crc32(data):08x}"}
            identity = r["run_identity"]["identity"]
            for where in (identity, identity.get("data", {})):     # scenes: time_base; labels: data.time_base
                if "time_base" in where:
                    where["time_base"] = tb
            if "scene_shard" in r:                                   # a label shard: the scene shard it is of
                scene = (out / report.name.replace("labels-", "scenes-").replace(".report.json", ".parquet"))
                data_of = scene.read_bytes()
                r["scene_shard"] = {"bytes": len(data_of), "crc32": f"{zlib.crc32(data_of):08x}"}
            report.write_text(json.dumps(r, indent=2))
    return out
