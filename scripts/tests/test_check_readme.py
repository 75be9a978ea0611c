"""scripts/check_readme.py runs sh and python blocks in order, skips text blocks and the test
command, and fails at the first block that fails, naming its line."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CHECK = REPO / "scripts" / "check_readme.py"


def run(tmp_path, text):
    readme = tmp_path / "README.md"
    readme.write_text(text)
    return subprocess.run([sys.executable, str(CHECK), str(readme)], capture_output=True, text=True)


def test_blocks_run_in_order_and_text_blocks_do_not(tmp_path):
    marker = tmp_path / "order.txt"
    text = (
        f"```sh\necho one >> {marker}\n```\n"
        f"```text\necho never >> {marker}\n```\n"
        "```sh\nscripts/test.sh\n```\n"
        f"```python\nopen({str(marker)!r}, 'a').write('two\\n')\n```\n"
    )
    p = run(tmp_path, text)
    assert p.returncode == 0, p.stderr
    assert marker.read_text() == "one\ntwo\n"
    assert "all 2 README blocks ran" in p.stdout


def test_a_failing_block_fails_naming_its_line(tmp_path):
    p = run(tmp_path, "intro\n\n```sh\ntrue\n```\n\n```sh\necho oops; false\necho not reached\n```\n")
    assert p.returncode == 1
    assert "README.md:7: ```sh block failed (exit 1)" in p.stderr
    assert "oops" in p.stderr


def test_a_command_of_a_block_that_fails_midway_fails_the_block(tmp_path):
    p = run(tmp_path, "```sh\nfalse\necho after\n```\n")
    assert p.returncode == 1, "bash -e: the first failing command fails the block"


def test_sbatch_stand_in_runs_every_array_task(tmp_path):
    job = tmp_path / "job.sbatch"
    job.write_text("#!/bin/bash\n#SBATCH --array=0-3\n"
                   f"echo $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT >> {tmp_path}/tasks\n")
    p = subprocess.run([str(REPO / "scripts" / "ci" / "sbatch"), "--parsable", str(job)],
                       capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().isdigit()
    assert (tmp_path / "tasks").read_text().split() == ["0/4", "1/4", "2/4", "3/4"]
    job.write_text("#!/bin/bash\n#SBATCH --array=0-1\nexit $SLURM_ARRAY_TASK_ID\n")
    p = subprocess.run([str(REPO / "scripts" / "ci" / "sbatch"), str(job)],
                       capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 1 and "task 1" in p.stderr


def test_the_readmes_label_figures_are_checked_against_the_sample_runs_summary(tmp_path):
    """The README's label counts went stale (N 13 where the labels now give 20): they are checked
    against the summary of the run that makes them, and a figure that differs fails naming both."""
    import json
    sys.path.insert(0, str(REPO / "scripts"))
    import check_readme

    summary = {"all": {"scenes": 194, "agents": 3229, "parked": 478, "classes": {"S": 1116, "N": 20, "D": 162, "F": 222,
               "I": 614, "U": 1095}, "yield_share_of_judged": 0.6082, "yield_share_of_judged_without_parked": 0.4952,
               "negatives_per_positive": 153.01}}
    where = tmp_path / check_readme.LABEL_SUMMARY
    where.parent.mkdir(parents=True)
    where.write_text(json.dumps(summary))
    good = ("Intro.\n\nOn the 194 sample sequences: 3,229 agents, S 1,116 (478 of them parked), N 20, D 162, F 222,\n"
            "I 614, U 1,095 (yield 61 % of the judged agents, 50 % without the parked ones; about 1:153\npositive...")
    assert check_readme.figure_errors(good, tmp_path) == []
    stale = good.replace("N 20", "N 13")
    [e] = check_readme.figure_errors(stale, tmp_path)
    assert "README: On the 194 sample sequences: 3,229 agents, S 1,116 (478 of them parked), N 13," in e, e
    assert "should: On the 194 sample sequences: 3,229 agents, S 1,116 (478 of them parked), N 20," in e, e
    assert check_readme.figure_errors("no figures here", tmp_path) == []
    where.unlink()
    assert "which is not there" in check_readme.figure_errors(good, tmp_path)[0]
    # the repository's README holds the sentence, so it is checked
    assert check_readme.LABEL_SENTENCE.search(" ".join((REPO / "README.md").read_text().split()))


def test_the_readmes_fresh_clone_figures_are_a_measurement_of_every_step(tmp_path):
    """The README's cold-clone timings and disk sizes went stale (a WOMD tools step of 1.2 GB was
    added and never measured): the block is rendered from docs/first_run.json, which a step log of
    test.sh makes; an edited block, a step test.sh has but the measurement lacks, or (in CI) a
    disk size past 30 % of the measured fails, each saying how to measure again."""
    sys.path.insert(0, str(REPO / "scripts"))
    import check_readme
    import readme_figures as rf

    (tmp_path / "scripts").mkdir()
    (tmp_path / "scripts" / "test.sh").write_text('step python_env "env"\nx\nstep ruff "lint"\nstep done "ok"\n')
    log = ("start\t2026-12-25\tload 0.10 0.20 0.30\nstep python_env\t65\nstep ruff\t2\n"
           "total\t67\tload 1.00 1.50 1.20\ndisk target\t754000000\ndisk .venv\t4600000000\n")
    m = rf.parse_log(log)
    assert m["steps"] == {"python_env": 65, "ruff": 2} and m["disk"]["target"] == 754_000_000 and m["total"] == 67
    (tmp_path / "docs").mkdir()
    (tmp_path / rf.MEASUREMENT).write_text(__import__("json").dumps(m))
    block = rf.render(m)
    assert "| `.venv` with the pinned packages (`scripts/setup_python.sh`) | 1 min 5 s |\n| ruff | 2 s |" in block
    assert "Disk afterwards: `target/` 754 MB, `.venv/` 4.6 GB." in block and "**1 min 7 s** in all" in block
    text = f"Intro.\n\n{block}\n\nMore."
    assert rf.errors(text, tmp_path) == [] and check_readme.figure_errors("no figures", tmp_path) == []
    [e] = rf.errors(text.replace("2 s |", "3 s |"), tmp_path)
    assert "not those of docs/first_run.json (edited by hand?)" in e, e
    (tmp_path / "scripts" / "test.sh").write_text('step python_env "env"\nstep ruff "l"\nstep womd_tools "w"\n')
    [e] = rf.errors(text, tmp_path)
    assert "not measured: womd_tools; gone: none" in e and "HTKIT_STEP_LOG=/tmp/steps.tsv .ci/run" in e, e
    (tmp_path / "scripts" / "test.sh").write_text('step python_env "env"\nstep ruff "l"\n')
    (tmp_path / "target").mkdir()
    (tmp_path / "target" / "f").write_bytes(b"x" * 1000)
    [e] = rf.errors(text, tmp_path, measure_disk=True)
    assert e.startswith("`target/` takes 0 MB on this fresh clone, the README says 754 MB (beyond ±30 %)"), e
    # the repository's README has the block, and it is its measurement's rendering
    assert rf.block((REPO / "README.md").read_text()) is not None
    assert rf.errors((REPO / "README.md").read_text(), REPO) == []
