//! Evaluation on Argoverse 2 shards (docs/reference.md §6.3): the model contract at AV2's time
//! base, models built for the other dataset refused by name, `--agents target | scored | all`.

mod common;

use common::{assert_success, path_str, read_json, run_htkit, stderr_text};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

/// The 23 shared AV2 scenarios, preprocessed and labelled once for this test binary.
fn av2_scenes() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("htkit-av2-eval-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let split = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2");
        assert_success(&run_htkit(&["preprocess", "--scenario-dir", path_str(&split), "--out", path_str(&dir), "--label", "--quiet"]));
        dir
    })
}

fn eval(scenes: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["eval", "--scenes", path_str(scenes), "--out", path_str(out), "--quiet"];
    args.extend_from_slice(extra);
    run_htkit(&args)
}

fn first_result(out: &Path) -> serde_json::Value {
    read_json(&out.join("report.json"))["results"][0].clone()
}

#[test]
fn the_av2_fixture_is_scored_at_fifty_sixty_and_models_of_the_other_dataset_are_refused_by_name() {
    let scenes = av2_scenes();
    let out = scenes.with_extension("ht");
    let o = eval(scenes, &out, &["--model", path_str(&fixture("ht_tiny_av2.onnx")), "--model", "cv"]);
    assert_success(&o);
    let r = first_result(&out);
    assert_eq!(r["model"], "ht_tiny_av2.onnx");
    assert_eq!(r["trajectory"]["agents"], 22, "the 22 focal tracks with a future; the test-split one is left out");
    assert_eq!((r["scenes"].as_u64(), r["left_out_partial_future"].as_u64()), (Some(23), Some(1)));
    assert!(r["trajectory"]["min_fde_k6"]["mean"].as_f64().unwrap() < 8.0, "trained on these scenes: better than cv's 8.37");

    // The AV1 fixture on AV2 shards, and the AV2 one on AV1 shards: refused before scoring,
    // naming both datasets.
    let o = eval(scenes, &out.with_extension("x"), &["--model", path_str(&fixture("ht_tiny.onnx"))]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr_text(&o);
    assert!(e.contains("was built for argoverse1 (t_hst = 20, t_fut = 30)") && e.contains("the shards are argoverse2"), "{e}");
    let av1 = scenes.with_extension("av1");
    assert_success(&common::run_preprocess(&common::csv_dir("forecasting_sample"), &common::map_dir(), &av1, &[]));
    let o = eval(&av1, &out.with_extension("y"), &["--model", path_str(&fixture("ht_tiny_av2.onnx"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("was built for argoverse2 (t_hst = 50, t_fut = 60)"), "{}", stderr_text(&o));
    // A model without that metadata is still held to the shards' t_hst and t_fut.
    let o = eval(&av1, &out.with_extension("z"), &["--model", path_str(&fixture("cv_k6.onnx"))]);
    assert_success(&o);
}

#[test]
fn agents_target_scored_and_all_select_the_focal_the_scored_and_everyone() {
    let scenes = av2_scenes();
    let counts: Vec<u64> = ["target", "scored", "all"]
        .iter()
        .map(|a| {
            let out = scenes.with_extension(format!("agents-{a}"));
            assert_success(&eval(scenes, &out, &["--model", "cv", "--agents", a]));
            let md = std::fs::read_to_string(out.join("report.md")).unwrap();
            assert!(md.contains(&format!("(`--agents {a}`)")), "{md}");
            first_result(&out)["trajectory"]["agents"].as_u64().unwrap()
        })
        .collect();
    // Counted from the scene shards: focal and scored tracks with their full 60-step future.
    let mut scored = 0u64;
    let mut all = 0u64;
    for f in common::scene_shard_files(scenes) {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let tb = htkit::timebase::TimeBase { history_steps: 50, future_steps: 60, tick: htkit::timebase::Tick::Regular { seconds: 0.1 } };
        for s in htkit::shard::scenes::read_scenes(scenes, &name, &tb).unwrap() {
            for (i, a) in s.agents.iter().enumerate() {
                let full = a.future_valid.iter().all(|&v| v);
                let picked = i == 0 || matches!(a.category, htkit::sequence::TrackCategory::Scored | htkit::sequence::TrackCategory::Focal);
                scored += (full && picked) as u64;
                all += full as u64;
            }
        }
    }
    assert_eq!(counts, [22, scored, all]);
    assert!(22 < scored && scored < all, "{counts:?}");
}

#[test]
fn world_metrics_come_with_scored_and_survive_partitions() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("htkit-av2-worlds-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let split = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2");
    let cfg = common::write_shard_size_config(&dir, 8, 4);
    let scenes = dir.join("scenes");
    assert_success(&run_htkit(&[
        "preprocess",
        "--scenario-dir",
        path_str(&split),
        "--out",
        path_str(&scenes),
        "--config",
        path_str(&cfg),
        "--quiet",
    ]));
    let whole = dir.join("whole");
    assert_success(&eval(&scenes, &whole, &["--model", "cv", "--agents", "scored"]));
    let w = first_result(&whole)["world"].clone();
    assert_eq!(
        (w["scenes"].as_u64(), w["actors"].as_u64()),
        (Some(22), Some(83)),
        "every focal and scored track with a future, wherever it is"
    );
    let (fde, mr) = (w["avg_min_fde"]["mean"].as_f64().unwrap(), w["actor_mr"].as_f64().unwrap());
    assert!(fde > 0.0 && (0.0..=1.0).contains(&mr));
    let md = std::fs::read_to_string(whole.join("report.md")).unwrap();
    assert!(md.contains("## Multi-agent worlds"), "{md}");
    // Without scored no world section.
    assert_success(&eval(&scenes, &dir.join("target"), &["--model", "cv"]));
    assert!(first_result(&dir.join("target")).get("world").is_none());
    // Three shards in two partitions, merged: the same worlds.
    let parts = dir.join("parts");
    for p in ["0/2", "1/2"] {
        assert_success(&eval(&scenes, &parts, &["--model", "cv", "--agents", "scored", "--partition", p]));
    }
    assert_success(&run_htkit(&["merge", path_str(&parts)]));
    assert_eq!(first_result(&parts)["world"], w);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn device_cuda_without_a_cuda_runtime_fails_at_once_naming_what_is_missing() {
    let scenes = av2_scenes();
    let out = scenes.with_extension("cuda");
    let start = std::time::Instant::now();
    let o = eval(scenes, &out, &["--model", path_str(&fixture("ht_tiny_av2.onnx")), "--device", "cuda"]);
    // The ONNX Runtime of the tests is PyPI's CPU build (scripts/requirements.txt).
    assert_eq!(o.status.code(), Some(2), "{}", stderr_text(&o));
    let e = stderr_text(&o);
    assert!(e.contains("--device cuda:0") && e.contains("no CUDA execution provider") && e.contains("onnxruntime-gpu=="), "{e}");
    assert!(start.elapsed().as_secs() < 30, "before any scoring");
    assert!(!out.join("report.json").exists());
    let o = eval(scenes, &out, &["--model", "cv", "--device", "gpu"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("expected cpu, cuda or cuda:N"), "{}", stderr_text(&o));
    // The built-in baselines run on the CPU whatever the device; ONNX models record theirs.
    assert_success(&eval(scenes, &out, &["--model", path_str(&fixture("ht_tiny_av2.onnx")), "--device", "cpu"]));
    assert_eq!(read_json(&out.join("report.json"))["models"][0]["device"], "cpu");
}
