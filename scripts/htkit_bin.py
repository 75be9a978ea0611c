"""Where cargo puts htkit, for the Python scripts and tests: `htkit_bin(profile)` is the path
scripts/htkit_bin.sh prints (cargo's own target directory: $CARGO_TARGET_DIR, a cargo config's
build.target-dir, else <repo>/target; then PROFILE/htkit). Callers that accept $HTKIT_BIN look
at it first."""

import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent / "htkit_bin.sh"


def htkit_bin(profile: str = "release") -> str:
    return subprocess.run(["bash", str(SCRIPT), profile], check=True, capture_output=True, text=True).stdout.strip()
