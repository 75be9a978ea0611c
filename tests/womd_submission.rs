//! WOMD motion-prediction challenge submissions (docs/reference.md §7.7): `eval --model …
//! --submission f.tar.gz` writes the challenge's archive of `MotionChallengeSubmission`
//! messages, `eval --predictions f.tar.gz` reads it back and gives the very figures of the
//! model run; every defect of a file is refused by scenario and track, nothing scored; a
//! header that lacks a field is refused before anything is scored, and no file is left.

mod common;

use common::womd::{SUBMISSION_HEADER as HEADER, womd_scenes};
use common::{assert_success, path_str, read_json, run_htkit, stderr_text, temp_dir};
use htkit::dataset::motion_submission::{self as message, MotionSubmission, PredictionSet};
use htkit::shard::motion_submission;
use std::path::{Path, PathBuf};

fn header_config(root: &Path) -> PathBuf {
    let p = root.join("submission.toml");
    std::fs::write(&p, HEADER).unwrap();
    p
}

fn eval(scenes: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["eval", "--scenes", path_str(scenes), "--out", path_str(out), "--quiet"];
    args.extend_from_slice(extra);
    run_htkit(&args)
}

fn challenge_table(out: &Path) -> serde_json::Value {
    read_json(&out.join("report.json"))["results"][0]["motion_metrics"].clone()
}

/// The submission of cv on the shared scenes, written once per test root.
fn cv_submission(root: &Path, scenes: &Path) -> PathBuf {
    let sub = root.join("cv.tar.gz");
    let cfg = header_config(root);
    let o = eval(
        scenes,
        &root.join("model"),
        &["--model", "cv", "--agents", "target", "--submission", path_str(&sub), "--config", path_str(&cfg)],
    );
    assert_success(&o);
    sub
}

#[test]
fn a_submission_reads_back_with_the_figures_of_the_model_run() {
    let root = temp_dir("womd-sub-roundtrip");
    let Some(scenes) = womd_scenes(&root) else { return };
    let sub = cv_submission(&root, &scenes);
    // What the file holds: one member, both scenarios, every track to predict (4 + 3), up to
    // 6 trajectories of 16 points each, the header as configured.
    let members = motion_submission::read(&sub).unwrap();
    assert_eq!(members.len(), 1);
    assert_eq!(members[0].name, "submission.binproto-00000-of-00001");
    let m = &members[0].submission;
    assert_eq!(m.header.account_name.as_deref(), Some("me@example.org"));
    assert_eq!(m.header.num_model_parameters.as_deref(), Some("0K"));
    assert_eq!(m.submission_type, Some(message::MOTION_PREDICTION));
    let mut ids: Vec<&str> = m.scenarios.iter().filter_map(|s| s.scenario_id.as_deref()).collect();
    ids.sort();
    assert_eq!(ids, ["637f20cafde22ff8", "ee519cf571686d19"]);
    let tracks: usize = m.scenarios.iter().map(|s| if let PredictionSet::Single(o) = &s.predictions { o.len() } else { 0 }).sum();
    assert_eq!(tracks, 7);
    for s in &m.scenarios {
        let PredictionSet::Single(objects) = &s.predictions else { panic!("single predictions") };
        for o in objects {
            assert!((1..=6).contains(&o.trajectories.len()));
            assert!(o.trajectories.iter().all(|t| t.center_x.len() == 16 && t.center_y.len() == 16 && t.confidence.is_some()));
        }
    }
    // Scored back: the challenge table equals the model run's, figure for figure.
    let back = root.join("back");
    let o = eval(&scenes, &back, &["--predictions", path_str(&sub), "--agents", "target"]);
    assert_success(&o);
    let (model, file) = (challenge_table(&root.join("model")), challenge_table(&back));
    assert!(model["bundles"].as_array().is_some_and(|b| b.len() == 6), "{model}");
    assert_eq!(file, model);
    let report = read_json(&back.join("report.json"));
    assert_eq!(report["data"]["predictions_format"], "womd_submission");
    assert_eq!(report["data"]["scenarios"], 2);
    let md = std::fs::read_to_string(back.join("report.md")).unwrap();
    assert!(md.contains("## Motion-prediction challenge metrics") && !md.contains("## Trajectory"), "{md}");
    // The same bytes from a second run; a directory of the members (the archive unpacked) and
    // a bare member read the same.
    let again = root.join("again.tar.gz");
    let cfg = root.join("submission.toml");
    let o = eval(&scenes, &root.join("model2"), &["--model", "cv", "--submission", path_str(&again), "--config", path_str(&cfg)]);
    assert_success(&o);
    assert_eq!(std::fs::read(&again).unwrap(), std::fs::read(&sub).unwrap());
    let unpacked = root.join("unpacked");
    std::fs::create_dir_all(&unpacked).unwrap();
    std::fs::write(unpacked.join(&members[0].name), message::encode(m)).unwrap();
    for given in [unpacked.clone(), unpacked.join(&members[0].name)] {
        let out = root.join("from_members");
        assert_success(&eval(&scenes, &out, &["--predictions", path_str(&given)]));
        assert_eq!(challenge_table(&out), model, "{}", given.display());
    }
}

/// A defective copy of `good`, written as one message file.
fn defective(root: &Path, name: &str, good: &MotionSubmission, edit: impl FnOnce(&mut MotionSubmission)) -> PathBuf {
    let mut m = good.clone();
    edit(&mut m);
    let p = root.join(format!("{name}.binproto"));
    std::fs::write(&p, message::encode(&m)).unwrap();
    p
}

fn objects(m: &mut MotionSubmission, scenario: usize) -> &mut Vec<message::ObjectForecast> {
    match &mut m.scenarios[scenario].predictions {
        PredictionSet::Single(o) => o,
        _ => panic!("single predictions"),
    }
}

#[test]
fn every_defect_of_a_file_is_refused_by_scenario_and_track_and_nothing_scored() {
    let root = temp_dir("womd-sub-defects");
    let Some(scenes) = womd_scenes(&root) else { return };
    let sub = cv_submission(&root, &scenes);
    let good = motion_submission::read(&sub).unwrap().remove(0).submission;
    let sid = good.scenarios[0].scenario_id.clone().unwrap();
    let first_track = match &good.scenarios[0].predictions {
        PredictionSet::Single(o) => o[0].object_id.unwrap(),
        _ => unreachable!(),
    };
    // (what, file, a defect expected); renaming a track or a scenario also leaves it missing: 2 defects
    let cases: Vec<(&str, PathBuf, String)> = vec![
        (
            "missing scenario",
            defective(&root, "a", &good, |m| drop(m.scenarios.remove(0))),
            format!("scenario {sid}: missing (scene validation/{sid})"),
        ),
        (
            "missing track",
            defective(&root, "b", &good, |m| drop(objects(m, 0).remove(0))),
            format!("scenario {sid}, track {first_track}: missing (a track to predict of scene validation/{sid})"),
        ),
        (
            "seven trajectories",
            defective(&root, "c", &good, |m| {
                let o = &mut objects(m, 0)[0];
                while o.trajectories.len() < 7 {
                    o.trajectories.push(o.trajectories[0].clone());
                }
            }),
            format!("scenario {sid}, track {first_track}: 7 trajectories, the challenge takes at most 6"),
        ),
        (
            "wrong length",
            defective(&root, "d", &good, |m| {
                objects(m, 0)[0].trajectories[1].center_x.pop();
            }),
            format!("scenario {sid}, track {first_track}: trajectory 1: 15 x and 16 y values, expected 16 each"),
        ),
        (
            "non-finite point",
            defective(&root, "e", &good, |m| objects(m, 0)[0].trajectories[0].center_y[3] = f32::NAN),
            format!("scenario {sid}, track {first_track}: trajectory 0: point 3 is ("),
        ),
        (
            "unknown track",
            defective(&root, "f", &good, |m| objects(m, 0)[0].object_id = Some(999_999)),
            format!("scenario {sid}, track 999999: not a track of scene validation/{sid}"),
        ),
        (
            "unknown scenario",
            defective(&root, "g", &good, |m| m.scenarios[0].scenario_id = Some("0000000000000000".into())),
            "scenario 0000000000000000: not a scenario of the scenes".into(),
        ),
        ("header field missing", defective(&root, "h", &good, |m| m.header.account_name = None), "header): account_name missing".into()),
        (
            "interaction challenge",
            defective(&root, "i", &good, |m| m.submission_type = Some(message::INTERACTION_PREDICTION)),
            "an interaction-challenge file".into(),
        ),
    ];
    for (what, file, expected) in cases {
        let count = if what == "unknown track" || what == "unknown scenario" { "not scored: 2 defects" } else { "not scored: 1 defect\n" };
        let out = root.join(format!("report-{}", what.replace(' ', "-")));
        let o = eval(&scenes, &out, &["--predictions", path_str(&file)]);
        let err = stderr_text(&o);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains(count) && err.contains(&expected), "{what}: expected {count} and `{expected}` in:\n{err}");
        assert!(err.contains(path_str(&file)), "{what}: the file is named: {err}");
        assert!(!out.join("report.json").exists(), "{what}: nothing scored");
    }
    // Not a submission at all, and a WOMD file without --scenes.
    let junk = root.join("junk.tar.gz");
    std::fs::write(&junk, [0x1f, 0x8b, 8, 0, 0]).unwrap();
    let err = stderr_text(&eval(&scenes, &root.join("junk"), &["--predictions", path_str(&junk)]));
    assert!(err.contains("not a readable .tar.gz"), "{err}");
    let o = run_htkit(&["eval", "--predictions", path_str(&sub), "--out", path_str(&root.join("x")), "--quiet"]);
    assert!(stderr_text(&o).contains("is a WOMD motion-prediction challenge submission: give --scenes"), "{}", stderr_text(&o));
    let o = eval(&scenes, &root.join("scored"), &["--predictions", path_str(&sub), "--agents", "scored"]);
    assert!(stderr_text(&o).contains("give --agents target, not --agents scored"), "{}", stderr_text(&o));
}

#[test]
fn a_header_that_lacks_a_field_is_refused_before_scoring_and_leaves_no_file() {
    let root = temp_dir("womd-sub-header");
    let Some(scenes) = womd_scenes(&root) else { return };
    let sub = root.join("sub.tar.gz");
    std::fs::write(&sub, b"an earlier run's file").unwrap();
    let partial =
        HEADER.replace("affiliation = \"Lab\"\n", "").replace("num_model_parameters = \"0K\"\n", "num_model_parameters = \"1.5M\"\n");
    let cfg = root.join("partial.toml");
    std::fs::write(&cfg, partial).unwrap();
    let started = std::time::Instant::now();
    let o = eval(&scenes, &root.join("r"), &["--model", "cv", "--submission", path_str(&sub), "--config", path_str(&cfg)]);
    let err = stderr_text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("the challenge's header needs every field: affiliation missing; num_model_parameters is \"1.5M\""), "{err}");
    assert!(err.contains("[submission]\naccount_name = "), "a section to copy: {err}");
    assert!(!root.join("r").join("report.json").exists() && started.elapsed().as_secs() < 30, "refused before scoring");
    // No config at all: every field named.
    let o = eval(&scenes, &root.join("r2"), &["--model", "cv", "--submission", path_str(&sub)]);
    assert!(stderr_text(&o).contains("account_name missing; unique_method_name missing"), "{}", stderr_text(&o));
    // The motion challenge forecasts the tracks to predict only.
    let good = header_config(&root);
    let o = eval(
        &scenes,
        &root.join("r3"),
        &["--model", "cv", "--agents", "scored", "--submission", path_str(&sub), "--config", path_str(&good)],
    );
    assert!(stderr_text(&o).contains("give --agents target, not --agents scored"), "{}", stderr_text(&o));
    assert_eq!(std::fs::read(&sub).unwrap(), b"an earlier run's file", "a refused run before the work leaves the old file alone");
    // A name of the other challenge's format is refused before the work.
    let o = eval(
        &scenes,
        &root.join("r5"),
        &["--model", "cv", "--submission", path_str(&root.join("sub.parquet")), "--config", path_str(&good)],
    );
    let err = stderr_text(&o);
    assert!(
        err.contains("whose challenge takes the WOMD motion-prediction challenge's .tar.gz: name the file as such, e.g.")
            && err.contains("submission.tar.gz"),
        "{err}"
    );
    // A folder as the target is refused before the work, naming a file to give.
    let o = eval(&scenes, &root.join("r4"), &["--model", "cv", "--submission", path_str(&root), "--config", path_str(&good)]);
    assert!(stderr_text(&o).contains("is a folder; give the file to write") && stderr_text(&o).contains("submission.tar.gz (WOMD)"));
}

#[test]
fn a_file_size_limit_while_writing_leaves_no_debris() {
    let root = temp_dir("womd-sub-limit");
    let Some(scenes) = womd_scenes(&root) else { return };
    let cfg = header_config(&root);
    // As a full disk would: the write fails (SIGXFSZ is ignored, EFBIG), the error names the
    // file, no `.partial` and no file is left. The archive is 5 KiB; the limit 2 KiB.
    let limited = root.join("limited.tar.gz");
    let o = std::process::Command::new("bash")
        .args(["-c", "ulimit -f 2 && exec \"$0\" \"$@\"", env!("CARGO_BIN_EXE_htkit"), "eval", "--scenes", path_str(&scenes)])
        .args([
            "--out",
            path_str(&root.join("out")),
            "--quiet",
            "--model",
            "cv",
            "--submission",
            path_str(&limited),
            "--config",
            path_str(&cfg),
        ])
        .output()
        .unwrap();
    let err = stderr_text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("limited.tar.gz.partial") && err.contains("File too large"), "{err}");
    assert!(!limited.exists() && !root.join("limited.tar.gz.partial").exists(), "no debris");
}

#[test]
fn shards_of_the_other_challenge_are_refused_by_name() {
    let root = temp_dir("womd-sub-other");
    let Some(scenes) = womd_scenes(&root) else { return };
    let sub = cv_submission(&root, &scenes);
    // AV1 shards (no challenge file) for --submission; AV1 shards for a WOMD file.
    let av1 = root.join("av1");
    let csv = common::csv_dir("forecasting_sample");
    assert_success(&common::run_preprocess(&csv, &common::map_dir(), &av1, &[]));
    let o = eval(&av1, &root.join("r"), &["--model", "cv", "--submission", path_str(&root.join("x.tar.gz"))]);
    let err = stderr_text(&o);
    assert!(
        err.contains("--scenes are argoverse1 (30 future steps), no challenge's") && err.contains("womd shards (80 future steps)"),
        "{err}"
    );
    let o = eval(&av1, &root.join("r2"), &["--predictions", path_str(&sub)]);
    let err = stderr_text(&o);
    assert!(err.contains("is a WOMD motion-prediction challenge submission; --scenes") && err.contains("argoverse1 shards"), "{err}");
}

/// cv's predictions of the tracks to predict as an htkit predictions file (§5.8: K modes of 80
/// scene-frame points and K probabilities per row), without gt_future.
fn cv_predictions_file(scenes: &Path, path: &Path) {
    use arrow_array::{ArrayRef, Float32Array, Int32Array, RecordBatch, StringArray};
    use arrow_schema::{Field, Schema};
    use htkit::predict::{Device, LaneInput, ModelInput, ModelSpec};
    use htkit::shard::writer::{regular, wrap};
    use std::sync::Arc;
    let m = htkit::shard::manifest::SceneManifest::read(scenes).unwrap();
    let (mut ids, mut agents, mut points, mut probs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for f in m.files() {
        for scene in htkit::shard::scenes::read_scenes(scenes, &f, &m.data.time_base).unwrap() {
            let spec = ModelSpec::parse_for("cv", &scene.time_base, None, Device::Cpu).unwrap();
            let lanes = LaneInput::new(&scene);
            let pred = spec.predictor().unwrap().predict(&ModelInput::new(&scene.agents, &lanes, &scene.time_base)).unwrap();
            for a in (0..scene.agents.len()).filter(|&a| scene.agents[a].role.is_some_and(|r| r.to_predict.is_some())) {
                ids.push(scene.scene_id.clone());
                agents.push(a as i32);
                for k in 0..pred.num_modes {
                    points.extend(pred.trajectory(a, k).flatten());
                }
                probs.extend_from_slice(pred.probabilities(a));
            }
        }
    }
    let (n, k) = (ids.len(), probs.len() / ids.len());
    let traj: ArrayRef = Arc::new(Float32Array::from(points));
    let columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from(ids)),
        Arc::new(Int32Array::from(agents)),
        wrap(wrap(wrap(traj, regular(n * k * 80, 2)), regular(n * k, 80)), regular(n, k)),
        wrap(Arc::new(Float32Array::from(probs)), regular(n, k)),
    ];
    let fields: Vec<Field> = ["scene_id", "agent_index", "trajectories", "probabilities"]
        .iter()
        .zip(&columns)
        .map(|(name, c)| Field::new(*name, c.data_type().clone(), false))
        .collect();
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(std::fs::File::create(path).unwrap(), batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
}

#[test]
fn htkit_predictions_on_womd_scenes_get_the_challenge_table_of_the_model_run() {
    let root = temp_dir("womd-htkit-predictions");
    let Some(scenes) = womd_scenes(&root) else { return };
    let file = root.join("cv.parquet");
    cv_predictions_file(&scenes, &file);
    let model = root.join("model");
    assert_success(&eval(&scenes, &model, &["--model", "cv", "--agents", "target"]));
    let back = root.join("back");
    assert_success(&eval(&scenes, &back, &["--predictions", path_str(&file)]));
    assert_eq!(challenge_table(&back), challenge_table(&model));
    // The trajectory table too (the 4 tracks to predict with a full future).
    let r = |d: &Path| read_json(&d.join("report.json"))["results"][0]["trajectory"]["min_fde_k6"]["mean"].as_f64().unwrap();
    assert_eq!(r(&back), r(&model));
}
