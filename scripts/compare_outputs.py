"""Compares two output trees of scripts/outputs_digest.sh column by column.

    .venv/bin/python scripts/compare_outputs.py OLD_DIR NEW_DIR

Where the byte digests of two builds differ (new metadata keys, a renamed config key), this
says whether the data did: every Parquet file's columns are compared value by value (a column
only one side has is listed as added or removed; its values are not compared), its key-value
metadata key by key, and every JSON file key by key after the timings are blanked. Other files
are compared as bytes. Exit 0 when every shared column and value is equal, else 1.

scripts/outputs_digest.sh blanks the timings with this module's `scrub` and `blank_timings`
(pyarrow is imported only where Parquet is compared, so a bare python3 can use them).
"""

from __future__ import annotations

import json
import math
import os
import re
import sys

VOLATILE = ("seconds", "per_second", "peak_rss", "inference")
TIMING = re.compile(rb"[0-9.]+ (s|ms|scenes/s|sequences/s|MiB)\b")


def blank_timings(text: bytes) -> bytes:
    """Durations, throughputs and memory figures in a text output, blanked."""
    return TIMING.sub(b"<t>", text)


def kv_metadata(path):
    """A Parquet file's key-value metadata as text, the embedded Arrow schema left out."""
    import pyarrow.parquet as pq

    meta = pq.read_metadata(path).metadata or {}
    return {k.decode(): v.decode() for k, v in meta.items() if k != b"ARROW:schema"}


def scrub(v):
    if isinstance(v, dict):
        return {k: (None if any(w in k for w in VOLATILE) else scrub(x)) for k, x in v.items()}
    if isinstance(v, list):
        return [scrub(x) for x in v]
    return v


def flat(v, prefix=""):
    """{dotted.key: leaf} of a JSON value."""
    out = {}
    if isinstance(v, dict):
        for k, x in v.items():
            out.update(flat(x, f"{prefix}{k}."))
    elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
        for i, x in enumerate(v):
            out.update(flat(x, f"{prefix}{i}."))
    else:
        out[prefix.rstrip(".")] = v
    return out


def compare_json(a, b, name, root_a, root_b):
    fa = flat(scrub(json.loads(a.replace(root_a.encode(), b"<out>"))))
    fb = flat(scrub(json.loads(b.replace(root_b.encode(), b"<out>"))))
    notes, same = [], True
    for k in sorted(set(fa) | set(fb)):
        if k not in fb:
            notes.append(f"{name}: key {k} removed")
        elif k not in fa:
            notes.append(f"{name}: key {k} added")
        elif fa[k] != fb[k]:
            notes.append(f"{name}: {k}: {fa[k]!r} -> {fb[k]!r}")
            same = False
    return same, notes


def same_values(a, b):
    """Equal values, NaN equal to NaN (Arrow's equals says NaN != NaN), nested lists too."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_values(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def compare_parquet(pa_, pb_, name):
    import pyarrow.parquet as pq

    ta, tb = pq.read_table(pa_), pq.read_table(pb_)
    notes, same = [], True
    if ta.num_rows != tb.num_rows:
        return False, [f"{name}: {ta.num_rows} rows -> {tb.num_rows}"]
    for c in ta.column_names:
        if c not in tb.column_names:
            notes.append(f"{name}: column {c} removed")
            same = False
        elif not ta.column(c).equals(tb.column(c)) and not same_values(ta.column(c).to_pylist(),
                                                                        tb.column(c).to_pylist()):
            notes.append(f"{name}: column {c} differs")
            same = False
    notes += [f"{name}: column {c} added" for c in tb.column_names if c not in ta.column_names]
    ma, mb = kv_metadata(pa_), kv_metadata(pb_)
    for k in sorted(set(ma) | set(mb)):
        if k not in mb:
            notes.append(f"{name}: metadata {k} removed")
        elif k not in ma:
            notes.append(f"{name}: metadata {k} added: {mb[k][:120]}")
        elif ma[k] != mb[k]:
            notes.append(f"{name}: metadata {k}: {ma[k][:80]} -> {mb[k][:80]}")
    return same, notes


def main(a_root, b_root):
    files = set()
    for root in (a_root, b_root):
        for d, _, fs in os.walk(root):
            files |= {os.path.relpath(os.path.join(d, f), root) for f in fs}
    ok = True
    for rel in sorted(files):
        pa_, pb_ = os.path.join(a_root, rel), os.path.join(b_root, rel)
        if not os.path.exists(pb_):
            print(f"{rel}: removed")
            ok = False
            continue
        if not os.path.exists(pa_):
            print(f"{rel}: added")
            continue
        a, b = open(pa_, "rb").read(), open(pb_, "rb").read()
        if a == b:
            continue
        if rel.endswith(".parquet"):
            same, notes = compare_parquet(pa_, pb_, rel)
        elif rel.endswith(".json"):
            same, notes = compare_json(a, b, rel, os.path.abspath(a_root), os.path.abspath(b_root))
        else:
            ta = blank_timings(a.replace(os.path.abspath(a_root).encode(), b""))
            tb = blank_timings(b.replace(os.path.abspath(b_root).encode(), b""))
            same, notes = ta == tb, [] if ta == tb else [f"{rel}: bytes differ"]
        for n in notes:
            print(n)
        ok &= same
    print("same values" if ok else "VALUES DIFFER")
    return 0 if ok else 1


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
