"""Runs every command of README.md as written, from the repository root, in the README's order.

    .venv/bin/python scripts/check_readme.py [README.md]

Fenced blocks marked ```sh run in bash (-e -o pipefail), blocks marked ```python in this
Python (.venv's, with pyarrow); blocks marked ```text are templates (a real download's paths)
and are not run. The test command itself (`scripts/test.sh`, which calls this) is skipped.
scripts/ci/sbatch stands in for sbatch (it runs an array job's tasks one after another, so a
block's jobs are done when the block is); scripts/ci/slurm_test.sh runs the same job scripts
on a real Slurm. The README writes the binary as `target/release/htkit`; where cargo puts it
elsewhere ($CARGO_TARGET_DIR, a cargo config's build.target-dir: scripts/htkit_bin.sh), the
blocks run with that path in its place. Prints each block's time; exits 1 at the first block
that fails, with its text and output.

Then the README's figures are checked against what made them, so that they cannot drift: the
label counts of the 194 sample sequences ("On the 194 sample sequences: 3,229 agents, S …")
against out/numbered_1_to_200/labels/summary.json, which the blocks (scripts/run_sample.sh)
write; a figure that differs fails the check, printing the sentence as it should read. And the
fresh-clone figures (time per step, disk) against their measurement, docs/first_run.json
(scripts/readme_figures.py: the README's block its rendering, every step of test.sh measured,
and in CI the disk this fresh clone takes within 30 % of the measured).
"""

import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import readme_figures
from htkit_bin import htkit_bin

ROOT = Path(__file__).resolve().parent.parent
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", re.S | re.M)
SKIP = {"scripts/test.sh"}
AS_WRITTEN = "target/release/htkit"
# The README's `target/release/htkit` as a command or argument (not ./target/..., not a longer path).
AS_WRITTEN_RE = re.compile(r"(?<![\w./-])target/release/htkit(?![\w./-])")


# Where the figures of the README come from: the label summary of the sample run.
LABEL_SUMMARY = Path("out") / "numbered_1_to_200" / "labels" / "summary.json"
LABEL_SENTENCE = re.compile(r"On the \d[\d,]* sample sequences: .*? about 1:\d+")


def label_sentence(summary):
    """The README's sentence of label counts, from a label summary (`htkit label`'s summary.json)."""
    a = summary["all"]
    c = a["classes"]
    pct = lambda x: f"{round(100 * x)} %"   # noqa: E731
    return (f"On the {a['scenes']:,} sample sequences: {a['agents']:,} agents, S {c['S']:,} ({a['parked']:,} of them "
            f"parked), N {c['N']:,}, D {c['D']:,}, F {c['F']:,}, I {c['I']:,}, U {c['U']:,} (yield "
            f"{pct(a['yield_share_of_judged'])} of the judged agents, {pct(a['yield_share_of_judged_without_parked'])} "
            f"without the parked ones; about 1:{round(a['negatives_per_positive'])}")


def figure_errors(text, root, measure_disk=False):
    """Where the README's figures differ from the outputs they come from (none: an empty list):
    the label counts, and the fresh-clone figures (scripts/readme_figures.py; measure_disk: with
    the disk this checkout takes now). A README without the label sentence has nothing to check
    there; one whose summary is missing does."""
    return readme_figures.errors(text, root, measure_disk) + label_errors(text, root)


def label_errors(text, root):
    flat = " ".join(text.split())
    found = LABEL_SENTENCE.search(flat)
    if not found:
        return []
    path = root / LABEL_SUMMARY
    if not path.is_file():
        return [f"the README's label counts come from {LABEL_SUMMARY}, which is not there (run scripts/run_sample.sh)"]
    import json
    want = label_sentence(json.loads(path.read_text()))
    if found.group(0) != want:
        return [f"the README's label counts differ from {LABEL_SUMMARY}:\n  README: {found.group(0)}\n  should: {want}"]
    return []


def blocks(text):
    """(language, body, line) of each fenced block."""
    for m in FENCE.finditer(text):
        yield m.group(1), m.group(2), text.count("\n", 0, m.start()) + 1


def main():
    readme = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "README.md"
    env = dict(os.environ)
    env["PATH"] = f"{ROOT / 'scripts' / 'ci'}{os.pathsep}{env['PATH']}"
    built = htkit_bin()
    moved = Path(built) != ROOT / AS_WRITTEN
    ran = 0
    for lang, body, line in blocks(readme.read_text()):
        if lang not in ("sh", "python") or body.strip() in SKIP:
            continue
        run = AS_WRITTEN_RE.sub(lambda _: shlex.quote(built), body) if lang == "sh" and moved else body
        cmd = ["bash", "-euo", "pipefail", "-c", run] if lang == "sh" else [sys.executable, "-c", run]
        t = time.monotonic()
        p = subprocess.run(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        took = time.monotonic() - t
        first = body.strip().splitlines()[0]
        if p.returncode != 0:
            note = f"(run with {AS_WRITTEN} = {built})\n" if run != body else ""
            print(f"README.md:{line}: ```{lang} block failed (exit {p.returncode}) after {took:.1f} s:\n{body}\n"
                  f"{note}--- output:\n{p.stdout[-6000:]}", file=sys.stderr)
            sys.exit(1)
        print(f"README.md:{line}: ok in {took:6.1f} s  {first[:90]}")
        ran += 1
    if ran == 0:
        print(f"{readme}: no ```sh or ```python block found", file=sys.stderr)
        sys.exit(1)
    print(f"all {ran} README blocks ran")
    # In CI (a fresh clone) the disk its run takes is checked too: a workstation's target/ holds
    # every build it has made.
    errors = figure_errors(readme.read_text(), ROOT, measure_disk=bool(os.environ.get("CI")))
    for e in errors:
        print(f"{readme}: {e}", file=sys.stderr)
    if errors:
        sys.exit(1)


if __name__ == "__main__":
    main()
