"""htkit's WOMD motion metrics (the port of motion_metrics.cc) equal Waymo's own op,
`py_metrics_ops.motion_metrics`, on the two shared Scenario TFRecords: every (object type,
measurement step, metric) to 1e-5 (absolute), for several prediction sets scored by both from
the same challenge submission file (a .tar.gz of MotionChallengeSubmission protos):

- random submissions (3 seeds, scripts/womd_official_metrics.py random: 1-6 trajectories per
  object, random confidences, ties): `htkit eval --predictions SUB.tar.gz --scenes S --agents
  target` against the op on SUB;
- cv: `htkit eval --model cv --agents target --submission cv.tar.gz`, its report against the
  op on the cv.tar.gz it wrote;
- a model: the same with tests/fixtures/ht_tiny_womd.onnx (skipped where the file is absent).

And the official side checked on its own: the op on a constant-velocity submission built in
Python from the Scenario protos with htkit cv's speed scales and probabilities against `htkit
eval --model cv`'s report, to the precision that two computations of the same extrapolation
allow (htkit's in the scene frame in float32, this one in the world frame: points a float32
rounding apart, which 80 steps of extrapolation grow to about 1e-4 m).

The op runs in a python with TensorFlow and waymo-open-dataset: $WOMD_TF_PYTHON, else
/work/bench-venv/bin/python (scripts/setup_womd_tools.sh makes it; scripts/bench_womd.sh's
default); the module is skipped where that python cannot import the op. The op has no soft mAP
output: soft_map is not compared. The op takes float32 ground truth, exact for WOMD's positions
but the SDC's (scripts/womd_official_metrics.py): on these scenarios the SDC is not a track to
predict, so only its box in the overlap test is rounded. Run with `-s` to print the tables."""

import json
import os
import subprocess
import tarfile
from pathlib import Path
from typing import NoReturn

import pytest

from scripts.htkit_bin import htkit_bin  # scripts.* importable: conftest.py puts the repository on sys.path

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "womd_official_metrics.py"
WOMD_DATA = REPO.parent / "shared" / "data" / "womd"
SCENARIOS = [WOMD_DATA / f for f in ("motion_data_one_scenario.tfrecord", "womd_scenario_input.tfrecord")]
MODEL = REPO / "tests" / "fixtures" / "ht_tiny_womd.onnx"
BIN = os.environ.get("HTKIT_BIN") or htkit_bin()
DEFAULT_TF_PYTHON = "/work/bench-venv/bin/python"
SEEDS = (1, 2, 3)
METRICS = ("min_ade", "min_fde", "miss_rate", "overlap_rate", "map")
TOL = 1e-5
# The Python cv against htkit's: the same extrapolation computed two ways (module doc).
CV_TOL = {"min_ade": 1e-3, "min_fde": 1e-3, "miss_rate": TOL, "overlap_rate": TOL, "map": TOL}


def no_tools(reason: str) -> NoReturn:
    """Skip, or fail where HTKIT_REQUIRE_WOMD_TOOLS=1 (scripts/test.sh installs the tools)."""
    if os.environ.get("HTKIT_REQUIRE_WOMD_TOOLS") == "1":
        pytest.fail(f"HTKIT_REQUIRE_WOMD_TOOLS=1 but {reason}")
    pytest.skip(reason)


def tf_python() -> str:
    py = os.environ.get("WOMD_TF_PYTHON") or DEFAULT_TF_PYTHON
    probe = ("from waymo_open_dataset.metrics.ops import py_metrics_ops; "
             "from waymo_open_dataset.protos import motion_submission_pb2")
    try:
        run = subprocess.run([py, "-c", probe], capture_output=True, text=True, timeout=300,
                             env={**os.environ, "TF_CPP_MIN_LOG_LEVEL": "2"})
    except (OSError, subprocess.TimeoutExpired) as e:
        no_tools(f"no python with waymo-open-dataset's metrics op at {py} ({e}): set WOMD_TF_PYTHON "
                    "(scripts/setup_womd_tools.sh makes one)")
    if run.returncode != 0:
        last = (run.stderr.strip().splitlines() or ["?"])[-1]
        no_tools(f"{py} cannot import waymo-open-dataset's metrics op ({last}): set WOMD_TF_PYTHON "
                    "(scripts/setup_womd_tools.sh makes one)")
    return py


def official(py: str, *args) -> None:
    run = subprocess.run([py, str(SCRIPT), *map(str, args)], capture_output=True, text=True,
                         env={**os.environ, "TF_CPP_MIN_LOG_LEVEL": "2"})
    assert run.returncode == 0, run.stderr[-4000:]


def htkit_eval(*args) -> tuple[int, str]:
    run = subprocess.run([BIN, "eval", *map(str, args), "--quiet"], capture_output=True, text=True)
    return run.returncode, run.stderr.strip()


HEADER = """[submission]
account_name = "htkit@example.com"
unique_method_name = "parity"
authors = ["htkit"]
affiliation = "htkit"
uses_lidar_data = false
uses_camera_data = false
uses_public_model_pretraining = false
num_model_parameters = "0K"
"""


def bundles(report_dir: Path) -> list[dict]:
    result = json.loads((report_dir / "report.json").read_text())["results"][0]
    return result["motion_metrics"]["bundles"]


def key(row: dict) -> tuple[str, int]:
    return row["object_kind"], row["measurement_step"]


def table(name: str, ours: list[dict], theirs: list[dict]) -> str:
    o, t = {key(r): r for r in ours}, {key(r): r for r in theirs}
    lines = [f"{name}: metric | type | step | htkit | official | |diff|"]
    for k in sorted(set(o) | set(t)):
        for m in METRICS:
            a, b = o.get(k, {}).get(m), t.get(k, {}).get(m)
            d = abs(a - b) if a is not None and b is not None else float("nan")
            lines.append(f"{m} | {k[0]} | {k[1]} | {a} | {b} | {d:.3g}")
    return "\n".join(lines)


def compare(name: str, ours: list[dict], theirs: list[dict], tol: dict[str, float]) -> None:
    print("\n" + table(name, ours, theirs))
    o, t = {key(r): r for r in ours}, {key(r): r for r in theirs}
    assert set(o) == set(t), f"{name}: breakdowns differ: htkit {sorted(o)}, official {sorted(t)}"
    bad = [(k, m, o[k][m], t[k][m]) for k in sorted(o) for m in METRICS if abs(o[k][m] - t[k][m]) > tol[m]]
    assert not bad, f"{name}: (type, step, metric, htkit, official) past the tolerance: {bad}"


@pytest.fixture(scope="module")
def parity(womd_shards, tmp_path_factory) -> dict[str, tuple[list[dict], list[dict]] | str]:
    """Each case's (htkit bundles, the op's rows), or the reason it is skipped. The
    submissions are written first, then the op scores them all in one process."""
    if not all(p.is_file() for p in SCENARIOS):
        pytest.fail(f"{WOMD_DATA}: the shared WOMD Scenario files are missing")
    py = tf_python()
    d = tmp_path_factory.mktemp("womd-parity")
    subs: dict[str, Path] = {}
    ours: dict[str, list[dict] | str] = {}

    randoms = [d / f"random{s}.tar.gz" for s in SEEDS]
    pairs = [a for s, f in zip(SEEDS, randoms, strict=True) for a in ("--seed", s, "--out", f)]
    official(py, "random", *SCENARIOS, *pairs)
    for s, f in zip(SEEDS, randoms, strict=True):
        name = f"random{s}"
        rc, err = htkit_eval("--predictions", f, "--scenes", womd_shards, "--agents", "target", "--out", d / name)
        assert rc == 0, f"htkit eval --predictions {f.name}: {err[-2000:]}"
        subs[name], ours[name] = f, bundles(d / name)

    header = d / "submission.toml"
    header.write_text(HEADER)
    models = {"cv": "cv"}
    if MODEL.is_file():
        models["model"] = str(MODEL)
    else:
        ours["model"] = f"{MODEL.relative_to(REPO)} not found"
    for name, model in models.items():
        f = d / f"{name}.tar.gz"
        rc, err = htkit_eval("--scenes", womd_shards, "--model", model, "--agents", "target", "--submission", f,
                             "--config", header, "--out", d / name)
        assert rc == 0 and tarfile.is_tarfile(f), f"htkit eval --model {name} --submission {f.name}: {err[-2000:]}"
        subs[name], ours[name] = f, bundles(d / name)

    # The official side on its own: a Python cv against htkit's cv report.
    subs["python_cv"] = d / "python_cv.tar.gz"
    official(py, "cv", *SCENARIOS, "--out", subs["python_cv"])
    ours["python_cv"] = ours["cv"]

    scored = {n: f for n, f in subs.items() if not isinstance(ours[n], str)}
    pairs = [a for n, f in scored.items() for a in ("--submission", f, "--out", d / f"{n}.json")]
    official(py, "score", *SCENARIOS, *pairs)
    out: dict[str, tuple[list[dict], list[dict]] | str] = {}
    for n, v in ours.items():
        out[n] = v if isinstance(v, str) else (v, json.loads((d / f"{n}.json").read_text()))
    return out


def check(parity, name: str, tol: dict[str, float]) -> None:
    case = parity[name]
    if isinstance(case, str):
        pytest.skip(case)
    ours, theirs = case
    compare(name, ours, theirs, tol)


@pytest.mark.parametrize("seed", SEEDS)
def test_random_submission_scores_as_the_official_op(parity, seed):
    check(parity, f"random{seed}", dict.fromkeys(METRICS, TOL))


def test_cv_submission_scores_as_the_official_op(parity):
    check(parity, "cv", dict.fromkeys(METRICS, TOL))


def test_model_submission_scores_as_the_official_op(parity):
    check(parity, "model", dict.fromkeys(METRICS, TOL))


def test_official_op_on_a_python_cv_agrees_with_htkit_cv(parity):
    check(parity, "python_cv", CV_TOL)
