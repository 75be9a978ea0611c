"""The README's figures of a fresh clone's run (time per step of scripts/test.sh, disk after),
made from a measurement so that they cannot drift from it.

    HTKIT_STEP_LOG=/tmp/steps.tsv .ci/run        # on a fresh clone: test.sh logs each step
    python3 scripts/readme_figures.py /tmp/steps.tsv [--note TEXT]

writes docs/first_run.json (the measurement) and the README's block between the markers below
(rendered from it). scripts/check_readme.py then checks, every run, that the README's block is
the rendering of docs/first_run.json, that the measurement has every step test.sh has now (a
step added without measuring it fails), and in CI (a fresh clone: CI set) that the disk the
run takes is within DISK_TOLERANCE of the measured figures.
"""

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MEASUREMENT = Path("docs") / "first_run.json"
BEGIN = "<!-- fresh-clone figures: made by scripts/readme_figures.py from docs/first_run.json; do not edit -->"
END = "<!-- end of fresh-clone figures -->"
# What each step of scripts/test.sh is, for the table (its keys are test.sh's `step KEY`).
STEPS = {
    "python_env": "`.venv` with the pinned packages (`scripts/setup_python.sh`)",
    "ruff": "ruff",
    "fmt_clippy": "`cargo fmt --check`, `cargo clippy` (compiles the dependencies)",
    "cargo_test": "`cargo test --release`: the release build and the Rust tests",
    "install_htkit": "the htkit package into `.venv` (`scripts/install_htkit.sh`)",
    "torch": "PyTorch (`scripts/setup_ht.sh`)",
    "av2_api": "av2-api's metrics (`scripts/setup_av2.sh`)",
    "womd_tools": "WOMD's official tools (`scripts/setup_womd_tools.sh`)",
    "mypy": "mypy",
    "python_tests": "the Python tests",
    "readme": "the README's blocks (among them `scripts/run_sample.sh`)",
    "slurm": "the Slurm job scripts on a one-node Slurm",
}
DISK = ("target", ".venv", ".womd-tools")
DISK_TOLERANCE = 0.3
STEP_KEY = re.compile(r"^\s*step (\w+) ", re.M)


def parse_log(text):
    """The measurement in an HTKIT_STEP_LOG file of scripts/test.sh."""
    m = {"steps": {}, "disk": {}}
    for line in text.splitlines():
        head, *rest = line.split("\t")
        if head == "start":
            m["date"], m["load_start"] = rest[0], rest[1].removeprefix("load ")
        elif head.startswith("step "):
            m["steps"][head[5:]] = int(rest[0])
        elif head == "total":
            m["total"], m["load_end"] = int(rest[0]), rest[1].removeprefix("load ")
        elif head.startswith("disk "):
            m["disk"][head[5:]] = int(rest[0])
    missing = [k for k in ("date", "total") if k not in m]
    if missing:
        raise SystemExit(f"not a complete step log of scripts/test.sh (no {', '.join(missing)}): did the run pass?")
    return m


def duration(s):
    return f"{s // 60} min {s % 60} s" if s >= 60 else f"{s} s"


def size(b):
    return f"{b / 1e9:.1f} GB" if b >= 1e9 else f"{round(b / 1e6)} MB"


def render(m):
    """The README's block (markers included) of measurement `m`."""
    rows = "\n".join(f"| {STEPS.get(k, k)} | {duration(s)} |" for k, s in m["steps"].items())
    disk = ", ".join(f"`{d}/` {size(m['disk'][d])}" for d in DISK if d in m["disk"])
    note = f"; {m['note']}" if m.get("note") else ""
    return (f"{BEGIN}\n"
            f"`.ci/run` (`scripts/test.sh` and a one-node Slurm) on a fresh clone, {m['date']}, on the 2-core "
            f"development machine (load average {m['load_start']} at the start, {m['load_end']} at the end{note}): "
            f"**{duration(m['total'])}** in all.\n\n"
            f"| step of `scripts/test.sh` | time |\n| --- | --- |\n{rows}\n\n"
            f"Disk afterwards: {disk}.\n"
            f"{END}")


def block(text):
    """The README's block of fresh-clone figures, or None."""
    i, j = text.find(BEGIN), text.find(END)
    return text[i:j + len(END)] if i >= 0 and j > i else None


def disk_now(root, dirs):
    out = {}
    for d in dirs:
        if (root / d).is_dir():
            out[d] = int(subprocess.run(["du", "-sb", str(root / d)], capture_output=True, text=True,
                                        check=True).stdout.split()[0])
    return out


def errors(text, root, measure_disk=False):
    """Where the README's fresh-clone figures differ from docs/first_run.json, the measurement from
    the steps scripts/test.sh has, or (measure_disk) the disk from what this checkout takes now."""
    found = block(text)
    if found is None:
        return []
    path = root / MEASUREMENT
    if not path.is_file():
        return [f"the README's fresh-clone figures come from {MEASUREMENT}, which is not there"]
    m = json.loads(path.read_text())
    again = ("measure again: HTKIT_STEP_LOG=/tmp/steps.tsv .ci/run on a fresh clone, then "
             "python3 scripts/readme_figures.py /tmp/steps.tsv")
    out = []
    if found != render(m):
        out.append(f"the README's fresh-clone figures are not those of {MEASUREMENT} (edited by hand?): run "
                   f"python3 scripts/readme_figures.py --render")
    steps = [k for k in STEP_KEY.findall((root / "scripts" / "test.sh").read_text()) if k != "done"]
    if set(steps) != set(m["steps"]):
        new, gone = sorted(set(steps) - set(m["steps"])), sorted(set(m["steps"]) - set(steps))
        out.append(f"{MEASUREMENT} measured other steps than scripts/test.sh has (not measured: "
                   f"{', '.join(new) or 'none'}; gone: {', '.join(gone) or 'none'}): {again}")
    unnamed = [k for k in steps if k not in STEPS]
    if unnamed:
        out.append(f"scripts/readme_figures.py names no step {', '.join(unnamed)} (STEPS)")
    if measure_disk:
        for d, now in disk_now(root, [d for d in DISK if d in m["disk"]]).items():
            was = m["disk"][d]
            if abs(now - was) > DISK_TOLERANCE * was:
                out.append(f"`{d}/` takes {size(now)} on this fresh clone, the README says {size(was)} "
                           f"(beyond ±{round(100 * DISK_TOLERANCE)} %): {again}")
    return out


def write_readme(readme, m):
    text = readme.read_text()
    old = block(text)
    if old is None:
        raise SystemExit(f"{readme}: no block between {BEGIN!r} and {END!r}")
    readme.write_text(text.replace(old, render(m)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log", nargs="?", help="the HTKIT_STEP_LOG of a fresh clone's .ci/run")
    ap.add_argument("--note", default="", help="what else ran beside it, etc.: shown after the load average")
    ap.add_argument("--render", action="store_true", help="only render docs/first_run.json into the README")
    a = ap.parse_args()
    path = ROOT / MEASUREMENT
    if a.render or not a.log:
        m = json.loads(path.read_text())
    else:
        m = parse_log(Path(a.log).read_text())
        if a.note:
            m["note"] = a.note
        path.write_text(json.dumps(m, indent=2) + "\n")
        print(f"wrote {MEASUREMENT}")
    write_readme(ROOT / "README.md", m)
    print("wrote the README's fresh-clone figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
