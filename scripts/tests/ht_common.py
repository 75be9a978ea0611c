"""Shared helpers of the HT tests (scripts/tests/test_ht_*.py): shards made with htkit."""

import os
import subprocess
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

try:
    import torch  # noqa: F401
except ImportError as e:  # a clear failure, never a silent skip
    raise ImportError(
        "scripts/tests/test_ht_*.py need PyTorch in .venv: run scripts/setup_ht.sh "
        "(or leave these tests out with --ignore-glob='*test_ht_*')") from e

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))
DATA = REPO.parent / "shared" / "data" / "argoverse1"
BIN = os.environ.get("HTKIT_BIN", str(REPO / "target" / "debug" / "htkit"))
_TMP = Path(tempfile.mkdtemp(prefix="ht-tests-"))


@lru_cache(maxsize=None)
def shards(split: str = "forecasting_sample") -> Path:
    """Scene shards (+ labels/) of a shared split, made once per test session with $HTKIT_BIN."""
    if not Path(BIN).exists():
        raise FileNotFoundError(
            f"htkit binary {BIN} not found: build it (cargo build) or set HTKIT_BIN to it; the HT tests make their shards with it")
    out = _TMP / split
    subprocess.run([BIN, "preprocess", "--csv-dir", str(DATA / "csv" / split), "--map-dir",
                    str(DATA / "maps" / "derived_vector_maps"), "--out", str(out), "--quiet"], check=True)
    subprocess.run([BIN, "label", "--scenes", str(out), "--quiet"], check=True)
    return out
