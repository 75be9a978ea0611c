"""htkit for Python: the readers of htkit's outputs and the HT model that trains on them.

- `htkit.shards`: open a scene or label output through its manifest (dataset, time base, schema
  version), every shard checked against its size and CRC-32; scenes as numpy arrays, labels
  joined to them.
- `htkit.schema`: the scene and label layouts and the model contract this htkit writes and scores
  (the relation names, the maneuver class order), from the package's schema files.
- `htkit.torch`: the PyTorch Dataset and collate (needs PyTorch, `pip install htkit[torch]`).
- `htkit.ht`: the HT model, its losses, `python -m htkit.ht.train` and `python -m htkit.ht.export`.

The `htkit` command (preprocess, label, eval, show, ...) is installed beside this package, in the
same environment's bin/ (`htkit.binary()` finds it).
"""

from __future__ import annotations

import os
import shutil
import sys
import sysconfig
from importlib import metadata
from pathlib import Path

try:
    __version__ = metadata.version("htkit")
except metadata.PackageNotFoundError:   # imported from a source tree that was not installed
    __version__ = "0+unknown"


def torch_missing(module: str, error: ModuleNotFoundError) -> ModuleNotFoundError:
    """The error of importing `module` (htkit.torch, htkit.ht) where PyTorch is not installed:
    what to install, in which environment; any other missing module is `error` itself."""
    if error.name != "torch":
        return error
    return ModuleNotFoundError(
        f"{module} needs PyTorch, which this environment ({sys.prefix}) does not have: "
        f"pip install 'htkit[torch]' (PyPI's torch, with its CUDA libraries), or, in a clone of the "
        f"repository on a CPU-only machine, scripts/setup_ht.sh (a CPU-only torch, smaller)", name="torch")


def binary() -> str | None:
    """The htkit command to run: $HTKIT_BIN when set, else the one installed with this package
    (this environment's scripts directory), else the first on PATH; None when there is none."""
    explicit = os.environ.get("HTKIT_BIN")
    if explicit:
        return explicit
    beside = Path(sysconfig.get_path("scripts")) / "htkit"
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("htkit")


__all__ = ["__version__", "binary", "torch_missing"]
