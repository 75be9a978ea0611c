#!/usr/bin/env python3
"""The motion-prediction challenge's metrics by Waymo's own op, for the parity test of htkit's
port (python/tests/test_womd_metrics_parity.py); and submissions to score with both.

    PY scripts/womd_official_metrics.py score SCENARIO_FILE... --submission SUB --out METRICS.json [...]
    PY scripts/womd_official_metrics.py random SCENARIO_FILE... --seed S --out SUB.tar.gz [...]
    PY scripts/womd_official_metrics.py cv SCENARIO_FILE... --out SUB.tar.gz
    PY scripts/womd_official_metrics.py points POINTS.json SCENARIO_FILE... --out SUB.tar.gz

PY: a python with TensorFlow and waymo-open-dataset (scripts/setup_womd_tools.sh; the test
finds it as $WOMD_TF_PYTHON). SCENARIO_FILE: Scenario TFRecords (read with
tf.data.TFRecordDataset, decoded with scenario_pb2). SUBMISSION: a .tar.gz whose members are
serialized MotionChallengeSubmission protos (motion_submission.proto, the challenge's format),
or one such proto as a bare file. `--submission`/`--out` (score) and `--seed`/`--out` (random)
may be repeated, in pairs: one process (TensorFlow's start-up, the scenarios read) for all.

`score`: `py_metrics_ops.motion_metrics` (the TensorFlow op over `motion_metrics.cc`) with the
challenge's configuration (`CHALLENGE_CONFIG`, = `GetChallengeConfig()` of motion_metrics.cc),
every scenario in one call, so that the op pools mAP's samples over all of them, as htkit pools
over a run. The op's inputs:

- `ground_truth_trajectory` [B, A, 91, 7] (x, y, length, width, heading, vx, vy) and
  `ground_truth_is_valid` [B, A, 91]: batch item b = scenario b, every track of it (the overlap
  test measures against all of them; the op keeps the tracks valid at some step), padded with
  invalid tracks to the largest scenario's A. float32, as the op takes them: WOMD's
  positions are float32 values widened to double, exact, except the SDC's track
  (sdc_track_index), whose positions carry more digits and are rounded here (by up to 2.4e-4 m
  on the shared scenarios). Where the SDC is a track to predict, the op's figures are then those
  of the rounded truth (a warning says so) and differ from a double-precision computation (the
  challenge server's C++ on the Scenario protos, htkit's port) by up to that over the count of
  objects; elsewhere only its box in the overlap test is off by that much.
- `object_type` [B, A]: the Scenario's Track.ObjectType numbers as they are (the op casts them
  back to that enum: 1 vehicle, 2 pedestrian, 3 cyclist).
- `object_id` [B, A]: the track's index in its scenario, not its id. The ids are used only to
  tell objects apart within a scenario (the overlap test skips the object itself), where the
  index does as well; and the op's tensor parser reads `object_id(b, id)` to fill
  objects_of_interest (ops/utils.cc: a track id used as a column), out of bounds with WOMD's ids
  (no metric reads objects_of_interest: the figures are the same with the ids, tried).
- `prediction_ground_truth_indices` [B, M, 1] and its mask: the scenario's tracks_to_predict,
  each a prediction group of one object (the single-object challenge); every one must have a
  prediction in the submission (the challenge refuses a submission without).
- `prediction_trajectory` [B, M, K, 1, 16, 2], `prediction_score` [B, M, K]: each object's
  trajectories in the order of the submission, the first 6 (max_predictions: the op uses no
  more), K the most any object has. An object with fewer is padded with trajectories 10 km off
  its own first one, confidence 0: never the least displacement, never a match, never the most
  confident (the confidences must then be positive: checked), and in mAP false positives that
  rank after every real sample of the bucket, which leaves the interpolated AP as it is.
- `scenario_id` [B]: the scenario ids (the op groups a batch by them).

Writes a JSON list of {object_kind, measurement_step, min_ade, min_fde, miss_rate,
overlap_rate, map, soft_map} (htkit's report's names), one per breakdown the op fills (the op's
breakdowns are `config_util_py.get_breakdown_names_from_motion_config`'s: TYPE_VEHICLE_5, ...;
a type without objects gets -1 there and is left out here). `soft_map` is null: the op's five
outputs do not include the soft mAP (motion_metrics.cc computes it; the op drops it).

`random`: a plausible random submission for every track to predict: for each, 1 to 6
trajectories (6 two times in three) extrapolating the current velocity with a random speed scale
and turn, random-walk noise growing with time, now and then one near the true future; random
positive confidences (rounded to 0.1 for some objects, so that ties occur). `cv`: constant
velocity from the last observed step (the displacement from step 9 to 10), 6 modes with htkit
cv's speed scales and probabilities (src/predict/baselines.rs), most probable first.
`points`: the trajectories of POINTS.json, {scenario id: {object id: [[confidence, [[x, y] x 16]],
...]}} (world frame), for the tracks to predict (each must be there). All three write one member
per scenario, `submission.binproto-0000i-of-0000n`.
"""

import argparse
import io
import json
import os
import sys
import tarfile
from pathlib import Path

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")  # TF's start-up banner off

import numpy as np  # noqa: E402
import tensorflow as tf  # noqa: E402
from google.protobuf import text_format  # noqa: E402
from waymo_open_dataset.metrics.ops import py_metrics_ops  # noqa: E402
from waymo_open_dataset.metrics.python import config_util_py  # noqa: E402
from waymo_open_dataset.protos import motion_metrics_pb2, motion_submission_pb2, scenario_pb2  # noqa: E402

CHALLENGE_CONFIG = """
track_steps_per_second: 10
prediction_steps_per_second: 2
track_history_samples: 10
track_future_samples: 80
speed_lower_bound: 1.4
speed_upper_bound: 11.0
speed_scale_lower: 0.5
speed_scale_upper: 1.0
step_configurations { measurement_step: 5 lateral_miss_threshold: 1.0 longitudinal_miss_threshold: 2.0 }
step_configurations { measurement_step: 9 lateral_miss_threshold: 1.8 longitudinal_miss_threshold: 3.6 }
step_configurations { measurement_step: 15 lateral_miss_threshold: 3.0 longitudinal_miss_threshold: 6.0 }
max_predictions: 6
"""
KINDS = {
    scenario_pb2.Track.TYPE_VEHICLE: "vehicle",
    scenario_pb2.Track.TYPE_PEDESTRIAN: "pedestrian",
    scenario_pb2.Track.TYPE_CYCLIST: "cyclist",
}
STATES, CURRENT, POINTS, K = 91, 10, 16, 6
PREDICTION_STEPS = [CURRENT + 5 * (i + 1) for i in range(POINTS)]  # track steps 15, 20, ..., 90
CV_SCALES = [1.0, 0.9, 1.1, 0.75, 1.25, 0.5]  # htkit's cv (src/predict/baselines.rs), most probable first
CV_PROBABILITIES = [0.5, 0.1, 0.1, 0.1, 0.1, 0.1]
PAD_OFFSET = 1e4


def challenge_config() -> motion_metrics_pb2.MotionMetricsConfig:
    return text_format.Parse(CHALLENGE_CONFIG, motion_metrics_pb2.MotionMetricsConfig())


def read_scenarios(files: list[str]) -> list[scenario_pb2.Scenario]:
    out = []
    for record in tf.data.TFRecordDataset(files):
        out.append(scenario_pb2.Scenario.FromString(record.numpy()))
    if len({s.scenario_id for s in out}) != len(out):
        sys.exit("a scenario id occurs twice: the op would merge those scenarios")
    return out


def read_submission(path: str) -> dict[str, dict[int, list[tuple[float, np.ndarray]]]]:
    """scenario id -> object id -> [(confidence, points (16, 2) float32)], in the file's order."""
    blobs = []
    if tarfile.is_tarfile(path):
        with tarfile.open(path, "r:*") as tar:
            for member in tar.getmembers():
                if member.isfile():
                    f = tar.extractfile(member)
                    assert f is not None
                    blobs.append(f.read())
    else:
        blobs.append(Path(path).read_bytes())
    out: dict[str, dict[int, list[tuple[float, np.ndarray]]]] = {}
    for blob in blobs:
        sub = motion_submission_pb2.MotionChallengeSubmission.FromString(blob)
        if sub.submission_type not in (0, motion_submission_pb2.MotionChallengeSubmission.MOTION_PREDICTION):
            sys.exit(f"{path}: submission_type {sub.submission_type}, not MOTION_PREDICTION")
        for sp in sub.scenario_predictions:
            if sp.WhichOneof("prediction_set") != "single_predictions":
                sys.exit(f"{path}: scenario {sp.scenario_id} has no single_predictions")
            objs = out.setdefault(sp.scenario_id, {})
            for p in sp.single_predictions.predictions:
                if p.object_id in objs:
                    sys.exit(f"{path}: object {p.object_id} of scenario {sp.scenario_id} predicted twice")
                objs[p.object_id] = [
                    (float(t.confidence), np.stack([np.asarray(t.trajectory.center_x, np.float32),
                                                    np.asarray(t.trajectory.center_y, np.float32)], axis=-1))
                    for t in p.trajectories
                ]
    return out


def op_inputs(scenarios, submission) -> dict[str, np.ndarray]:
    """The op's tensors, every scenario one batch item (module doc)."""
    b_n = len(scenarios)
    a_n = max(len(s.tracks) for s in scenarios)
    m_n = max(len(s.tracks_to_predict) for s in scenarios)
    groups = []
    for s in scenarios:
        preds = submission.get(s.scenario_id)
        if preds is None:
            sys.exit(f"scenario {s.scenario_id}: not in the submission")
        g = []
        for r in s.tracks_to_predict:
            tid = s.tracks[r.track_index].id
            if tid not in preds or not preds[tid]:
                sys.exit(f"scenario {s.scenario_id}: no prediction of track {tid}")
            trajs = preds[tid][:K]
            for _, pts in trajs:
                if pts.shape != (POINTS, 2):
                    sys.exit(f"scenario {s.scenario_id}, track {tid}: a trajectory of {pts.shape[0]} points")
            g.append(trajs)
        groups.append(g)
    k_n = max(len(t) for g in groups for t in g)
    if any(len(t) < k_n for g in groups for t in g) and any(c <= 0 for g in groups for t in g for c, _ in t):
        sys.exit("padding an object with fewer trajectories needs positive confidences (module doc)")

    for s in scenarios:
        for r in s.tracks_to_predict:
            t = s.tracks[r.track_index]
            xy = [v for st in t.states if st.valid for v in (st.center_x, st.center_y)]
            err = max((abs(float(np.float32(v)) - v) for v in xy), default=0.0)
            if err > 0:
                print(f"warning: scenario {s.scenario_id}: track {t.id} to predict has positions float32 does not "
                      f"hold (the op rounds them, by up to {err:.2g} m)", file=sys.stderr)

    gt = np.zeros((b_n, a_n, STATES, 7), np.float32)
    valid = np.zeros((b_n, a_n, STATES), bool)
    otype = np.zeros((b_n, a_n), np.int64)
    oid = np.tile(np.arange(a_n, dtype=np.int64), (b_n, 1))
    idx = np.zeros((b_n, m_n, 1), np.int64)
    mask = np.zeros((b_n, m_n, 1), bool)
    traj = np.zeros((b_n, m_n, k_n, 1, POINTS, 2), np.float32)
    score = np.zeros((b_n, m_n, k_n), np.float32)
    for b, s in enumerate(scenarios):
        for a, t in enumerate(s.tracks):
            if len(t.states) != STATES:
                sys.exit(f"scenario {s.scenario_id}: track {t.id} has {len(t.states)} states, not {STATES}")
            otype[b, a] = t.object_type
            for i, st in enumerate(t.states):
                gt[b, a, i] = (st.center_x, st.center_y, st.length, st.width, st.heading, st.velocity_x, st.velocity_y)
                valid[b, a, i] = st.valid
        for m, (r, trajs) in enumerate(zip(s.tracks_to_predict, groups[b], strict=True)):
            idx[b, m, 0], mask[b, m, 0] = r.track_index, True
            for k in range(k_n):
                if k < len(trajs):
                    score[b, m, k], traj[b, m, k, 0] = trajs[k]
                else:
                    traj[b, m, k, 0] = trajs[0][1] + np.float32(PAD_OFFSET)
    return {
        "prediction_trajectory": traj,
        "prediction_score": score,
        "ground_truth_trajectory": gt,
        "ground_truth_is_valid": valid,
        "prediction_ground_truth_indices": idx,
        "prediction_ground_truth_indices_mask": mask,
        "object_type": otype,
        "object_id": oid,
        "scenario_id": np.array([s.scenario_id.encode() for s in scenarios], dtype=object),
    }


def official_metrics(scenarios, submission) -> list[dict]:
    config = challenge_config()
    inputs = op_inputs(scenarios, submission)
    outputs = py_metrics_ops.motion_metrics(config=config.SerializeToString(), **inputs)
    names = config_util_py.get_breakdown_names_from_motion_config(config)
    min_ade, min_fde, miss, overlap, map_ = (o.numpy() for o in outputs)
    rows = []
    for i, name in enumerate(names):
        type_name, step = name.rsplit("_", 1)
        kind = KINDS[scenario_pb2.Track.ObjectType.Value(type_name)]
        if min_ade[i] == -1 and min_fde[i] == -1 and map_[i] == -1:
            continue  # no object of this type
        rows.append({
            "object_kind": kind,
            "measurement_step": int(step),
            "min_ade": float(min_ade[i]),
            "min_fde": float(min_fde[i]),
            "miss_rate": float(miss[i]),
            "overlap_rate": float(overlap[i]),
            "map": float(map_[i]),
            "soft_map": None,
        })
    return rows


def state_xy(t: scenario_pb2.Track, i: int) -> np.ndarray:
    return np.array([t.states[i].center_x, t.states[i].center_y])


def cv_trajectories(s: scenario_pb2.Scenario, t: scenario_pb2.Track, rng) -> list[tuple[float, np.ndarray]]:
    p = state_xy(t, CURRENT)
    ok = t.states[CURRENT].valid and t.states[CURRENT - 1].valid
    d = p - state_xy(t, CURRENT - 1) if ok else np.zeros(2)
    n = np.array([5 * (i + 1) for i in range(POINTS)], float)[:, None]
    return [(c, (p + n * sc * d).astype(np.float32)) for sc, c in zip(CV_SCALES, CV_PROBABILITIES, strict=True)]


def random_trajectories(s: scenario_pb2.Scenario, t: scenario_pb2.Track, rng) -> list[tuple[float, np.ndarray]]:
    cur = t.states[CURRENT]
    p = np.array([cur.center_x, cur.center_y])
    v = np.array([cur.velocity_x, cur.velocity_y])
    k_n = K if rng.random() < 2 / 3 else int(rng.integers(1, K))
    secs = np.array([0.5 * (i + 1) for i in range(POINTS)])
    truth = np.array([state_xy(t, i) for i in PREDICTION_STEPS])
    truth_ok = all(t.states[i].valid for i in PREDICTION_STEPS)
    out = []
    for _ in range(k_n):
        if truth_ok and rng.random() < 0.2:
            pts = truth + rng.normal(0, 0.3, truth.shape) * np.sqrt(secs)[:, None]
        else:
            scale, turn = rng.uniform(0.5, 1.5), rng.normal(0, 0.15)  # turn: rad/s
            ang = turn * secs
            c, s_ = np.cos(ang), np.sin(ang)
            vel = np.stack([c * v[0] - s_ * v[1], s_ * v[0] + c * v[1]], axis=-1) * scale
            pts = p + np.cumsum(vel * 0.5, axis=0) + np.cumsum(rng.normal(0, 0.4, (POINTS, 2)), axis=0)
        out.append((float(rng.uniform(0.01, 1.0)), pts.astype(np.float32)))
    if rng.random() < 0.3:
        out = [(max(0.1, round(c, 1)), pts) for c, pts in out]
    return out


def points_trajectories(points: dict):
    def make(s: scenario_pb2.Scenario, t: scenario_pb2.Track, rng) -> list[tuple[float, np.ndarray]]:
        try:
            given = points[s.scenario_id][str(t.id)]
        except KeyError:
            sys.exit(f"scenario {s.scenario_id}: no trajectories of track {t.id} in the points file")
        return [(float(c), np.asarray(pts, np.float32)) for c, pts in given]
    return make


def write_submission(scenarios, make, rng, out: str, name: str) -> None:
    with tarfile.open(out, "w:gz") as tar:
        for i, s in enumerate(scenarios):
            sub = motion_submission_pb2.MotionChallengeSubmission(
                submission_type=motion_submission_pb2.MotionChallengeSubmission.MOTION_PREDICTION,
                account_name="htkit@example.com", unique_method_name=name, authors=["htkit"],
                affiliation="htkit", description=f"{name}: scripts/womd_official_metrics.py", method_link="n/a",
                uses_lidar_data=False, uses_camera_data=False, uses_public_model_pretraining=False,
                num_model_parameters="0K")
            sp = sub.scenario_predictions.add(scenario_id=s.scenario_id)
            for r in s.tracks_to_predict:
                t = s.tracks[r.track_index]
                pred = sp.single_predictions.predictions.add(object_id=t.id)
                for c, pts in make(s, t, rng):
                    st = pred.trajectories.add(confidence=c)
                    st.trajectory.center_x.extend(pts[:, 0].tolist())
                    st.trajectory.center_y.extend(pts[:, 1].tolist())
            blob = sub.SerializeToString()
            info = tarfile.TarInfo(f"submission.binproto-{i:05d}-of-{len(scenarios):05d}")
            info.size = len(blob)
            tar.addfile(info, io.BytesIO(blob))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sc = sub.add_parser("score", help="the official op's figures of each submission on the scenarios")
    sc.add_argument("scenarios", nargs="+")
    sc.add_argument("--submission", action="append", required=True)
    sc.add_argument("--out", action="append", required=True)
    rnd = sub.add_parser("random", help="write random submissions for the scenarios' tracks to predict")
    rnd.add_argument("scenarios", nargs="+")
    rnd.add_argument("--seed", type=int, action="append", required=True)
    rnd.add_argument("--out", action="append", required=True)
    cv = sub.add_parser("cv", help="write a constant-velocity submission for the scenarios' tracks to predict")
    cv.add_argument("scenarios", nargs="+")
    cv.add_argument("--out", required=True)
    pts = sub.add_parser("points", help="write the given trajectories as a submission")
    pts.add_argument("points")
    pts.add_argument("scenarios", nargs="+")
    pts.add_argument("--out", required=True)
    args = ap.parse_args()
    tf.config.threading.set_intra_op_parallelism_threads(1)
    tf.config.threading.set_inter_op_parallelism_threads(1)
    scenarios = read_scenarios(args.scenarios)
    if args.cmd == "score":
        if len(args.submission) != len(args.out):
            ap.error("--submission and --out go in pairs")
        for sub_path, out in zip(args.submission, args.out, strict=True):
            Path(out).write_text(json.dumps(official_metrics(scenarios, read_submission(sub_path)), indent=1) + "\n")
    elif args.cmd == "random":
        if len(args.seed) != len(args.out):
            ap.error("--seed and --out go in pairs")
        for seed, out in zip(args.seed, args.out, strict=True):
            write_submission(scenarios, random_trajectories, np.random.default_rng(seed), out, f"random-{seed}")
    elif args.cmd == "points":
        make = points_trajectories(json.loads(Path(args.points).read_text()))
        write_submission(scenarios, make, None, args.out, Path(args.points).stem)
    else:
        write_submission(scenarios, cv_trajectories, None, args.out, "cv")


if __name__ == "__main__":
    main()
