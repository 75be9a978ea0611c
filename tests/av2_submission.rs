//! AV2 challenge submissions (docs/reference.md §6.3): `eval --submission` writes the challenge's
//! Parquet, `eval --predictions` reads it back and scores it as `--model` scored the model, and
//! refuses every defect by (scenario, track). The files are edited here with the arrow and
//! parquet crates.

mod common;

use arrow_array::builder::{Float64Builder, ListBuilder};
use arrow_array::{Array, ArrayRef, Float64Array, ListArray, RecordBatch, StringArray};
use common::{assert_success, path_str, read_json, run_htkit, stderr_text};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

fn shared_split() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2")
}

/// The 23 shared AV2 scenarios (22 with a future, one of the test split), preprocessed once.
fn av2_scenes() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = common::temp_dir("av2-submission").join("scenes");
        assert_success(&run_htkit(&["preprocess", "--scenario-dir", path_str(&shared_split()), "--out", path_str(&dir), "--quiet"]));
        dir
    })
}

fn eval(scenes: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["eval", "--scenes", path_str(scenes), "--out", path_str(out), "--quiet"];
    args.extend_from_slice(extra);
    run_htkit(&args)
}

/// `--model m --agents a --submission <file>`, then `--predictions <file> --agents a`: the
/// two reports' trajectory figures.
fn round_trip(model: &str, agents: &str, name: &str) -> (PathBuf, serde_json::Value, serde_json::Value) {
    let scenes = av2_scenes();
    let base = scenes.parent().unwrap().join(name);
    let file = base.with_extension("parquet");
    assert_success(&eval(scenes, &base.join("model"), &["--model", model, "--agents", agents, "--submission", path_str(&file)]));
    assert_success(&eval(scenes, &base.join("file"), &["--predictions", path_str(&file), "--agents", agents]));
    let t = |d: &str| read_json(&base.join(d).join("report.json"))["results"][0]["trajectory"].clone();
    (file, t("model"), t("file"))
}

const METRICS: [&str; 6] = ["ade_k1", "fde_k1", "min_ade_k6", "min_fde_k6", "mr_k6", "brier_min_fde_k6"];

fn mean(t: &serde_json::Value, m: &str) -> f64 {
    t[m]["mean"].as_f64().unwrap_or_else(|| panic!("{m}: {t}"))
}

/// One row of a submission file.
#[derive(Debug, Clone, PartialEq)]
struct Row {
    scenario: String,
    track: String,
    probability: f64,
    x: Vec<f64>,
    y: Vec<f64>,
}

fn read_rows(path: &Path) -> Vec<Row> {
    let reader = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(path).unwrap()).unwrap().build().unwrap();
    let mut out = Vec::new();
    for b in reader {
        let b = b.unwrap();
        let s = |n: &str| b.column_by_name(n).unwrap().as_any().downcast_ref::<StringArray>().unwrap().clone();
        let (sid, tid) = (s("scenario_id"), s("track_id"));
        let p = b.column_by_name("probability").unwrap().as_any().downcast_ref::<Float64Array>().unwrap().clone();
        let l = |n: &str| b.column_by_name(n).unwrap().as_any().downcast_ref::<ListArray>().unwrap().clone();
        let (xs, ys) = (l("predicted_trajectory_x"), l("predicted_trajectory_y"));
        let list = |a: &ListArray, r: usize| -> Vec<f64> {
            let v = a.value(r);
            v.as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec()
        };
        for r in 0..b.num_rows() {
            out.push(Row {
                scenario: sid.value(r).into(),
                track: tid.value(r).into(),
                probability: p.value(r),
                x: list(&xs, r),
                y: list(&ys, r),
            });
        }
    }
    out
}

fn write_rows(path: &Path, rows: &[Row]) {
    let (mut xs, mut ys) = (ListBuilder::new(Float64Builder::new()), ListBuilder::new(Float64Builder::new()));
    for r in rows {
        xs.values().append_slice(&r.x);
        xs.append(true);
        ys.values().append_slice(&r.y);
        ys.append(true);
    }
    let columns: Vec<(&str, ArrayRef)> = vec![
        ("scenario_id", Arc::new(StringArray::from_iter_values(rows.iter().map(|r| r.scenario.as_str())))),
        ("track_id", Arc::new(StringArray::from_iter_values(rows.iter().map(|r| r.track.as_str())))),
        ("probability", Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.probability)))),
        ("predicted_trajectory_x", Arc::new(xs.finish())),
        ("predicted_trajectory_y", Arc::new(ys.finish())),
    ];
    let batch = RecordBatch::try_from_iter(columns).unwrap();
    let mut w = ArrowWriter::try_new(std::fs::File::create(path).unwrap(), batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
}

#[test]
fn a_written_submission_reads_back_to_the_models_metrics() {
    let model = fixture("ht_tiny_av2.onnx");
    let (file, by_model, by_file) = round_trip(path_str(&model), "target", "rt-target");
    assert_eq!((by_model["agents"].as_u64(), by_file["agents"].as_u64()), (Some(22), Some(22)));
    // Float64 in the file: the city-frame points come back to the model's float32 scene-frame
    // points exactly, so every displacement metric is equal to the bit. The probabilities are
    // renormalised in float64 and scored through float32 (score_trajectory's input): brier
    // moves by ~1e-8 per track at most.
    for m in METRICS {
        let tol = if m == "brier_min_fde_k6" { 1e-6 } else { 1e-12 };
        assert!((mean(&by_model, m) - mean(&by_file, m)).abs() <= tol, "{m}: {} vs {}", mean(&by_model, m), mean(&by_file, m));
    }
    // The file as the challenge reads it: 23 scenarios × the focal × 6 modes; 60 points; one
    // probability per mode and scenario, summing to 1, most probable first.
    let rows = read_rows(&file);
    assert_eq!(rows.len(), 23 * 6);
    assert!(rows.iter().all(|r| r.x.len() == 60 && r.y.len() == 60 && r.x.iter().chain(&r.y).all(|v| v.is_finite())));
    for s in rows.chunks(6) {
        assert!(s.iter().all(|r| r.scenario == s[0].scenario && r.track == s[0].track));
        assert!((s.iter().map(|r| r.probability).sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(s.windows(2).all(|w| w[0].probability >= w[1].probability));
    }
    // City frame: the focal's tracks are its AV2 track ids; the scenario of the test split is there.
    assert!(rows.iter().any(|r| r.scenario == "0a0af725-fbc3-41de-b969-3be718f694e2"));
    assert!(rows.iter().all(|r| r.x[0].abs() > 1.0 || r.y[0].abs() > 1.0), "city coordinates, not scene-frame ones");

    // Scored: focal and scored tracks. The displacement metrics are equal; K=1 and brier take
    // the scenario's (world) probabilities for every track, not each track's own.
    let (file, by_model, by_file) = round_trip(path_str(&model), "scored", "rt-scored");
    assert_eq!(by_model["agents"], by_file["agents"]);
    for m in ["min_ade_k6", "min_fde_k6", "mr_k6"] {
        assert!((mean(&by_model, m) - mean(&by_file, m)).abs() <= 1e-12, "{m}");
    }
    let rows = read_rows(&file);
    assert!(rows.len() > 23 * 6);
    // The multi-agent (world) metrics of --model, from the file too (before: absent).
    let world = |name: &str, d: &str| {
        read_json(&av2_scenes().parent().unwrap().join(name).join(d).join("report.json"))["results"][0]["world"].clone()
    };
    let (wm, wf) = (world("rt-scored", "model"), world("rt-scored", "file"));
    assert_eq!((wm["scenes"].as_u64(), wm["actors"].as_u64()), (Some(22), Some(83)), "{wm}");
    assert_eq!((&wf["scenes"], &wf["actors"]), (&wm["scenes"], &wm["actors"]), "{wf}");
    for m in ["avg_min_ade", "avg_min_fde", "avg_brier_min_fde"] {
        let (a, b) = (wm[m]["mean"].as_f64().unwrap(), wf[m]["mean"].as_f64().unwrap());
        let tol = if m == "avg_brier_min_fde" { 1e-6 } else { 1e-9 };
        assert!((a - b).abs() <= tol, "{m}: {a} by the model, {b} from its file");
    }
    assert_eq!(wm["actor_mr"], wf["actor_mr"]);
    assert!(world("rt-target", "file").is_null(), "--agents target: no worlds, as --model");
    // cv gives every agent the same probabilities: there the scored round trip is exact too.
    let (_, by_model, by_file) = round_trip("cv", "scored", "rt-cv");
    for m in METRICS {
        let tol = if m == "brier_min_fde_k6" { 1e-6 } else { 1e-12 };
        assert!((mean(&by_model, m) - mean(&by_file, m)).abs() <= tol, "{m}");
    }
}

#[test]
fn a_test_split_without_futures_is_written_and_checked_with_nothing_scored() {
    let root = common::temp_dir("av2-submission-test-split");
    let split = root.join("test");
    std::fs::create_dir_all(&split).unwrap();
    let id = "0a0af725-fbc3-41de-b969-3be718f694e2";
    std::os::unix::fs::symlink(shared_split().join(id), split.join(id)).unwrap();
    let scenes = root.join("scenes");
    assert_success(&run_htkit(&["preprocess", "--scenario-dir", path_str(&split), "--out", path_str(&scenes), "--quiet"]));
    let file = root.join("test.parquet");
    let o = eval(&scenes, &root.join("model"), &["--model", "cv", "--agents", "scored", "--submission", path_str(&file)]);
    assert_success(&o);
    let r = &read_json(&root.join("model/report.json"))["results"][0];
    assert_eq!((r["trajectory"]["agents"].as_u64(), r["left_out_partial_future"].as_u64()), (Some(0), Some(1)));
    let rows = read_rows(&file);
    assert_eq!(rows.len(), 6);
    assert!(rows.iter().all(|r| r.scenario == id && r.x.len() == 60));
    // Read back: checked against the shards, nothing to score.
    assert_success(&eval(&scenes, &root.join("file"), &["--predictions", path_str(&file), "--agents", "scored"]));
    // Without --submission there is nothing to do: said before any scoring, exit 2, no report.
    let o = eval(&scenes, &root.join("nothing"), &["--model", "cv"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr_text(&o));
    let want = "no scene of its first shard scenes-00000.parquet (1 scenes) has a future: a test split? Nothing to score; to forecast it give --submission <file> (the challenge's file: AV2 a .parquet";
    assert!(stderr_text(&o).contains(want), "{}", stderr_text(&o));
    assert!(!root.join("nothing/report.json").exists());
}

/// `--predictions <edited file>` is refused with exit status 2, the message holding `want`, and
/// no report written.
fn refused(name: &str, rows: &[Row], agents: &str, want: &[&str]) {
    let dir = av2_scenes().parent().unwrap().join(format!("bad-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("sub.parquet");
    write_rows(&file, rows);
    let o = eval(av2_scenes(), &dir.join("out"), &["--predictions", path_str(&file), "--agents", agents]);
    let e = stderr_text(&o);
    assert_eq!(o.status.code(), Some(2), "{name}: {e}");
    for w in want {
        assert!(e.contains(w), "{name}: wanted {w:?} in\n{e}");
    }
    assert!(e.contains("not scored:"), "{name}: {e}");
    assert!(!dir.join("out/report.json").exists(), "{name}");
}

#[test]
fn every_defect_of_a_submission_is_refused_by_scenario_and_track() {
    let scenes = av2_scenes();
    let file = scenes.parent().unwrap().join("defects.parquet");
    assert_success(&eval(
        scenes,
        &scenes.parent().unwrap().join("defects"),
        &["--model", "cv", "--agents", "scored", "--submission", path_str(&file)],
    ));
    let rows = read_rows(&file);
    // A scenario with a scored track besides the focal (rows: focal's 6 first, then the others).
    let multi = rows.iter().find(|r| rows.iter().any(|q| q.scenario == r.scenario && q.track != r.track)).unwrap().scenario.clone();
    let focal = rows.iter().find(|r| r.scenario == multi).unwrap().track.clone();
    let scored = rows.iter().find(|r| r.scenario == multi && r.track != focal).unwrap().track.clone();
    let other = rows.iter().find(|r| r.scenario != multi).unwrap().scenario.clone();
    let edit = |f: &dyn Fn(&mut Vec<Row>)| {
        let mut r = rows.clone();
        f(&mut r);
        r
    };
    let at = |r: &[Row], s: &str, t: &str, k: usize| r.iter().position(|q| q.scenario == s && q.track == t).unwrap() + k;

    // Unedited, it is scored.
    refused_not("as written", &rows);

    refused("missing-scenario", &edit(&|r| r.retain(|q| q.scenario != other)), "scored", &[&format!("scenario {other}: missing (scene ")]);
    refused(
        "missing-track",
        &edit(&|r| r.retain(|q| !(q.scenario == multi && q.track == scored))),
        "scored",
        &[&format!("scenario {multi}, track {scored}: missing (a scored track of scene ")],
    );
    // With --agents target the scored track is not required: its absence is no defect.
    refused_not_with("missing-track-target", &edit(&|r| r.retain(|q| !(q.scenario == multi && q.track == scored))), "target");
    refused(
        "short",
        &edit(&|r| {
            let i = at(r, &multi, &scored, 2);
            r[i].x.pop();
            r[i].y.pop();
        }),
        "scored",
        &[&format!("scenario {multi}, track {scored}: mode "), "59 points, expected 60"],
    );
    refused(
        "x-and-y",
        &edit(&|r| {
            let i = at(r, &multi, &focal, 0);
            r[i].y.pop();
        }),
        "scored",
        &[&format!("scenario {multi}, track {focal}: row "), "60 x and 59 y values"],
    );
    refused(
        "nan",
        &edit(&|r| {
            let i = at(r, &multi, &scored, 4);
            r[i].y[17] = f64::NAN;
        }),
        "scored",
        &[&format!("scenario {multi}, track {scored}: mode "), "point 17 is (", "NaN), not a finite position within ±3e7 m"],
    );
    refused(
        "sum",
        &edit(&|r| r.iter_mut().filter(|q| q.scenario == other).for_each(|q| q.probability *= 0.9)),
        "scored",
        &[&format!("scenario {other}: probabilities sum to 0."), "not 1 (np.isclose"],
    );
    refused(
        "differ",
        &edit(&|r| {
            let (a, b) = (at(r, &multi, &scored, 0), at(r, &multi, &scored, 1));
            r[a].probability -= 0.05;
            r[b].probability += 0.05;
        }),
        "scored",
        &[&format!("scenario {multi}, track {scored}: the probability of its mode 0"), "the same for every track"],
    );
    refused(
        "negative",
        &edit(&|r| {
            r.iter_mut()
                .filter(|q| q.scenario == other)
                .enumerate()
                .for_each(|(k, q)| q.probability = [1.2, -0.2, 0.0, 0.0, 0.0, 0.0][k % 6])
        }),
        "scored",
        &[&format!("scenario {other}: probability of mode 5 is -0.2")],
    );
    refused(
        "seven-modes",
        &edit(&|r| {
            let extra: Vec<Row> = r.iter().filter(|q| q.scenario == other).take(1).map(|q| Row { probability: 0.0, ..q.clone() }).collect();
            let tracks: Vec<String> = r.iter().filter(|q| q.scenario == other).map(|q| q.track.clone()).collect();
            for t in tracks.iter().collect::<std::collections::BTreeSet<_>>() {
                r.push(Row { track: t.clone(), ..extra[0].clone() });
            }
        }),
        "scored",
        &[&format!("scenario {other}: 7 modes, the challenge takes at most 6")],
    );
    refused(
        "unknown-scenario",
        &edit(&|r| r.iter_mut().filter(|q| q.scenario == other).for_each(|q| q.scenario = "not-a-scenario".into())),
        "scored",
        &["scenario not-a-scenario: not a scenario of the scenes", &format!("scenario {other}: missing")],
    );
    refused(
        "unknown-track",
        &edit(&|r| r.iter_mut().filter(|q| q.scenario == multi && q.track == scored).for_each(|q| q.track = "999999".into())),
        "scored",
        &[&format!("scenario {multi}, track 999999: not a track of scene "), &format!("scenario {multi}, track {scored}: missing")],
    );
    refused(
        "twice",
        &edit(&|r| {
            let dup: Vec<Row> = r.iter().filter(|q| q.scenario == other).cloned().collect();
            r.extend(dup);
        }),
        "scored",
        &[&format!("scenario {other}")],
    );

    // A file of neither format, and a submission without --scenes.
    let dir = scenes.parent().unwrap().join("neither");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("x.parquet");
    let b = RecordBatch::try_from_iter(vec![("scenario_id", Arc::new(StringArray::from(vec!["a"])) as ArrayRef)]).unwrap();
    let mut w = ArrowWriter::try_new(std::fs::File::create(&f).unwrap(), b.schema(), None).unwrap();
    w.write(&b).unwrap();
    w.close().unwrap();
    let o = eval(scenes, &dir.join("out"), &["--predictions", path_str(&f)]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr_text(&o);
    assert!(
        e.contains("neither htkit predictions") && e.contains("this file lacks `track_id`") && e.contains("its columns: scenario_id"),
        "{e}"
    );
    let o = run_htkit(&["eval", "--predictions", path_str(&file), "--out", path_str(&dir.join("out")), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("is an AV2 challenge submission: give --scenes"), "{}", stderr_text(&o));
}

fn refused_not(name: &str, rows: &[Row]) {
    refused_not_with(name, rows, "scored")
}

fn refused_not_with(name: &str, rows: &[Row], agents: &str) {
    let dir = av2_scenes().parent().unwrap().join(format!("ok-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("sub.parquet");
    write_rows(&file, rows);
    assert_success(&eval(av2_scenes(), &dir.join("out"), &["--predictions", path_str(&file), "--agents", agents]));
}

#[test]
fn a_submission_that_cannot_be_written_is_refused_before_scoring_and_leaves_no_file() {
    let scenes = av2_scenes();
    let root = scenes.parent().unwrap().join("write-refusals");
    std::fs::create_dir_all(&root).unwrap();
    let file = root.join("s.parquet");
    let cases: [(&[&str], &str); 5] = [
        (&["--model", "cv", "--model", "cyra"], "give one --model, not 2"),
        (&["--model", "cv", "--agents", "all"], "not --agents all"),
        (&["--model", "cv", "--partition", "0/2"], "not written by a --partition"),
        (&["--model", "cv", "--predictions", path_str(&file)], "--predictions scores a file that is already written"),
        (&["--model", "cv"], "no folder"),
    ];
    for (i, (extra, want)) in cases.iter().enumerate() {
        let target = if i == 4 { root.join("no/such/dir/s.parquet") } else { file.clone() };
        let mut args = extra.to_vec();
        args.extend(["--submission", path_str(&target)]);
        let o = eval(scenes, &root.join("out"), &args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        assert!(stderr_text(&o).contains(want), "{extra:?}: {}", stderr_text(&o));
        assert!(!target.exists());
    }
    // A file an earlier run left: kept by a run refused on its arguments, replaced by one that runs.
    std::fs::write(&file, b"earlier").unwrap();
    assert_eq!(
        eval(scenes, &root.join("out"), &["--model", "cv", "--agents", "all", "--submission", path_str(&file)]).status.code(),
        Some(2)
    );
    assert_eq!(std::fs::read(&file).unwrap(), b"earlier");
    assert_success(&eval(scenes, &root.join("out"), &["--model", "cv", "--submission", path_str(&file)]));
    assert_eq!(read_rows(&file).len(), 23 * 6);
    std::fs::remove_file(&file).unwrap();
    // A folder as the path: refused before scoring (no report), nothing written in it.
    let folder = root.join("a-folder");
    std::fs::create_dir_all(&folder).unwrap();
    let out = root.join("folder-out");
    let o = eval(scenes, &out, &["--model", "cv", "--submission", path_str(&folder)]);
    assert_eq!(o.status.code(), Some(2));
    let want =
        format!("--submission {}: is a folder; give the file to write, e.g. {}/submission.parquet", folder.display(), folder.display());
    assert!(stderr_text(&o).contains(&want), "{}", stderr_text(&o));
    assert!(!out.join("report.json").exists(), "refused before scoring");
    assert_eq!(std::fs::read_dir(&folder).unwrap().count(), 0);
    assert!(!root.join("a-folder.partial").exists());
    // A file-size limit reached while writing it (as a full disk would be): an error naming
    // the file, no `.partial` and no file left (before: SIGXFSZ killed htkit, the partial stayed).
    let limited = root.join("limited.parquet");
    let o = std::process::Command::new("bash")
        .args(["-c", "ulimit -f 8 && exec \"$0\" \"$@\"", env!("CARGO_BIN_EXE_htkit"), "eval", "--scenes", path_str(scenes)])
        .args(["--out", path_str(&root.join("limited-out")), "--quiet", "--model", "cv", "--submission", path_str(&limited)])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr_text(&o));
    assert!(stderr_text(&o).contains("limited.parquet.partial") && stderr_text(&o).contains("File too large"), "{}", stderr_text(&o));
    assert!(!limited.exists());
    assert!(!root.join("limited.parquet.partial").exists(), "no debris");
    // AV1 shards: not the challenge's format.
    let av1 = root.join("av1");
    assert_success(&common::run_preprocess(&common::csv_dir("forecasting_sample"), &common::map_dir(), &av1, &[]));
    let o = eval(&av1, &root.join("out"), &["--model", "cv", "--submission", path_str(&file)]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr_text(&o);
    assert!(
        err.contains("--scenes are argoverse1 (30 future steps), no challenge's") && err.contains("argoverse2 shards (60 future steps)"),
        "{err}"
    );
    assert!(!file.exists());
}
