"""The pip-installed htkit: the package imported is the installed one (not the source tree), the
`htkit` command is on the venv's PATH and is the package's version, and htkit.shards reads the
Rust outputs exactly, through their manifest, refusing a changed byte, another schema version,
another run's shard and a missing one by name."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import htkit
import htkit.layout
import htkit.schema
from htkit.shards import (
    DigestError,
    LabelCounts,
    ManifestError,
    ShardDataError,
    TimeBase,
    label_name,
    open_labels,
    open_scenes,
    read_label_counts,
    report_name,
    shard_number,
)

REPO = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sysconfig.get_path("scripts"))


def test_the_package_imported_is_the_installed_one():
    where = Path(htkit.__file__).resolve()
    assert sys.prefix != sys.base_prefix, "the tests run in a venv"
    assert where.is_relative_to(Path(sysconfig.get_path("purelib")).resolve()), where
    assert not where.is_relative_to(REPO / "python"), f"{where}: the source tree, not the installed package"
    assert htkit.__version__ != "0+unknown"
    # the schema files travel inside the package (symbolic links in the source tree)
    for name in ("scene.schema.json", "output_layout.json"):
        assert (where.parent / "schemas" / name).is_file(), name
        assert not (where.parent / "schemas" / name).is_symlink(), name
    assert (where.parent / "py.typed").is_file()


def test_the_htkit_command_is_on_the_venvs_path_at_the_packages_version():
    env = {**os.environ, "PATH": f"{VENV_BIN}{os.pathsep}/usr/bin:/bin"}
    env.pop("HTKIT_BIN", None)
    found = shutil.which("htkit", path=env["PATH"])
    assert found == str(VENV_BIN / "htkit"), found
    out = subprocess.run(["htkit", "--version"], env=env, capture_output=True, text=True, check=True).stdout
    assert out.strip() == f"htkit {htkit.__version__}"
    assert htkit.binary() == (os.environ.get("HTKIT_BIN") or str(VENV_BIN / "htkit"))


def test_the_pytorch_modules_say_what_to_install_without_pytorch():
    """`import htkit.torch` without PyTorch raised a bare "No module named 'torch'" although the
    README reads as if it worked."""
    for module in ("htkit.torch", "htkit.ht.train", "htkit.ht.export"):
        code = f"import sys; sys.modules['torch'] = None; import {module}"
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        assert p.returncode == 1, p.stderr
        last = p.stderr.strip().splitlines()[-1]
        want = module.rsplit(".", 1)[0] if module.startswith("htkit.ht.") else module
        assert last.startswith(f"ModuleNotFoundError: {want} needs PyTorch, which this environment ({sys.prefix}) "
                               f"does not have: pip install 'htkit[torch]'"), last
        assert "scripts/setup_ht.sh" in last, last
    # the rest of the package does not need it
    code = "import sys; sys.modules['torch'] = None; import htkit.shards, htkit.schema, htkit.layout; print('ok')"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "ok\n"


def test_the_bundled_schemas_are_the_binarys():
    for kind in ("scene", "label", "model"):
        out = subprocess.run([str(VENV_BIN / "htkit"), "schema", kind], capture_output=True, text=True, check=True)
        assert json.loads(out.stdout) == htkit.schema.load(kind), kind
    assert htkit.schema.RELATIONS == ([f"pre_{k}" for k in range(1, 7)] + [f"suc_{k}" for k in range(1, 7)]
                                      + ["left", "right", "merge", "overlap"])
    assert htkit.schema.MANEUVERS == ["S", "N", "D", "F", "I", "U"]
    assert htkit.schema.SCENE_SCHEMA_VERSION.startswith("htkit.scene/")


def test_the_bundled_layout_is_the_repositorys_and_names_the_files():
    layout = htkit.layout
    assert layout.LAYOUT == json.loads((REPO / "schemas" / "output_layout.json").read_text())
    assert layout.MANIFEST == "manifest.json" and layout.DEFAULT_LABELS == "labels"
    assert set(layout.KINDS) == {"scenes", "labels"}
    scenes, labels = layout.KINDS["scenes"], layout.KINDS["labels"]
    assert (scenes.made_by, labels.made_by) == ("htkit preprocess", "htkit label")
    assert (scenes.schema, labels.schema) == (htkit.schema.SCENE_SCHEMA_VERSION, htkit.schema.LABEL_SCHEMA_VERSION)
    assert report_name("scenes-00003.parquet") == "scenes-00003.report.json"
    assert report_name("labels-123456.parquet") == "labels-123456.report.json"
    assert label_name("scenes-00003.parquet") == "labels-00003.parquet"
    assert shard_number("out/labels-00012.parquet") == "00012" and scenes.shard_name(7) == "scenes-00007.parquet"
    for bad in ("scenes-3.parquet", "other-00003.parquet", "scenes-00003.parquet.partial"):
        with pytest.raises(ValueError, match="not an htkit shard name"):
            report_name(bad)
    assert labels.shard_glob() == "labels-*.parquet"
    assert layout.partition_suffix(0, 1) == "" and layout.partition_suffix(1, 3) == ".part-1-of-3"
    summary = layout.name_pattern("summary{part}.json")
    assert summary.fullmatch("summary.json") and summary.fullmatch("summary.part-1-of-3.json")
    assert not summary.fullmatch("summary.part-x-of-3.json")
    assert layout.SHARD_METADATA["run_identity"] == "htkit.run_identity"
    assert layout.MODEL_METADATA == {"dataset": "htkit.dataset", "time_base": "htkit.time_base"}


def test_an_output_is_what_the_layout_says(ht_shards):
    """Every file of a real scene and label output is a file of the layout; each shard's report
    records the identity the layout derives from the manifest (a label output's `data`: its
    dataset and time base)."""
    d = ht_shards("forecasting_sample")
    names = {"scenes": d, "labels": d / htkit.layout.DEFAULT_LABELS}
    for kind, where in names.items():
        spec = htkit.layout.KINDS[kind]
        manifest = json.loads((where / htkit.layout.MANIFEST).read_text())
        assert set(spec.manifest_keys) <= set(manifest), kind
        for f in where.iterdir():
            if f.is_dir():
                assert f.name in spec.directories, f
            else:
                assert any(htkit.layout.name_pattern(t).fullmatch(f.name) for t in spec.files), f
        reports = sorted(where.glob(spec.report.replace("{shard}", "*")))
        assert reports, kind
        for r in reports:
            identity = json.loads(r.read_text())["run_identity"]["identity"]
            assert identity == spec.identity(manifest), r


def test_label_counts_are_the_summarys(ht_shards, tmp_path):
    d = ht_shards("forecasting_sample")
    summary = json.loads((d / "labels" / "summary.json").read_text())["all"]
    counts = open_labels(d / "labels").counts()
    assert counts == read_label_counts(d / "labels")
    assert counts.maneuvers == tuple(summary["classes"][m] for m in htkit.schema.MANEUVERS)
    assert sum(counts.maneuvers) == summary["agents"]
    assert (counts.lane_pairs_positive, counts.lane_pairs_negative) == (summary["lane_pairs_positive"],
                                                                        summary["lane_pairs_negative"])
    assert counts.path == d / "labels" / "summary.json"
    assert LabelCounts((0, 0, 0, 0, 0, 0), 0, 0).maneuver_shares() == [1 / 6] * 6
    labels = shutil.copytree(d / "labels", tmp_path / "labels")
    s = json.loads((labels / "summary.json").read_text())
    del s["all"]["classes"]["N"]
    (labels / "summary.json").write_text(json.dumps(s))
    with pytest.raises(ManifestError, match=r"summary\.json: `all\.classes` has the classes "
                                            r"\['D', 'F', 'I', 'S', 'U'\]"):
        read_label_counts(labels)
    del s["all"]["lane_pairs_negative"]
    s["all"]["classes"]["N"] = 1
    (labels / "summary.json").write_text(json.dumps(s))
    with pytest.raises(ManifestError, match=r"no `all\.lane_pairs_negative` \(the label counts\)"):
        read_label_counts(labels)
    (labels / "summary.json").rename(labels / "summary.part-1-of-2.json")
    with pytest.raises(ManifestError, match=r"no summary\.json, .*partitions' summaries \(summary\.part-1-of-2\.json\) "
                                            r"are not merged: run `htkit merge"):
        read_label_counts(labels)


def test_scenes_are_the_shard_rows_as_numpy(ht_shards):
    d = ht_shards("forecasting_sample")
    out = open_scenes(d)
    m = json.loads((d / "manifest.json").read_text())
    assert out.dataset == m["dataset"] == "argoverse1"
    assert out.time_base == TimeBase.from_json(m["time_base"], "m") and out.time_base.history_steps == 20
    assert out.schema == m["schema"] == htkit.schema.SCENE_SCHEMA_VERSION
    assert [s.file for s in out.shards] == [e["file"] for e in m["shards"]]
    assert out.labels is not None and out.relations == htkit.schema.RELATIONS
    rows = pq.read_table(d / "scenes-00000.parquet").to_pylist()
    scenes = list(out.scenes())
    assert len(scenes) == len(rows) == out.num_scenes() == 5
    assert sum(len(r["future_track_id"]) for r in rows) > 0
    for s, r in zip(scenes, rows, strict=True):
        assert set(s) == set(r)
        a = len(r["agent_track_id"])
        assert s["agent_features"].shape == (a, 20, 4) and s["agent_features"].dtype == np.float32
        assert s["agent_future"].shape == (a, 30, 2) and s["agent_future_valid"].dtype == bool
        n = len(r["future_track_id"])   # the tracks first seen after t = 0 (htkit.scene/3)
        assert s["future_track_positions"].shape == (n, 30, 2) and s["future_track_valid"].shape == (n, 30)
        for name, value in r.items():
            if isinstance(value, list):
                want = np.asarray(value)
                if name in out.relations:
                    want = want.reshape(-1, 2)
                np.testing.assert_array_equal(s[name], want.reshape(s[name].shape) if want.size == 0 else want,
                                              err_msg=name)
            else:
                assert s[name] == value, name
    few = list(out.scenes(columns=["scene_id", "pre_1"]))
    assert [set(s) for s in few] == [{"scene_id", "pre_1"}] * 5
    np.testing.assert_array_equal(few[0]["pre_1"], scenes[0]["pre_1"])


def test_labels_are_joined_to_their_scenes(ht_shards):
    d = ht_shards("forecasting_sample")
    rows = pq.read_table(d / "labels" / "labels-00000.parquet").to_pylist()
    n = 0
    for s in open_scenes(d).scenes(columns=["scene_id", "agent_track_id"], labels=True):
        mine = [r for r in rows if r["scene_id"] == s["scene_id"]]
        lab = s["labels"]
        assert lab["agent_index"].tolist() == [r["agent_index"] for r in mine]
        assert lab["maneuver"].tolist() == [r["maneuver"] for r in mine]
        assert [htkit.schema.MANEUVERS[c] for c in lab["maneuver_code"]] == lab["maneuver"].tolist()
        assert [p.tolist() for p in lab["lane_positive"]] == [r["lane_positive"] for r in mine]
        assert [s["agent_track_id"][i] for i in lab["agent_index"]] == [r["track_id"] for r in mine]
        n += len(mine)
    assert n == len(rows)
    labels = open_labels(d / "labels")
    assert labels.dataset == "argoverse1" and labels.schema == htkit.schema.LABEL_SCHEMA_VERSION
    labels.verify()
    with pytest.raises(ManifestError, match=r"no labels"):
        next(open_scenes(d, labels=False).scenes(labels=True))


def flip(path: Path, at: int | None = None):
    data = bytearray(path.read_bytes())
    i = len(data) // 2 if at is None else at
    data[i] ^= 0x01
    path.write_bytes(bytes(data))


def test_a_changed_or_cut_shard_is_refused_by_name(ht_shards, tmp_path):
    d = shutil.copytree(ht_shards("forecasting_sample"), tmp_path / "copy")
    out = open_scenes(d)
    assert len(list(out.scenes(columns=["scene_id"]))) == 5     # read and checked once in this process
    flip(d / "scenes-00000.parquet")
    with pytest.raises(DigestError, match=r"copy/scenes-00000\.parquet: checksum mismatch \(CRC-32 [0-9a-f]{8}, its "
                                          r"report says [0-9a-f]{8}\): the file changed after htkit wrote it"):
        list(out.scenes(columns=["scene_id"]))                   # the file changed: checked again
    with pytest.raises(DigestError, match="checksum mismatch"):
        open_scenes(d).verify()
    flip(d / "scenes-00000.parquet")                             # back as written
    open_scenes(d).verify()
    flip(d / "labels" / "labels-00000.parquet", at=100)
    with pytest.raises(DigestError, match=r"labels/labels-00000\.parquet: checksum mismatch"):
        next(open_scenes(d).scenes(labels=True))
    data = (d / "scenes-00000.parquet").read_bytes()
    (d / "scenes-00000.parquet").write_bytes(data[:-10])
    with pytest.raises(DigestError, match=rf"scenes-00000\.parquet: {len(data) - 10} bytes, its report says "
                                          rf"{len(data)}: the shard is not the file htkit wrote"):
        open_scenes(d, labels=False).verify()
    (d / "scenes-00000.parquet").unlink()
    with pytest.raises(ManifestError, match=r"scenes-00000\.parquet: shard missing"):
        open_scenes(d)


def restamp(out: Path, shard: str) -> None:
    """The report of `shard` (and of its label shard) records the shard's bytes as they now are:
    a shard changed behind a matching digest."""
    import zlib
    data = (out / shard).read_bytes()
    digest = {"bytes": len(data), "crc32": f"{zlib.crc32(data):08x}"}
    report = out / report_name(shard)
    report.write_text(json.dumps({**json.loads(report.read_text()), "digest": digest}))
    label_report = out / "labels" / report_name(label_name(shard))
    if label_report.is_file():
        label_report.write_text(json.dumps({**json.loads(label_report.read_text()), "scene_shard": digest}))


def rewrite_column(path: Path, name: str, edit) -> None:
    """Rewrites column `name` of the shard `path` (its footer kept) with `edit(rows)` applied."""
    import pyarrow as pa
    f = pq.ParquetFile(path)
    kv = {k: v for k, v in f.metadata.metadata.items() if k != b"ARROW:schema"}
    table = f.read()
    i = table.schema.get_field_index(name)
    rows = table.column(name).to_pylist()
    edit(rows)
    table = table.set_column(i, table.schema.field(i), pa.array(rows, type=table.schema.field(i).type))
    pq.write_table(table.replace_schema_metadata(kv), path, compression="zstd")


def test_values_no_reader_admits_are_refused_behind_a_matching_digest(ht_shards, tmp_path):
    """A shard changed behind a matching digest (eval published minFDE 5.5e35 from one, rc 0):
    the Python readers and `htkit eval` refuse it, naming the file, the scene and the column;
    bytes pyarrow cannot decode are refused naming the file, not as a bare pyarrow error."""
    d = shutil.copytree(ht_shards("forecasting_sample"), tmp_path / "copy")
    shard = "scenes-00000.parquet"
    scene = pq.read_table(d / shard, columns=["scene_id"]).column("scene_id")[2].as_py()

    def far(rows):
        rows[2][1][29] = [5.5e35, 0.0]
    rewrite_column(d / shard, "agent_future", far)
    restamp(d, shard)
    with pytest.raises(ShardDataError, match=rf"copy/scenes-00000\.parquet \(row group 0\): agent_future of scene "
                                             rf"{scene} \(agent 1\) holds 5\.5e\+35, expected a finite value within "
                                             rf"±3e\+07: not what htkit writes"):
        list(open_scenes(d).scenes())
    o = subprocess.run([htkit.binary(), "eval", "--scenes", str(d), "--model", "cv", "--out", str(tmp_path / "r"),
                        "--quiet"], capture_output=True, text=True)
    assert o.returncode == 2, o.stderr
    assert shard in o.stderr and scene in o.stderr and "agent_future of agent 1 holds 5.5e35" in o.stderr, o.stderr
    assert not (tmp_path / "r" / "report.json").exists()

    def nan(rows):
        rows[0][3] = float("nan")
    rewrite_column(d / shard, "timestamps", nan)
    restamp(d, shard)
    with pytest.raises(ShardDataError, match=r"timestamps of scene .* holds nan"):
        next(open_scenes(d).scenes(columns=["scene_id", "timestamps"]))
    # bytes that are not Parquet, behind a matching digest
    (d / shard).write_bytes(b"PAR1" + bytes(range(256)) * 8 + b"PAR1")
    restamp(d, shard)
    with pytest.raises(ShardDataError, match=r"copy/scenes-00000\.parquet: its footer cannot be decoded "
                                             r"\(ArrowInvalid: .*\): the shard is not the file htkit wrote"):
        open_scenes(d).num_scenes()


def test_a_label_value_past_its_bound_is_refused_behind_a_matching_digest(ht_shards, tmp_path):
    """Label floats are bounded as scene floats are (docs/reference.md §2.6): a follow_share of 5
    behind a matching digest is refused by the Python reader and by `htkit eval`, naming the
    column and the scene; NaN stays a value where the column means "not measured"."""
    import zlib
    d = shutil.copytree(ht_shards("forecasting_sample"), tmp_path / "copy")
    labels = d / "labels" / "labels-00000.parquet"
    table = pq.read_table(labels)
    assert np.isnan(table.column("leader_gap").to_numpy()).any(), "NaN (no leader) is a value of leader_gap"
    next(open_scenes(d).scenes(labels=True))
    scene = table.column("scene_id")[0].as_py()

    def share(rows):
        rows[0] = 5.0
    rewrite_column(labels, "follow_share", share)
    data = labels.read_bytes()
    report = d / "labels" / report_name("labels-00000.parquet")
    report.write_text(json.dumps({**json.loads(report.read_text()),
                                  "digest": {"bytes": len(data), "crc32": f"{zlib.crc32(data):08x}"}}))
    with pytest.raises(ShardDataError, match=rf"follow_share of scene {scene} holds 5, expected a finite value "
                                             rf"within ±1: not what htkit writes"):
        list(open_scenes(d).scenes(labels=True))
    o = subprocess.run([htkit.binary(), "eval", "--scenes", str(d), "--model", "cv", "--out", str(tmp_path / "r"),
                        "--quiet"], capture_output=True, text=True)
    assert o.returncode == 2, o.stderr
    assert "label column follow_share of agent 0 holds 5" in o.stderr and scene in o.stderr, o.stderr


def test_no_parquet_reader_outlives_its_use(ht_shards, tmp_path, monkeypatch):
    """Every Parquet file a reader opens is closed when its use ends: read through, abandoned
    half-way, or ended by a decode error that the caller keeps (a process holding one to its
    exit aborted there once, rc 134: a pyarrow reader alive at interpreter teardown)."""
    opened: list[pq.ParquetFile] = []
    closed: set[int] = set()

    class Tracked(pq.ParquetFile):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            opened.append(self)

        def close(self, force: bool = False) -> None:
            closed.add(id(self))
            super().close(force=force)
    monkeypatch.setattr(pq, "ParquetFile", Tracked)

    def all_closed() -> bool:
        return bool(opened) and all(id(f) in closed for f in opened)
    d = shutil.copytree(ht_shards("forecasting_sample"), tmp_path / "copy")
    out = open_scenes(d)
    assert len(list(out.scenes(labels=True))) == out.num_scenes() == 5
    out.verify()
    assert all_closed(), f"{len(opened) - len(closed)} of {len(opened)} left open after reading through"
    it = out.scenes()
    next(it)
    it.close()                                     # abandoned half-way
    assert all_closed()
    shard = "scenes-00000.parquet"

    def nan(rows):
        rows[0][3] = float("nan")
    rewrite_column(d / shard, "timestamps", nan)
    restamp(d, shard)
    opened.clear()                                 # (rewrite_column's own)
    kept = []
    try:
        list(open_scenes(d).scenes(columns=["scene_id", "timestamps"]))
    except ShardDataError as e:
        kept.append(e)                             # the error (and its traceback) kept
    assert kept and all_closed()


def small_shards(tmp_path: Path) -> Path:
    """The 5 forecasting_sample scenes in 3 shards of 2, labelled."""
    cfg = tmp_path / "htkit.toml"
    cfg.write_text("[output]\nscenes_per_shard = 2\n")
    data = REPO.parent / "shared" / "data" / "argoverse1"
    out = tmp_path / "scenes"
    subprocess.run([htkit.binary(), "preprocess", "--csv-dir", str(data / "csv" / "forecasting_sample"), "--map-dir",
                    str(data / "maps" / "derived_vector_maps"), "--out", str(out), "--config", str(cfg), "--label",
                    "--quiet"], check=True)
    return out


def test_every_reader_reads_the_shards_its_manifest_lists(tmp_path):
    """open_labels globbed the label shards and read 2 of 3 without a word when one was deleted:
    the label manifest lists its shards and the readers check that list both ways."""
    d = small_shards(tmp_path)
    labels = d / "labels"
    listed = [e["file"] for e in json.loads((labels / "manifest.json").read_text())["shards"]]
    assert listed == ["labels-00000.parquet", "labels-00001.parquet", "labels-00002.parquet"]
    assert [s.file for s in open_labels(labels).shards] == listed
    # a listed shard deleted: refused by name, by Python and by htkit eval
    gone = shutil.copytree(d, tmp_path / "gone")
    (gone / "labels" / "labels-00001.parquet").unlink()
    with pytest.raises(ManifestError, match=r"gone/labels/labels-00001\.parquet: shard missing"):
        open_labels(gone / "labels")
    with pytest.raises(ManifestError, match=r"labels-00001\.parquet: shard missing"):
        open_scenes(gone)
    o = subprocess.run([htkit.binary(), "eval", "--scenes", str(gone), "--model", "cv", "--out", str(tmp_path / "r"),
                        "--quiet"], capture_output=True, text=True)
    assert o.returncode == 2 and "labels-00001.parquet: missing: " in o.stderr and "(1 of its 3 shards missing)" \
        in o.stderr, o.stderr
    # a shard the manifest does not list, copied in: refused by name
    extra = shutil.copytree(d, tmp_path / "extra")
    for f in ("labels-00002.parquet", "labels-00002.report.json"):
        shutil.copy(extra / "labels" / f, extra / "labels" / f.replace("00002", "00007"))
    with pytest.raises(ManifestError, match=r"extra/labels/labels-00007\.parquet: a shard .*manifest\.json does not "
                                            r"list \(copied in, or another run's; 1 such\)"):
        open_labels(extra / "labels")
    o = subprocess.run([htkit.binary(), "eval", "--scenes", str(extra), "--model", "cv", "--out", str(tmp_path / "r2"),
                        "--quiet"], capture_output=True, text=True)
    assert o.returncode == 2 and "labels-00007.parquet: a shard" in o.stderr and "does not list" in o.stderr, o.stderr
    shutil.copy(extra / "scenes-00000.parquet", extra / "scenes-00003.parquet")
    with pytest.raises(ManifestError, match=r"extra/scenes-00003\.parquet: a shard .* does not list"):
        open_scenes(extra, labels=False)
    # a label output of an older htkit (no list): refused naming the command that lists them,
    # which keeps the finished shards
    old = shutil.copytree(d, tmp_path / "old")
    m = json.loads((old / "labels" / "manifest.json").read_text())
    del m["shards"]
    (old / "labels" / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(ManifestError, match=rf"no shard list \(`shards`\): written by an older htkit; run "
                                            rf"`htkit label --scenes {old}` again"):
        open_labels(old / "labels")
    before = (old / "labels" / "labels-00000.parquet").stat().st_mtime_ns
    subprocess.run([htkit.binary(), "label", "--scenes", str(old), "--quiet"], check=True)
    assert [s.file for s in open_labels(old / "labels").shards] == listed
    assert (old / "labels" / "labels-00000.parquet").stat().st_mtime_ns == before, "finished shards kept"


def test_an_edited_scene_report_is_named_not_the_labels(tmp_path):
    d = small_shards(tmp_path)
    report = d / "scenes-00001.report.json"
    r = json.loads(report.read_text())
    r["digest"]["crc32"] = "00000000"
    report.write_text(json.dumps(r))
    with pytest.raises(DigestError, match=r"scenes/scenes-00001\.parquet: its report scenes-00001\.report\.json says "
                                          r"\d+ bytes, CRC-32 00000000, the file is \d+ bytes, CRC-32 [0-9a-f]{8}: "
                                          r"the shard or its report changed after htkit wrote them"):
        open_scenes(d)


def test_another_schema_version_or_run_is_refused_by_name(ht_shards, tmp_path):
    src = ht_shards("forecasting_sample")
    old = shutil.copytree(src, tmp_path / "old")
    m = json.loads((old / "manifest.json").read_text())
    (old / "manifest.json").write_text(json.dumps({**m, "schema": "htkit.scene/1"}))
    with pytest.raises(ManifestError, match=rf"old/manifest\.json: schema 'htkit\.scene/1' \(written by htkit "
                                            rf"{m['htkit_version']}\), this htkit package reads "
                                            rf"{htkit.schema.SCENE_SCHEMA_VERSION}: preprocess again"):
        open_scenes(old)
    lm = json.loads((src / "labels" / "manifest.json").read_text())
    (old / "manifest.json").write_text(json.dumps(m))
    (old / "labels" / "manifest.json").write_text(json.dumps({**lm, "schema": "htkit.label/1"}))
    with pytest.raises(ManifestError, match=r"labels/manifest\.json: schema 'htkit\.label/1' .* label again"):
        open_scenes(old)
    other = shutil.copytree(src, tmp_path / "other")
    report = other / "scenes-00000.report.json"
    r = json.loads(report.read_text())
    r["run_identity"]["identity"]["split"] = "val"
    report.write_text(json.dumps(r))
    with pytest.raises(ManifestError, match=r"scenes-00000\.parquet: written by another run \(split differs\)"):
        open_scenes(other)
    r["run_identity"]["identity"]["split"] = m["split"]
    r["run_identity"]["sha256"] = "0" * 64
    report.write_text(json.dumps(r))
    with pytest.raises(ManifestError, match=r"run identity [0-9a-f]{12} in its Parquet metadata, its report says "
                                            r"000000000000: written by another run"):
        next(open_scenes(other, labels=False).scenes())
    # a label shard's identity holds the dataset and time base as `data`
    relabelled = shutil.copytree(src, tmp_path / "relabelled")
    report = relabelled / "labels" / "labels-00000.report.json"
    r = json.loads(report.read_text())
    assert set(r["run_identity"]["identity"]["data"]) == {"dataset", "time_base"}
    r["run_identity"]["identity"]["data"]["dataset"] = "argoverse2"
    report.write_text(json.dumps(r))
    with pytest.raises(ManifestError, match=r"labels-00000\.parquet: written by another run \(data differs\)"):
        open_labels(relabelled / "labels")


def test_av2_outputs_read_at_their_time_base(av2_shards):
    out = open_scenes(av2_shards)
    assert out.dataset == "argoverse2" and out.time_base == TimeBase(50, 60, {"kind": "regular", "seconds": 0.1})
    n = 0
    for s in out.scenes(columns=["scene_id", "agent_features", "agent_heading", "agent_velocity"], labels=True):
        a = len(s["agent_features"])
        assert s["agent_features"].shape == (a, 50, 4)
        assert s["agent_heading"].shape == (a, 110) and s["agent_velocity"].shape == (a, 110, 2)
        assert len(s["labels"]["agent_index"]) == a
        n += 1
    assert n == 23


def test_womd_outputs_read_at_their_time_base_with_their_details(womd_shards):
    out = open_scenes(womd_shards)
    assert out.dataset == "womd" and out.time_base == TimeBase(11, 80, {"kind": "regular", "seconds": 0.1})
    ids = []
    for s in out.scenes(labels=True):
        a, v = len(s["agent_track_id"]), len(s["lane_id"])
        assert s["agent_features"].shape == (a, 11, 4) and s["agent_future"].shape == (a, 80, 2)
        assert s["agent_heading"].shape == (a, 91) and s["agent_box_size"].shape == (a, 91, 2)
        assert s["vector_signal_state"].shape == (v, 11) and s["vector_road_class"].shape == (v,)
        role, difficulty = s["agent_role"], s["agent_difficulty"]
        k = int((role & 1).sum())                          # the tracks to predict lead the agents
        assert k >= 1 and (role[:k] & 1).all() and not (role[k:] & 1).any()
        assert (difficulty[:k] >= 0).all() and (difficulty[k:] == -1).all()
        sdc = int(np.flatnonzero(role & 2)[0])             # the scene frame is the SDC's
        assert np.abs(s["agent_position"][sdc]).max() < 1e-4 and ((role & 2) != 0).sum() == 1
        assert sdc <= k                                    # right after the tracks to predict, or one of them
        observed = s["agent_history_valid"]
        assert (s["agent_box_size"][:, :11][observed] > 0).all()
        assert set(np.unique(s["vector_signal_state"])) <= set(range(-1, 9))
        assert len(s["labels"]["agent_index"]) == a
        ids.append(s["scene_id"])
    assert ids == ["validation/637f20cafde22ff8", "validation/ee519cf571686d19"]
