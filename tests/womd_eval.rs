//! `htkit eval` on WOMD scene shards (docs/reference.md §7.5): the motion-prediction
//! challenge's table from the port of `motion_metrics.cc`, equal to the port's own figures
//! computed here from the same scenes, the same after a partitioned run is merged, and
//! `--agents target` = the tracks to predict. Argoverse's reports get no such table.

mod common;

use common::womd::womd_scenes;
use common::{assert_success, path_str, read_json, run_htkit, stderr_text, temp_dir};
use htkit::eval::motion_metrics::{BucketedStats, Headline};
use htkit::eval::motion_metrics::{
    JointTrajectories, MetricsConfig, ObjectKind, ObjectState, PredictionGroup, ScenarioInput, Track, Trajectory, scenario_stats,
};
use htkit::predict::{Device, LaneInput, ModelInput, ModelSpec};
use htkit::scene::Scene;
use htkit::sequence::ObjectType;
use htkit::shard::manifest::SceneManifest;
use std::path::{Path, PathBuf};

fn eval(scenes: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["eval", "--scenes", path_str(scenes), "--out", path_str(out), "--quiet"];
    args.extend_from_slice(extra);
    run_htkit(&args)
}

fn result(out: &Path) -> serde_json::Value {
    read_json(&out.join("report.json"))["results"][0].clone()
}

fn scenes_of(dir: &Path) -> Vec<Scene> {
    let m = SceneManifest::read(dir).unwrap();
    m.files().iter().flat_map(|f| htkit::shard::scenes::read_scenes(dir, f, &m.data.time_base).unwrap()).collect()
}

/// A scene-frame point in the world frame (written here from the frame's definition:
/// world = R(theta)·p + origin).
fn world(scene: &Scene, p: [f64; 2]) -> [f64; 2] {
    let (c, s) = (scene.frame.theta.cos(), scene.frame.theta.sin());
    [scene.frame.origin[0] + c * p[0] - s * p[1], scene.frame.origin[1] + s * p[0] + c * p[1]]
}

/// Every agent of a scene as the port's ground truth, in the world frame.
fn tracks(scene: &Scene) -> Vec<Track> {
    let h = scene.time_base.history_steps;
    let theta = scene.frame.theta;
    scene
        .agents
        .iter()
        .enumerate()
        .map(|(a, ag)| {
            let heading = ag.heading.as_ref().unwrap();
            let velocity = ag.velocity.as_ref().unwrap();
            let boxes = ag.box_size.as_ref().unwrap();
            let states = (0..heading.len())
                .map(|t| {
                    let (p, valid) = if t < h { (ag.history[t], ag.history_valid[t]) } else { (ag.future[t - h], ag.future_valid[t - h]) };
                    let [x, y] = world(scene, [p[0] as f64, p[1] as f64]);
                    let [vx, vy] = velocity[t].map(f64::from);
                    let mut yaw = heading[t] as f64 + theta;
                    while yaw > std::f64::consts::PI {
                        yaw -= 2.0 * std::f64::consts::PI;
                    }
                    while yaw <= -std::f64::consts::PI {
                        yaw += 2.0 * std::f64::consts::PI;
                    }
                    ObjectState {
                        x,
                        y,
                        length: boxes[t][0],
                        width: boxes[t][1],
                        heading: yaw as f32,
                        vx: (theta.cos() * vx - theta.sin() * vy) as f32,
                        vy: (theta.sin() * vx + theta.cos() * vy) as f32,
                        valid,
                    }
                })
                .collect();
            let kind = match ag.object_type {
                ObjectType::Vehicle => ObjectKind::Vehicle,
                ObjectType::Pedestrian => ObjectKind::Pedestrian,
                ObjectType::Cyclist => ObjectKind::Cyclist,
                _ => ObjectKind::Other,
            };
            Track { id: a as i64, kind, states }
        })
        .collect()
}

/// The port's figures for cv's predictions of the tracks to predict of `scenes`, computed
/// here: cv run on each scene, its modes sorted by probability, the 16 points at 0.5 … 8 s.
fn port_figures(scenes: &[Scene]) -> (BucketedStats, MetricsConfig) {
    let config = MetricsConfig::challenge();
    let mut total = BucketedStats::default();
    for scene in scenes {
        let spec = ModelSpec::parse_for("cv", &scene.time_base, None, Device::Cpu).unwrap();
        let lanes = LaneInput::new(scene);
        let pred = spec.predictor().unwrap().predict(&ModelInput::new(&scene.agents, &lanes, &scene.time_base)).unwrap();
        let targets: Vec<usize> = (0..scene.agents.len()).filter(|&a| scene.agents[a].role.unwrap().to_predict.is_some()).collect();
        let groups: Vec<PredictionGroup> = targets
            .iter()
            .map(|&a| {
                let p = pred.probabilities(a);
                let mut modes: Vec<usize> = (0..pred.num_modes).collect();
                modes.sort_by(|&i, &j| p[j].partial_cmp(&p[i]).unwrap());
                let alternatives = modes
                    .iter()
                    .take(6)
                    .map(|&k| {
                        let traj: Vec<[f32; 2]> = pred.trajectory(a, k).collect();
                        let points = (1..=16)
                            .map(|i| {
                                let q = traj[5 * i - 1];
                                let [x, y] = world(scene, [q[0] as f64, q[1] as f64]);
                                [x as f32, y as f32]
                            })
                            .collect();
                        JointTrajectories { confidence: p[k], trajectories: vec![Trajectory { object_id: a as i64, points }] }
                    })
                    .collect();
                PredictionGroup { alternatives }
            })
            .collect();
        let t = tracks(scene);
        total.merge(&scenario_stats(&config, &ScenarioInput { tracks: &t, targets: &targets, predictions: &groups }).unwrap());
    }
    (total, config)
}

#[test]
fn eval_cv_gives_the_challenge_table_of_the_port_and_partitions_merge_to_it() {
    let root = temp_dir("womd-eval");
    let Some(scenes) = womd_scenes(&root) else { return };
    let whole = root.join("whole");
    assert_success(&eval(&scenes, &whole, &["--model", "cv"]));
    let r = result(&whole);

    // --agents target scores exactly the tracks to predict: 3 + 4 on the shared scenarios.
    let loaded = scenes_of(&scenes);
    let to_predict: usize = loaded.iter().map(|s| s.agents.iter().filter(|a| a.role.unwrap().to_predict.is_some()).count()).sum();
    assert_eq!(to_predict, 7);
    assert_eq!(r["trajectory"]["agents"].as_u64().unwrap() + r["left_out_partial_future"].as_u64().unwrap(), 7);

    // The table: every bundle of a reported type at 3, 5, 8 s, finite, with its objects.
    let table = &r["motion_metrics"];
    let bundles = table["bundles"].as_array().unwrap();
    assert!(!bundles.is_empty());
    let objects: u64 = bundles.iter().filter(|b| b["seconds"] == 3.0).map(|b| b["overlap_count"].as_u64().unwrap()).sum();
    assert_eq!(objects, 7, "each track to predict is measured once per horizon");
    for b in bundles {
        assert!(["vehicle", "pedestrian", "cyclist"].contains(&b["object_kind"].as_str().unwrap()), "{b}");
        assert!([3.0, 5.0, 8.0].contains(&b["seconds"].as_f64().unwrap()), "{b}");
        for k in ["min_ade", "min_fde", "miss_rate", "overlap_rate", "map", "soft_map"] {
            assert!(b[k].as_f64().unwrap().is_finite(), "{k}: {b}");
        }
        assert!(b["min_fde"].as_f64().unwrap() > 0.0, "cv is not perfect: {b}");
        assert!((0.0..=1.0).contains(&b["miss_rate"].as_f64().unwrap()));
    }

    // The port's own figures on the same scenes and predictions.
    let (stats, config) = port_figures(&loaded);
    let expected: Vec<_> =
        stats.metrics(&config).into_iter().filter(|b| b.object_kind.is_some_and(|k| ObjectKind::REPORTED.contains(&k))).collect();
    assert_eq!(bundles.len(), expected.len());
    for (got, want) in bundles.iter().zip(&expected) {
        assert_eq!(got["object_kind"].as_str(), want.object_kind.map(|k| k.name()));
        assert_eq!(got["measurement_step"].as_u64(), Some(want.measurement_step as u64));
        for (k, v) in [
            ("min_ade", want.min_ade),
            ("min_fde", want.min_fde),
            ("miss_rate", want.miss_rate),
            ("overlap_rate", want.overlap_rate),
            ("map", want.map),
            ("soft_map", want.soft_map),
        ] {
            assert_eq!(got[k].as_f64(), Some(v), "{k} of {got}");
        }
    }
    let headline = Headline::from_bundles(&config, &expected).unwrap();
    assert_eq!(table["headline"]["min_fde"].as_f64(), Some(headline.min_fde));
    assert_eq!(table["headline"]["soft_map"].as_f64(), Some(headline.soft_map));
    assert_eq!(table["headline"]["bundles"].as_u64(), Some(expected.len() as u64));

    // report.md: the table and what its headline averages.
    let md = std::fs::read_to_string(whole.join("report.md")).unwrap();
    assert!(md.contains("## Motion-prediction challenge metrics"), "{md}");
    assert!(md.contains("averages the figures of the (type, horizon) rows above with equal weight"), "{md}");
    assert!(md.contains("| cv | clean | vehicle | 8 s | 4 |"), "{md}");
    assert!(md.contains("**headline**"), "{md}");
    assert!(md.contains("the tracks to predict of each scene"), "{md}");

    // Two shards in two parts, merged: the same table, to the bit.
    let parts = root.join("parts");
    for p in ["0/2", "1/2"] {
        assert_success(&eval(&scenes, &parts, &["--model", "cv", "--partition", p]));
    }
    assert_success(&run_htkit(&["merge", path_str(&parts)]));
    assert_eq!(result(&parts)["motion_metrics"], *table);
    assert_eq!(result(&parts)["trajectory"], r["trajectory"]);
}

#[test]
fn the_ground_truth_is_in_the_world_frame_with_its_velocities_and_headings() {
    let root = temp_dir("womd-eval-frame");
    let Some(scenes) = womd_scenes(&root) else { return };
    let (mut checked, mut agree) = (0, 0);
    for scene in scenes_of(&scenes) {
        let tracks = htkit::eval::motion_scoring::scene_tracks(&scene);
        println!("{}: theta {:.3}", scene.scene_id, scene.frame.theta);
        assert_eq!(tracks.len(), scene.agents.len());
        // The SDC is the frame's origin at t = 0.
        let sdc = scene.agents.iter().position(|a| a.role.unwrap().sdc).unwrap();
        let now = tracks[sdc].states[10];
        assert!((now.x - scene.frame.origin[0]).abs() < 1e-3 && (now.y - scene.frame.origin[1]).abs() < 1e-3);
        // World velocities and headings agree with the world positions' motion where it is fast.
        for t in tracks.iter().filter(|t| t.kind == ObjectKind::Vehicle) {
            for w in t.states.windows(3).filter(|w| w.iter().all(|s| s.valid)) {
                let (dx, dy) = ((w[2].x - w[0].x) / 0.2, (w[2].y - w[0].y) / 0.2);
                if dx.hypot(dy) < 5.0 {
                    continue;
                }
                checked += 1;
                let v = w[1];
                let close = (v.vx as f64 - dx).hypot(v.vy as f64 - dy) < 1.0 && (dy.atan2(dx) - v.heading as f64).sin().abs() < 0.1;
                agree += close as usize;
            }
        }
    }
    println!("{agree} of {checked} fast vehicle steps agree");
    assert!(checked > 100, "{checked}");
    assert!(agree as f64 > 0.95 * checked as f64, "{agree} of {checked}");
}

#[test]
fn agents_all_scores_every_agent_and_av2_gets_no_challenge_table() {
    let root = temp_dir("womd-eval-all");
    let Some(scenes) = womd_scenes(&root) else { return };
    let all = root.join("all");
    assert_success(&eval(&scenes, &all, &["--model", "cv", "--agents", "all"]));
    let r = result(&all);
    let loaded = scenes_of(&scenes);
    let with_future: usize = loaded.iter().flat_map(|s| &s.agents).filter(|a| a.future_valid.iter().any(|&v| v)).count();
    let measured: u64 = r["motion_metrics"]["bundles"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|b| b["seconds"] == 3.0)
        .map(|b| b["overlap_count"].as_u64().unwrap())
        .sum();
    let others: usize = loaded
        .iter()
        .flat_map(|s| &s.agents)
        .filter(|a| {
            a.future_valid.iter().any(|&v| v)
                && !matches!(a.object_type, ObjectType::Vehicle | ObjectType::Pedestrian | ObjectType::Cyclist)
        })
        .count();
    assert!(with_future > 7);
    assert_eq!(measured as usize + others, with_future, "every agent with an observed future, by type");

    // Argoverse 2's report has no challenge table (its outputs are unchanged).
    let av2 = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2");
    let av2_scenes = root.join("av2");
    assert_success(&run_htkit(&["preprocess", "--scenario-dir", path_str(&av2), "--out", path_str(&av2_scenes), "--quiet"]));
    let av2_out = root.join("av2_report");
    assert_success(&eval(&av2_scenes, &av2_out, &["--model", "cv"]));
    assert!(result(&av2_out).get("motion_metrics").is_none());
    assert_eq!(result(&av2_out)["trajectory"]["agents"], 22, "the focal tracks with a future");
    let md = std::fs::read_to_string(av2_out.join("report.md")).unwrap();
    assert!(!md.contains("Motion-prediction challenge") && md.contains("the AGENT (AV2: the focal track) of each scene"), "{md}");
}

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

/// Whether htkit found no ONNX Runtime (no ORT_DYLIB_PATH, none beside the binary, in .venv or
/// in python3's onnxruntime): the ONNX model tests are then skipped, saying so.
fn no_onnx_runtime(o: &std::process::Output) -> bool {
    let missing = stderr_text(o).contains("ONNX Runtime not found");
    if missing {
        println!("skipped: {}", stderr_text(o).trim());
    }
    missing
}

/// `tests/fixtures/ht_tiny_womd.onnx` (the `tiny` HT of python/htkit/ht trained on these two
/// scenes: python/README.md "WOMD") goes through the contract at WOMD's 11 / 80 steps and gets
/// the challenge table; the Argoverse 1 fixture is refused on WOMD shards and the WOMD one on
/// Argoverse 1 shards, by name.
#[test]
fn the_womd_fixture_is_scored_at_eleven_eighty_and_models_of_the_other_dataset_are_refused_by_name() {
    let root = temp_dir("womd-eval-ht");
    let Some(scenes) = womd_scenes(&root) else { return };
    let out = root.join("ht");
    let o = eval(&scenes, &out, &["--model", "cv", "--model", path_str(&fixture("ht_tiny_womd.onnx")), "--agents", "target"]);
    if no_onnx_runtime(&o) {
        return;
    }
    assert_success(&o);
    let report = read_json(&out.join("report.json"));
    let (cv, ht) = (&report["results"][0], &report["results"][1]);
    assert_eq!((cv["model"].as_str(), ht["model"].as_str()), (Some("cv"), Some("ht_tiny_womd.onnx")));
    assert_eq!(ht["trajectory"]["agents"], cv["trajectory"]["agents"], "the same tracks to predict");

    // Vehicle and pedestrian bundles at the three measurement steps (3, 5, 8 s), finite.
    let bundle = |r: &serde_json::Value, kind: &str, step: u64| -> serde_json::Value {
        let found: Vec<_> = r["motion_metrics"]["bundles"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|b| b["object_kind"] == kind && b["measurement_step"] == step)
            .cloned()
            .collect();
        assert_eq!(found.len(), 1, "{kind} at step {step}: {}", r["motion_metrics"]);
        found[0].clone()
    };
    for kind in ["vehicle", "pedestrian"] {
        for step in [5, 9, 15] {
            let b = bundle(ht, kind, step);
            for k in ["min_ade", "min_fde", "miss_rate", "overlap_rate", "map", "soft_map"] {
                assert!(b[k].as_f64().unwrap().is_finite(), "{k}: {b}");
            }
            assert!(b["min_fde"].as_f64().unwrap() > 0.0, "{b}");
        }
    }
    assert!(ht["motion_metrics"]["headline"]["min_fde"].as_f64().unwrap().is_finite());
    // Trained on these scenes: its 6 modes end nearer the vehicles' 8 s positions than cv's.
    let fde8 = |r: &serde_json::Value| bundle(r, "vehicle", 15)["min_fde"].as_f64().unwrap();
    assert!(fde8(ht) < fde8(cv), "vehicle minFDE at 8 s: {} vs cv's {}", fde8(ht), fde8(cv));

    // The Argoverse 1 fixture on WOMD shards, and the WOMD one on Argoverse 1 shards: refused
    // before scoring, naming both datasets.
    let o = eval(&scenes, &root.join("av1-model"), &["--model", path_str(&fixture("ht_tiny.onnx"))]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr_text(&o));
    let e = stderr_text(&o);
    assert!(
        e.contains("was built for argoverse1 (t_hst = 20, t_fut = 30)") && e.contains("the shards are womd (t_hst = 11, t_fut = 80)"),
        "{e}"
    );
    assert!(!root.join("av1-model/report.json").exists());
    let av1 = root.join("av1");
    assert_success(&common::run_preprocess(&common::csv_dir("forecasting_sample"), &common::map_dir(), &av1, &[]));
    let o = eval(&av1, &root.join("womd-model"), &["--model", path_str(&fixture("ht_tiny_womd.onnx"))]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr_text(&o));
    let e = stderr_text(&o);
    assert!(e.contains("was built for womd (t_hst = 11, t_fut = 80)") && e.contains("the shards are argoverse1"), "{e}");
}

/// `--device cuda` runs the WOMD fixture on the GPU where the loaded ONNX Runtime has the CUDA
/// execution provider and it starts; elsewhere (the tests' ORT is PyPI's CPU build,
/// scripts/requirements.txt) it fails at once, before any scoring, naming what is missing.
#[test]
fn device_cuda_with_the_womd_fixture_runs_on_the_gpu_or_fails_at_once_naming_what_is_missing() {
    let root = temp_dir("womd-eval-cuda");
    let Some(scenes) = womd_scenes(&root) else { return };
    let model = fixture("ht_tiny_womd.onnx");
    let out = root.join("cuda");
    let start = std::time::Instant::now();
    let o = eval(&scenes, &out, &["--model", path_str(&model), "--device", "cuda"]);
    if no_onnx_runtime(&o) {
        return;
    }
    let e = stderr_text(&o);
    if o.status.code() == Some(0) {
        // A CUDA build of ONNX Runtime and a GPU: the report records the device, and the
        // figures are those of the CPU up to float rounding.
        println!("--device cuda ran on the GPU");
        let report = read_json(&out.join("report.json"));
        assert_eq!(report["models"][0]["device"], "cuda:0");
        let cpu = root.join("cpu");
        assert_success(&eval(&scenes, &cpu, &["--model", path_str(&model), "--device", "cpu"]));
        let (g, c) = (result(&out), result(&cpu));
        let fde = |r: &serde_json::Value| r["motion_metrics"]["headline"]["min_fde"].as_f64().unwrap();
        assert!((fde(&g) - fde(&c)).abs() < 1e-2, "{} vs {}", fde(&g), fde(&c));
        return;
    }
    assert_eq!(o.status.code(), Some(2), "{e}");
    let no_provider = e.contains("no CUDA execution provider") && e.contains("onnxruntime-gpu==");
    let no_gpu = e.contains("did not start") && e.contains("no usable GPU");
    assert!(e.contains("--device cuda:0") && (no_provider || no_gpu), "{e}");
    assert!(start.elapsed().as_secs() < 30, "before any scoring");
    assert!(!out.join("report.json").exists());
    // On the CPU the same model is scored, and the report records the device.
    assert_success(&eval(&scenes, &out, &["--model", path_str(&model), "--device", "cpu"]));
    assert_eq!(read_json(&out.join("report.json"))["models"][0]["device"], "cpu");
}

#[test]
fn each_bundle_lists_its_trajectory_type_buckets_and_map_is_their_mean() {
    let root = temp_dir("womd-eval-buckets");
    let Some(scenes) = womd_scenes(&root) else { return };
    let out = root.join("report");
    assert_success(&eval(&scenes, &out, &["--model", "cv", "--agents", "target"]));
    let bundles = result(&out)["motion_metrics"]["bundles"].as_array().cloned().unwrap_or_default();
    assert_eq!(bundles.len(), 6);
    for b in &bundles {
        let buckets = b["buckets"].as_array().unwrap();
        assert!(!buckets.is_empty(), "{b}");
        // Every object measured at the step falls in one bucket.
        let objects: u64 = buckets.iter().map(|x| x["objects"].as_u64().unwrap()).sum();
        assert_eq!(objects, b["miss_count"].as_u64().unwrap(), "{b}");
        let mean = buckets.iter().map(|x| x["ap"].as_f64().unwrap()).sum::<f64>() / buckets.len() as f64;
        assert!((mean - b["map"].as_f64().unwrap()).abs() < 1e-12, "{b}");
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("### By trajectory type (8 s)") && md.contains("| cv | clean | pedestrian | – | 2 / 0.3333 |"), "{md}");
}
