"""Shared helpers of the HT tests (scripts/tests/test_ht_*.py). Import it before torch: without
PyTorch in .venv the HT test modules are skipped with the reason below (HT_REQUIRE_TORCH=1
turns that into a failure, for CI). Their shards come from the `ht_shards` fixture
(conftest.py: made with $HTKIT_BIN in pytest's temporary directory)."""

import os
import sys
from pathlib import Path

import pytest

REASON = "PyTorch is not in .venv: run scripts/setup_ht.sh to run the HT tests (scripts/ht/README.md)"
if os.environ.get("HT_REQUIRE_TORCH") == "1":
    import torch  # noqa: F401  (an ImportError here is the failure asked for)
else:
    pytest.importorskip("torch", reason=REASON)

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
from scripts.htkit_bin import htkit_bin  # noqa: E402  (needs REPO on sys.path)

BIN = os.environ.get("HTKIT_BIN") or htkit_bin("debug")
