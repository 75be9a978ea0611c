"""`htkit eval --predictions` reads the files pyarrow, polars and DuckDB write with their
defaults and with every codec, and refuses what it must not score, naming the row."""

import json
import os
import subprocess
from pathlib import Path

import duckdb
import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from scripts.htkit_bin import htkit_bin  # scripts.* importable: conftest.py puts the repository on sys.path

REPO = Path(__file__).resolve().parents[2]
BIN = os.environ.get("HTKIT_BIN") or htkit_bin()


@pytest.fixture(scope="module")
def scenes(ht_shards):
    return ht_shards("forecasting_sample")


@pytest.fixture(scope="module")
def table(scenes):
    """Two modes per AGENT: the true future, and the same shifted 3 m (a miss)."""
    t = pq.read_table(scenes / "scenes-00000.parquet", columns=["scene_id", "agent_future"]).to_pylist()
    rows = {"scene_id": [], "agent_index": [], "trajectories": [], "probabilities": []}
    for r in t:
        fut = np.asarray(r["agent_future"][0], dtype=np.float32).reshape(30, 2)
        rows["scene_id"].append(r["scene_id"])
        rows["agent_index"].append(0)
        rows["trajectories"].append([fut.tolist(), (fut + 3.0).tolist()])
        rows["probabilities"].append([0.25, 0.75])
    schema = pa.schema([
        ("scene_id", pa.string()),
        ("agent_index", pa.int32()),
        ("trajectories", pa.list_(pa.list_(pa.list_(pa.float32())))),
        ("probabilities", pa.list_(pa.float32())),
    ])
    return pa.table(rows, schema=schema)


def evaluate(scenes, preds, out):
    p = subprocess.run(
        [BIN, "eval", "--predictions", str(preds), "--scenes", str(scenes), "--out", str(out), "--quiet"],
        capture_output=True, text=True)
    return p, (json.loads((out / "report.json").read_text()) if p.returncode == 0 else None)


def check_figures(report):
    t = report["results"][0]["trajectory"]
    assert t["agents"] == 5
    assert t["min_fde_k6"]["mean"] == pytest.approx(0.0, abs=1e-6), "mode 0 is the truth"
    assert t["fde_k1"]["mean"] == pytest.approx(np.hypot(3, 3), abs=1e-5), "K=1 takes the 0.75 mode"


@pytest.mark.parametrize("codec", ["snappy", "gzip", "brotli", "lz4", "zstd", "none"])
def test_pyarrow_files_in_every_codec(scenes, table, tmp_path, codec):
    pq.write_table(table, tmp_path / "p.parquet", compression=codec)
    p, report = evaluate(scenes, tmp_path / "p.parquet", tmp_path / "out")
    assert p.returncode == 0, p.stderr
    check_figures(report)


def test_polars_and_duckdb_defaults(scenes, table, tmp_path):
    pl.from_arrow(table).write_parquet(tmp_path / "polars.parquet")
    p, report = evaluate(scenes, tmp_path / "polars.parquet", tmp_path / "out-polars")
    assert p.returncode == 0, p.stderr
    check_figures(report)
    con = duckdb.connect()
    con.register("t", table)
    con.execute(f"copy t to '{tmp_path / 'duck.parquet'}' (format parquet)")
    p, report = evaluate(scenes, tmp_path / "duck.parquet", tmp_path / "out-duck")
    assert p.returncode == 0, p.stderr
    check_figures(report)


def refused(scenes, table, tmp_path, expect):
    pq.write_table(table, tmp_path / "bad.parquet")
    p, _ = evaluate(scenes, tmp_path / "bad.parquet", tmp_path / "out")
    assert p.returncode == 2, p.stderr
    assert expect in p.stderr, p.stderr
    assert not (tmp_path / "out" / "report.json").exists()


def with_column(table, name, values):
    field = table.schema.field(name)
    return table.set_column(table.schema.get_field_index(name), field, pa.array(values, field.type))


def test_nan_in_the_best_mode_is_refused(scenes, table, tmp_path):
    traj = table.column("trajectories").to_pylist()
    traj[2][0][29][1] = float("nan")
    refused(scenes, with_column(table, "trajectories", traj), tmp_path, "row 2 (scene forecasting_sample/")
    assert "trajectories[0, 29, 1] = NaN" in subprocess.run(
        [BIN, "eval", "--predictions", str(tmp_path / "bad.parquet"), "--scenes", str(scenes),
         "--out", str(tmp_path / "o2")],
        capture_output=True, text=True).stderr


def test_nan_null_and_negative_probabilities_are_refused(scenes, table, tmp_path):
    for value, expect in [(float("nan"), "probabilities[1] = NaN"), (-0.5, "probabilities[1] = -0.5"),
                          (None, "`probabilities` holds a null")]:
        probs = table.column("probabilities").to_pylist()
        probs[1][1] = value
        refused(scenes, with_column(table, "probabilities", probs), tmp_path, expect)


def test_duplicates_and_unknown_ids_are_refused(scenes, table, tmp_path):
    refused(scenes, pa.concat_tables([table, table.slice(3, 1)]), tmp_path, "rows 3 and 5 both give scene")
    ids = table.column("scene_id").to_pylist()
    ids[4] = "forecasting_sample/no-such-sequence"
    refused(scenes, with_column(table, "scene_id", ids), tmp_path,
            "row 4: scene forecasting_sample/no-such-sequence agent 0 is not in --scenes")


def test_gt_future_of_the_wrong_length_or_nan_is_refused(scenes, table, tmp_path):
    fut = [t[0] for t in table.column("trajectories").to_pylist()]
    with_gt = table.append_column("gt_future", pa.array(fut, pa.list_(pa.list_(pa.float32()))))
    pq.write_table(with_gt, tmp_path / "gt.parquet")
    p, report = evaluate(scenes, tmp_path / "gt.parquet", tmp_path / "ok")
    assert p.returncode == 0, p.stderr
    check_figures(report)
    short = [f[:29] for f in fut]
    refused(scenes, table.append_column("gt_future", pa.array(short, pa.list_(pa.list_(pa.float32())))), tmp_path,
            "row 0: gt_future has 29 points, expected 30")
    nan = [list(map(list, f)) for f in fut]
    nan[3][10][0] = float("nan")
    refused(scenes, table.append_column("gt_future", pa.array(nan, pa.list_(pa.list_(pa.float32())))), tmp_path,
            "gt_future[10, 0] = NaN")


def test_a_column_of_another_type_is_named_with_its_type(scenes, table, tmp_path):
    wide = table.set_column(1, pa.field("agent_index", pa.int64()), table.column("agent_index").cast(pa.int64()))
    refused(scenes, wide, tmp_path, "column `agent_index` has type int64, expected int32 (schemas/README.md)")
    # items of another type (numpy's float64 trajectories): the type found and the one expected
    i = table.schema.get_field_index("trajectories")
    doubles = table.column("trajectories").cast(pa.list_(pa.list_(pa.list_(pa.float64()))))
    refused(scenes, table.set_column(i, pa.field("trajectories", doubles.type), doubles), tmp_path,
            "column `trajectories` has items of type float64, expected float32 (schemas/README.md)")
    flat = pa.array([[0.5] * 6] * table.num_rows, pa.list_(pa.float32()))
    refused(scenes, table.set_column(i, pa.field("trajectories", flat.type), flat), tmp_path,
            "column `trajectories` holds float32 where a list is expected")


def test_page_checksums_are_verified(scenes, table, tmp_path):
    """pyarrow writes a CRC-32 per page when asked (write_page_checksum=True); htkit verifies
    it: a flipped byte in a page is refused, not read as another probability."""
    path = tmp_path / "crc.parquet"
    pq.write_table(table, path, compression="none", use_dictionary=False, write_page_checksum=True)
    p, report = evaluate(scenes, path, tmp_path / "ok")
    assert p.returncode == 0, p.stderr
    check_figures(report)
    rg = pq.ParquetFile(path).metadata.row_group(0)
    meta = next(rg.column(i) for i in range(rg.num_columns) if rg.column(i).path_in_schema.startswith("probabilities."))
    data = bytearray(path.read_bytes())
    assert meta.dictionary_page_offset is None
    data[meta.data_page_offset + meta.total_compressed_size - 2] ^= 0x40   # in the last probability
    path.write_bytes(bytes(data))
    p, _ = evaluate(scenes, path, tmp_path / "bad")
    assert p.returncode == 2, p.stderr
    assert "Page CRC checksum mismatch" in p.stderr, p.stderr
