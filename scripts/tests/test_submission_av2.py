"""AV2 challenge submissions against av2-api (docs/reference.md §6.3): av2-api's
`ChallengeSubmission.from_parquet` loads the file `htkit eval --submission` writes, the points are
in the city frame, and a file av2-api's own `to_parquet` writes scores in htkit as htkit's does.
Runs where `av2` (PyPI `av2`) is importable, skipped otherwise."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from scripts.htkit_bin import htkit_bin  # scripts.* importable: conftest.py puts the repository on sys.path

submission = pytest.importorskip("av2.datasets.motion_forecasting.eval.submission")

BIN = os.environ.get("HTKIT_BIN") or htkit_bin()
AV2_DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "argoverse2"
TEST_SCENARIO = "0a0af725-fbc3-41de-b969-3be718f694e2"


def htkit(*args):
    p = subprocess.run([BIN, *map(str, args)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return p


def trajectory(out):
    return json.loads((out / "report.json").read_text())["results"][0]["trajectory"]


@pytest.mark.parametrize("agents", ["target", "scored"])
def test_av2_api_loads_the_submission_and_its_points_are_in_the_city_frame(av2_shards, tmp_path, agents):
    f = tmp_path / "sub.parquet"
    htkit("eval", "--scenes", av2_shards, "--model", "cv", "--agents", agents, "--submission", f,
          "--out", tmp_path / "rep", "--quiet")
    sub = submission.ChallengeSubmission.from_parquet(f)  # validates shapes and probabilities
    assert len(sub.predictions) == 23 and TEST_SCENARIO in sub.predictions
    for sid, (probabilities, tracks) in sub.predictions.items():
        assert probabilities.shape == (6,) and np.isclose(probabilities.sum(), 1)
        raw = pd.read_parquet(AV2_DATA / sid / f"scenario_{sid}.parquet")
        focal = raw["focal_track_id"].iloc[0]
        assert focal in tracks and tracks[focal].shape == (6, 60, 2)
        if agents == "target":
            assert list(tracks) == [focal]
        else:
            # Every focal and scored track observed at t = 0, wherever it is (84 in all here).
            scored = set(raw.loc[(raw["object_category"] >= 2) & (raw["timestep"] == 49), "track_id"])
            assert set(tracks) == scored, sid
        # cv's most probable mode (scale 1.0) starts one step ahead of the focal's last observed
        # position, in city coordinates.
        last = raw[(raw["track_id"] == focal) & (raw["timestep"] == 49)][["position_x", "position_y"]].to_numpy()[0]
        assert np.linalg.norm(tracks[focal][0, 0] - last) < 3.0, (sid, tracks[focal][0, 0], last)


def test_a_file_av2_api_writes_scores_as_the_one_htkit_writes(av2_shards, tmp_path):
    f = tmp_path / "htkit.parquet"
    htkit("eval", "--scenes", av2_shards, "--model", "cv", "--agents", "scored", "--submission", f,
          "--out", tmp_path / "model", "--quiet")
    theirs = tmp_path / "av2.parquet"
    submission.ChallengeSubmission.from_parquet(f).to_parquet(theirs)
    for name, file in [("ours", f), ("theirs", theirs)]:
        htkit("eval", "--scenes", av2_shards, "--predictions", file, "--agents", "scored",
              "--out", tmp_path / name, "--quiet")
    model, ours, theirs = (trajectory(tmp_path / n) for n in ("model", "ours", "theirs"))
    for m in ["ade_k1", "fde_k1", "min_ade_k6", "min_fde_k6", "mr_k6", "brier_min_fde_k6"]:
        assert abs(ours[m]["mean"] - theirs[m]["mean"]) < 1e-9, m
        assert abs(model[m]["mean"] - ours[m]["mean"]) < 1e-6, m
