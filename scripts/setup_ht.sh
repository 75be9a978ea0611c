#!/usr/bin/env bash
# Extends .venv (scripts/setup_python.sh) with PyTorch for the HT model (htkit.torch, htkit.ht).
# Default: the lightest install that imports and trains on a CPU-only machine, from PyPI alone
# (scripts/requirements-ht.txt, --no-deps: torch + the CUDA libraries libtorch links, no triton,
# no cusolver). HT_TORCH_FULL=1: torch with every dependency it declares (for a GPU machine).
# Measured (2 cores, PyPI, no .venv before): 2,474 MB of wheels, 216 s with setup_python.sh, 4.6 GB .venv; see python/README.md.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_python.sh
stamp=.venv/.requirements-ht.sha256
want=$( (sha256sum scripts/requirements-ht.txt; echo "full=${HT_TORCH_FULL:-0}") | sha256sum | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    if [ "${HT_TORCH_FULL:-0}" = 1 ]; then
        torch_pin=$(grep -E '^torch==' scripts/requirements-ht.txt)
        .venv/bin/python -m pip install --quiet --disable-pip-version-check "$torch_pin"
    else
        .venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps -r scripts/requirements-ht.txt
    fi
    .venv/bin/python -c "import torch; torch.ones(1).sum()"
    echo "$want" > "$stamp"
fi
