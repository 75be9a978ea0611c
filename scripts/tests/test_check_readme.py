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
