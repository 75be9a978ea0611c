"""The scripts run htkit where cargo put it: scripts/htkit_bin.sh (and scripts/htkit_bin.py, which
runs it) follows $CARGO_TARGET_DIR, a relative one taken from the repository root, and a cargo
config's build.target-dir, else <repo>/target; the Slurm job scripts take $HTKIT_BIN first;
check_readme.py runs the README's `target/release/htkit` as that path. No build: a fake htkit
(a shell script that echoes) stands in."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from scripts.htkit_bin import htkit_bin

REPO = Path(__file__).resolve().parents[2]
HELPER = REPO / "scripts" / "htkit_bin.sh"
BASH = shutil.which("bash")


def fake_htkit(target_dir: Path, profile: str = "release", says: str = "fake htkit") -> Path:
    b = target_dir / profile / "htkit"
    b.parent.mkdir(parents=True, exist_ok=True)
    b.write_text(f'#!/bin/sh\necho "{says} $*"\n')
    b.chmod(0o755)
    return b


def clean_env(tmp_path: Path, **extra) -> dict:
    """No target-dir setting from the caller's environment or ~/.cargo/config.toml."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("CARGO_TARGET_DIR", "CARGO_BUILD_TARGET_DIR", "HTKIT_BIN")}
    home = tmp_path / "cargo-home"
    home.mkdir(exist_ok=True)
    if shutil.which("cargo"):
        env["CARGO_HOME"] = str(home)
    env.update(extra)
    return env


def helper(env, *args, cwd=REPO) -> str:
    p = subprocess.run([BASH, str(HELPER), *args], env=env, cwd=cwd, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return p.stdout.strip()


def without_cargo(tmp_path: Path, env: dict) -> dict:
    """PATH holding only what the helper needs besides cargo."""
    bin_ = tmp_path / "bin-no-cargo"
    bin_.mkdir(exist_ok=True)
    for tool in ("dirname", "sed"):
        if not (bin_ / tool).exists():
            (bin_ / tool).symlink_to(shutil.which(tool))
    return {**env, "PATH": str(bin_)}


def test_cargo_target_dir_is_followed_and_its_binary_runs(tmp_path):
    fake = fake_htkit(tmp_path / "tgt")
    env = clean_env(tmp_path, CARGO_TARGET_DIR=str(tmp_path / "tgt"))
    assert helper(env) == str(fake)
    assert subprocess.run([helper(env), "--version"], capture_output=True, text=True).stdout == "fake htkit --version\n"
    assert helper(env, "debug") == str(tmp_path / "tgt" / "debug" / "htkit")


def test_unset_is_the_repository_target(tmp_path):
    env = clean_env(tmp_path)
    assert helper(env) == str(REPO / "target" / "release" / "htkit")
    assert helper(env, cwd=tmp_path) == str(REPO / "target" / "release" / "htkit"), "wherever it is run from"


def test_a_relative_cargo_target_dir_is_taken_from_the_repository_root(tmp_path):
    env = clean_env(tmp_path, CARGO_TARGET_DIR="build-elsewhere")
    assert helper(env, cwd=tmp_path) == str(REPO / "build-elsewhere" / "release" / "htkit")


def test_without_cargo_the_same_rule(tmp_path):
    env = without_cargo(tmp_path, clean_env(tmp_path))
    assert helper(env) == str(REPO / "target" / "release" / "htkit")
    assert helper({**env, "CARGO_TARGET_DIR": str(tmp_path / "tgt")}) == str(tmp_path / "tgt" / "release" / "htkit")
    assert helper({**env, "CARGO_TARGET_DIR": "rel"}, cwd=tmp_path) == str(REPO / "rel" / "release" / "htkit")


@pytest.mark.skipif(shutil.which("cargo") is None, reason="no cargo: build.target-dir is read by cargo metadata")
def test_build_target_dir_of_a_cargo_config(tmp_path):
    env = clean_env(tmp_path)
    (Path(env["CARGO_HOME"]) / "config.toml").write_text(f'[build]\ntarget-dir = "{tmp_path / "cfg"}"\n')
    assert helper(env) == str(tmp_path / "cfg" / "release" / "htkit")
    assert helper({**env, "CARGO_TARGET_DIR": str(tmp_path / "tgt")}) == str(tmp_path / "tgt" / "release" / "htkit")


def test_python_side_agrees(tmp_path, monkeypatch):
    for k, v in clean_env(tmp_path, CARGO_TARGET_DIR=str(tmp_path / "tgt")).items():
        monkeypatch.setenv(k, v)
    assert htkit_bin() == str(tmp_path / "tgt" / "release" / "htkit")
    assert htkit_bin("debug") == str(tmp_path / "tgt" / "debug" / "htkit")


def test_slurm_job_scripts_take_htkit_bin_then_cargo_target_dir(tmp_path):
    fake_htkit(tmp_path / "tgt", says="from target dir")
    other = fake_htkit(tmp_path / "other", says="from HTKIT_BIN")
    env = clean_env(tmp_path, CARGO_TARGET_DIR=str(tmp_path / "tgt"))
    job = REPO / "scripts" / "slurm" / "merge.sbatch"
    p = subprocess.run([BASH, str(job), "out/x"], env=env, cwd=REPO, capture_output=True, text=True)
    assert (p.returncode, p.stdout) == (0, "from target dir merge out/x\n"), p.stderr
    p = subprocess.run([BASH, str(job), "out/x"], env={**env, "HTKIT_BIN": str(other)}, cwd=REPO,
                       capture_output=True, text=True)
    assert (p.returncode, p.stdout) == (0, "from HTKIT_BIN merge out/x\n"), p.stderr


def test_check_readme_runs_the_readme_binary_where_cargo_put_it(tmp_path):
    fake_htkit(tmp_path / "tgt")
    readme = tmp_path / "README.md"
    readme.write_text(f"```sh\ntarget/release/htkit merge out/x > {tmp_path / 'said'}\n```\n")
    env = clean_env(tmp_path, CARGO_TARGET_DIR=str(tmp_path / "tgt"))
    p = subprocess.run([sys.executable, str(REPO / "scripts" / "check_readme.py"), str(readme)],
                       env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "said").read_text() == "fake htkit merge out/x\n"
