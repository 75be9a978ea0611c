"""Fixtures of the Python tests. `ht_shards(split, row_group_size=None)`: scene shards + labels/
of a split of ../shared/data/argoverse1, made once per session with $HTKIT_BIN (default
target/release/htkit) under pytest's temporary directory."""

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DATA = REPO.parent / "shared" / "data" / "argoverse1"


@pytest.fixture(scope="session")
def ht_shards(tmp_path_factory):
    bin_ = os.environ.get("HTKIT_BIN", str(REPO / "target" / "release" / "htkit"))
    made = {}

    def get(split: str = "forecasting_sample", row_group_size: int | None = None) -> Path:
        key = (split, row_group_size)
        if key in made:
            return made[key]
        if not Path(bin_).exists():
            pytest.fail(f"htkit binary {bin_} not found: build it (cargo build) or set HTKIT_BIN; "
                        "the HT tests make their shards with it")
        if not (DATA / "csv" / split).is_dir():
            pytest.fail(f"{DATA / 'csv' / split} not found: the tests need ../shared/data beside the repository")
        base = tmp_path_factory.mktemp(f"ht-{split}")
        cmd = [bin_, "preprocess", "--csv-dir", str(DATA / "csv" / split),
               "--map-dir", str(DATA / "maps" / "derived_vector_maps"), "--out", str(base / "scenes"), "--quiet"]
        if row_group_size is not None:
            (base / "htkit.toml").write_text(f"[output]\nrow_group_size = {row_group_size}\n")
            cmd += ["--config", str(base / "htkit.toml")]
        subprocess.run(cmd, check=True)
        subprocess.run([bin_, "label", "--scenes", str(base / "scenes"), "--quiet"], check=True)
        made[key] = base / "scenes"
        return made[key]

    return get
