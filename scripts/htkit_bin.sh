#!/usr/bin/env bash
# Prints the path of the htkit binary where cargo puts it for this repository:
#   scripts/htkit_bin.sh [PROFILE]          # PROFILE: release (default) or debug
# i.e. <target dir>/PROFILE/htkit, the target dir being the one cargo itself reports
# (`cargo metadata`: $CARGO_TARGET_DIR, else $CARGO_BUILD_TARGET_DIR, else build.target-dir of
# a cargo config, else <repo>/target; about 15 ms). Without cargo (a Slurm node, a cron job) the
# same variables are used, a relative one taken from the repository root (where the scripts
# run cargo), else <repo>/target. Every script under scripts/ runs htkit from here; the
# Python side is scripts/htkit_bin.py. It checks nothing: the binary may not be built yet.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
dir=
if meta=$(cd "$root" && cargo metadata --format-version 1 --no-deps 2> /dev/null); then
    # One line of JSON; a path with a quote or a backslash in it does not match (fallback below).
    dir=$(sed -n 's/.*"target_directory":"\([^"\\]*\)".*/\1/p' <<< "$meta")
fi
if [ -z "$dir" ]; then
    dir=${CARGO_TARGET_DIR:-${CARGO_BUILD_TARGET_DIR:-target}}
    case $dir in /*) ;; *) dir=$root/$dir ;; esac
fi
printf '%s/%s/htkit\n' "$dir" "${1:-release}"
