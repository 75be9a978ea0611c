//! End-to-end runs of `htkit eval`: real K=1 predictions, the ONNX fixtures, noise.

mod common;

use arrow_array::{ArrayRef, Float32Array, Int32Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Field, Schema};
use common::{assert_success, path_str, run_htkit, run_preprocess, stderr_text};
use htkit::shard::writer::{offsets_from_counts, regular, wrap};
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::{Arc, OnceLock};

fn report(dir: &Path) -> serde_json::Value {
    common::read_json(&dir.join("report.json"))
}

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

/// Scene and label shards of the 194 sequences, made once.
fn scenes() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let base = common::temp_dir("cli_eval_data");
        let out = base.join("scenes");
        assert_success(&run_preprocess(&common::csv_dir("numbered_1_to_200"), &common::map_dir(), &out, &[]));
        let o = run_htkit(&["label", "--scenes", path_str(&out), "--quiet"]);
        assert_success(&o);
        out
    })
}

/// Runs `htkit eval --scenes <the shards of scenes()> --quiet`, then `args`.
fn run_eval(args: &[&str]) -> Output {
    let mut all = vec!["eval", "--scenes", path_str(scenes()), "--quiet"];
    all.extend_from_slice(args);
    run_htkit(&all)
}

/// An eval run into `out` that must succeed, and its report.
fn eval(out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["--out", path_str(out)];
    args.extend_from_slice(extra);
    assert_success(&run_eval(&args));
    report(out)
}

/// The results without their timing fields.
fn figures(r: &serde_json::Value) -> Vec<serde_json::Value> {
    r["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| {
            let mut x = x.clone();
            for k in ["seconds", "inference_seconds", "scenes_per_second", "model"] {
                x.as_object_mut().unwrap().remove(k);
            }
            x
        })
        .collect()
}

#[test]
fn real_k1_predictions_give_the_published_figures() {
    // ../shared/data/argoverse1/predictions/aaronthy_k1_sample: 100 AGENT samples, one
    // prediction each, with ground truth; converted here to the --predictions layout.
    let dir = common::av1().join("predictions/aaronthy_k1_sample");
    let text = std::fs::read_to_string(dir.join("trajectories.csv")).unwrap();
    let mut pred = vec![vec![[0f32; 2]; 30]; 100];
    let mut gt = vec![vec![[0f32; 2]; 30]; 100];
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (i, step): (usize, usize) = (f[0].parse().unwrap(), f[2].parse().unwrap());
        let p = [f[3].parse::<f64>().unwrap() as f32, f[4].parse::<f64>().unwrap() as f32];
        match f[1] {
            "pred" => pred[i][step] = p,
            "gt" => gt[i][step] = p,
            _ => {}
        }
    }
    let n = 100;
    let flat = |v: &Vec<Vec<[f32; 2]>>| -> Vec<f32> { v.iter().flat_map(|t| t.iter().flat_map(|p| *p)).collect() };
    let traj: ArrayRef = Arc::new(Float32Array::from(flat(&pred)));
    let trajectories = wrap(wrap(wrap(traj, regular(n * 30, 2)), regular(n, 30)), regular(n, 1));
    let probabilities = wrap(Arc::new(Float32Array::from(vec![1.0f32; n])), regular(n, 1));
    let gt_future =
        wrap(wrap(Arc::new(Float32Array::from(flat(&gt))), regular(n * 30, 2)), offsets_from_counts(std::iter::repeat_n(30, n)));
    let columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from_iter_values((0..n).map(|i| format!("aaronthy/{i}")))),
        Arc::new(Int32Array::from(vec![0; n])),
        trajectories,
        probabilities,
        gt_future,
    ];
    let fields: Vec<Field> = ["scene_id", "agent_index", "trajectories", "probabilities", "gt_future"]
        .iter()
        .zip(&columns)
        .map(|(name, c)| Field::new(*name, c.data_type().clone(), false))
        .collect();
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).unwrap();
    let base = common::temp_dir("cli_eval_aaronthy");
    let file = base.join("preds.parquet");
    let mut w = parquet::arrow::ArrowWriter::try_new(std::fs::File::create(&file).unwrap(), batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
    assert!(matches!(batch.schema().field(2).data_type(), DataType::List(_)));

    let out = base.join("report");
    let o = run_htkit(&["eval", "--predictions", path_str(&file), "--out", path_str(&out), "--quiet"]);
    assert_success(&o);
    let t = &report(&out)["results"][0]["trajectory"];
    assert_eq!(t["agents"], 100);
    let close = |v: &serde_json::Value, want: f64| (v.as_f64().unwrap() - want).abs() < 1e-5;
    assert!(close(&t["ade_k1"]["mean"], 1.98840), "{}", t["ade_k1"]);
    assert!(close(&t["fde_k1"]["mean"], 4.54565), "{}", t["fde_k1"]);
    assert!(close(&t["mr_k6"]["mean"], 0.71), "{}", t["mr_k6"]);
    assert!(close(&t["min_fde_k6"]["mean"], 4.54565), "one mode: minFDE = FDE");
    let rows = htkit::shard::reader::read_batches(&out.join("agents.parquet")).unwrap();
    assert_eq!(rows.iter().map(|b| b.num_rows()).sum::<usize>(), 100);
}

#[test]
fn the_cv_onnx_fixture_scores_like_the_builtin_cv() {
    let base = common::temp_dir("cli_eval_onnx");
    let r = eval(&base.join("both"), &["--model", "cv", "--model", path_str(&fixture("cv_k6.onnx")), "--agents", "all"]);
    let f = figures(&r);
    assert_eq!(f.len(), 2);
    assert_eq!(f[0], f[1], "ONNX cv and built-in cv");
    let t = &r["results"][0]["trajectory"];
    assert!(t["agents"].as_u64().unwrap() > 1000, "--agents all scores every agent with a full future");
    assert!(r["results"][0]["left_out_partial_future"].as_u64().unwrap() > 0);
    assert!(r["results"][0]["decision"]["left_out_unknown"].as_u64().unwrap() > 0);
    assert_eq!(r["models"][1]["sha256"].as_str().unwrap().len(), 64);
    assert!(r["data"]["scenes_manifest_sha256"].is_string() && r["data"]["labels_manifest_sha256"].is_string());
    // Deterministic whatever the thread count.
    let one = eval(&base.join("t1"), &["--model", path_str(&fixture("cv_k6.onnx")), "--agents", "all", "--threads", "1"]);
    assert_eq!(figures(&one)[0], f[1]);
    let md = std::fs::read_to_string(base.join("both/report.md")).unwrap();
    assert!(md.contains("Table 3") && md.contains("Table 4") && md.contains("cv_k6.onnx"), "{md}");
}

#[test]
fn a_model_off_the_contract_is_refused_naming_expected_and_found() {
    let base = common::temp_dir("cli_eval_bad");
    let o = run_eval(&["--model", path_str(&fixture("bad_shape.onnx")), "--out", path_str(&base)]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr_text(&o);
    assert!(e.contains("`trajectories`") && e.contains("[?, 6, 30, 3]") && e.contains("[A, K, 30, 2]"), "{e}");
    assert!(e.contains("expected inputs") && e.contains("found outputs"), "{e}");
    let o = run_eval(&["--model", "/nonexistent.onnx", "--out", path_str(&base)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("/nonexistent.onnx"));
}

#[test]
fn noise_is_seeded_proportionate_and_zero_at_p0() {
    let base = common::temp_dir("cli_eval_noise");
    let clean = eval(&base.join("clean"), &["--model", "cv", "--agents", "all"]);
    let zero = eval(&base.join("zero"), &["--model", "cv", "--agents", "all", "--noise", "po=0"]);
    let (c, z) = (figures(&clean), figures(&zero));
    // --noise runs its level beside the clean run (docs/reference.md §5.6).
    assert_eq!(z.len(), 2, "clean + the level");
    assert!(z[0]["noise"].is_null() && z[1]["noise"]["kind"] == "po", "{z:?}");
    assert_eq!(c[0]["trajectory"], z[1]["trajectory"], "p = 0 equals the clean run");
    assert_eq!(c[0]["decision"], z[1]["decision"]);

    let sweep = ["--model", "cv", "--agents", "all", "--sweep", "po=0.05", "--sweep", "pn=0.05,0.2", "--seed", "7"];
    let a = eval(&base.join("a"), &sweep);
    let b = eval(&base.join("b"), &sweep);
    assert_eq!(figures(&a), figures(&b), "same seed, same figures");
    let mut other = sweep.to_vec();
    *other.last_mut().unwrap() = "8";
    let d = eval(&base.join("d"), &other);
    assert_ne!(figures(&a)[1]["trajectory"], figures(&d)[1]["trajectory"], "another seed, other corruption");

    let results = a["results"].as_array().unwrap();
    assert_eq!(results.len(), 4, "clean + 3 levels");
    let po = &results[1];
    assert_eq!(po["noise"]["kind"], "po");
    let share = po["corrupted_share"].as_f64().unwrap();
    assert!(po["observed_frames"].as_u64().unwrap() > 40_000);
    assert!((share - 0.05).abs() < 0.005, "share of corrupted frames at p = 0.05: {share}");
    // Losing displacements slows cv's extrapolation: minFDE changes; more noise, more error.
    let fde = |i: usize| results[i]["trajectory"]["min_fde_k6"]["mean"].as_f64().unwrap();
    assert!(fde(1) != fde(0));
    assert!(fde(3) > fde(2) && fde(2) > fde(0), "pn 0.2 > pn 0.05 > clean: {} {} {}", fde(3), fde(2), fde(0));
    let svg = std::fs::read_to_string(base.join("a/noise.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("cv po") && svg.contains("cv pn"));
    let md = std::fs::read_to_string(base.join("a/report.md")).unwrap();
    assert!(md.contains("Table 5") && md.contains("pn=0.2"), "{md}");
    let rows: usize = htkit::shard::reader::read_batches(&base.join("a/agents.parquet")).unwrap().iter().map(|b| b.num_rows()).sum();
    assert_eq!(rows as u64, 4 * results[0]["trajectory"]["agents"].as_u64().unwrap());
}

/// `--skip-parked` leaves the parked agents (label flag) out of the decision and lane metrics,
/// and the report says how many; the trajectory figures do not change.
#[test]
fn skip_parked_leaves_parked_agents_out_of_the_decisions() {
    let base = common::temp_dir("cli_eval_parked");
    let all = eval(&base.join("all"), &["--model", "cv", "--agents", "all"]);
    let skip = eval(&base.join("skip"), &["--model", "cv", "--agents", "all", "--skip-parked"]);
    let (a, k) = (&all["results"][0], &skip["results"][0]);
    let parked = k["left_out_parked"].as_u64().unwrap();
    assert!(parked > 100, "the sample has hundreds of parked agents: {parked}");
    assert_eq!(a["left_out_parked"].as_u64(), Some(0));
    let judged = |r: &serde_json::Value| r["decision"]["agents"].as_u64().unwrap() + r["decision"]["left_out_unknown"].as_u64().unwrap();
    assert_eq!(judged(a), judged(k) + parked, "parked agents are judged (S), so they leave the judged count");
    assert_eq!(a["trajectory"], k["trajectory"]);
    assert_eq!(skip["config"]["skip_parked"], true);
    let md = std::fs::read_to_string(base.join("skip/report.md")).unwrap();
    assert!(md.contains(&format!("{parked} parked left out")), "{md}");
}

/// `--seeds 3` draws a level three times (seeds 7, 8, 9): each draw is the run that `--seed`
/// alone gives, the report averages them and gives their spread, Figure 6 draws whiskers.
#[test]
fn several_seeds_give_each_level_its_draws_and_their_spread() {
    let base = common::temp_dir("cli_eval_seeds");
    let r = eval(&base.join("three"), &["--model", "cv", "--sweep", "pn=0.1", "--seed", "7", "--seeds", "3"]);
    let results = r["results"].as_array().unwrap();
    assert_eq!(results.len(), 4, "clean + 3 draws");
    assert!(results[0]["seed"].is_null(), "the clean run is drawn once");
    let seeds: Vec<u64> = results[1..].iter().map(|x| x["seed"].as_u64().unwrap()).collect();
    assert_eq!(seeds, [7, 8, 9]);
    assert_eq!(r["config"]["seeds"], 3);
    let one = eval(&base.join("one"), &["--model", "cv", "--sweep", "pn=0.1", "--seed", "8"]);
    assert_eq!(one["results"][1]["trajectory"], results[2]["trajectory"], "the draw of seed 8 is the run with --seed 8");
    let fde: Vec<f64> = results[1..].iter().map(|x| x["trajectory"]["min_fde_k6"]["mean"].as_f64().unwrap()).collect();
    assert!(fde[0] != fde[1] && fde[1] != fde[2], "each seed corrupts anew: {fde:?}");
    let mean = fde.iter().sum::<f64>() / 3.0;
    let sd = (fde.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 2.0).sqrt();
    let (lo, hi) = (fde.iter().copied().fold(f64::MAX, f64::min), fde.iter().copied().fold(f64::MIN, f64::max));
    let md = std::fs::read_to_string(base.join("three/report.md")).unwrap();
    let row = md.lines().find(|l| l.starts_with("| cv | pn=0.1 | 3 |")).unwrap_or_else(|| panic!("a noise row with 3 draws:\n{md}"));
    assert!(row.contains(&format!("{mean:.4} / ")), "mean over the draws in {row}");
    assert!(row.ends_with(&format!(" {sd:.4} [{lo:.4}, {hi:.4}] |")), "sd [min, max] of the draws in {row}");
    assert!(!md.contains("| cv | pn=0.1 seed"), "the draws are not listed one by one in the trajectory table:\n{md}");
    let svg = std::fs::read_to_string(base.join("three/noise.svg")).unwrap();
    assert_eq!(svg.matches("class=\"spread\"").count(), 6, "one whisker (line + 2 caps) per panel");
    let batches = htkit::shard::reader::read_batches(&base.join("three/agents.parquet")).unwrap();
    let mut levels = std::collections::BTreeSet::new();
    for b in &batches {
        let c = b.column_by_name("noise").unwrap().as_any().downcast_ref::<StringArray>().unwrap();
        levels.extend(c.iter().flatten().map(str::to_string));
    }
    assert_eq!(levels.into_iter().collect::<Vec<_>>(), ["clean", "pn=0.1 seed 7", "pn=0.1 seed 8", "pn=0.1 seed 9"]);
    let o = run_eval(&["--model", "cv", "--seeds", "0", "--out", path_str(&base.join("zero"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("--seeds must be at least 1"));
}

/// A model whose trajectories are NaN is refused, not scored (a NaN trajectory would count as
/// no miss: MR 0), and no report that looks complete is left behind.
#[test]
fn a_model_with_nan_outputs_is_refused_naming_scene_agent_and_output() {
    let base = common::temp_dir("cli_eval_nan");
    let out = base.join("report");
    let o = run_eval(&["--model", path_str(&fixture("nan_outputs.onnx")), "--out", path_str(&out)]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr_text(&o);
    assert!(e.contains("scene numbered_1_to_200/") && e.contains("nan_outputs.onnx: output trajectories[0, 0, 0, 0] = NaN"), "{e}");
    assert!(e.contains("does not score NaN"), "{e}");
    assert!(!out.join("report.json").exists() && !out.join("report.md").exists());
}

/// The HT fixture (`tests/fixtures/ht_tiny.onnx`: the `tiny` Holistic Transformer of
/// htkit.ht (python/htkit/ht), trained on these 194 scenes): a real HT graph goes through the contract, with
/// trajectories, decisions and lane probabilities, side by side with cv.
#[test]
fn the_ht_fixture_is_scored_through_the_contract() {
    let base = common::temp_dir("cli_eval_ht");
    let r = eval(&base, &["--model", path_str(&fixture("ht_tiny.onnx")), "--model", "cv"]);
    let (ht, cv) = (&r["results"][0], &r["results"][1]);
    assert_eq!(ht["model"], "ht_tiny.onnx");
    assert_eq!(ht["trajectory"]["agents"], 194);
    let fde = |x: &serde_json::Value| x["trajectory"]["min_fde_k6"]["mean"].as_f64().unwrap();
    assert!(fde(ht).is_finite() && fde(ht) > 0.5, "{}", fde(ht));
    assert!(fde(ht) < fde(cv), "trained on these scenes, its 6 modes beat constant velocity: {} vs {}", fde(ht), fde(cv));
    assert_eq!(ht["decision"]["agents"], cv["decision"]["agents"], "the same judged AGENTs");
    assert!(ht["decision"]["accuracy"].as_f64().unwrap() > 0.0);
    assert_eq!(ht["lane"]["pairs"], cv["lane"]["pairs"], "lane probabilities for every (agent, vector)");
    let sha = r["models"][0]["sha256"].as_str().unwrap();
    assert_eq!(sha.len(), 64, "the report names the model by its hash");
    let md = std::fs::read_to_string(base.join("report.md")).unwrap();
    assert!(md.contains("| ht_tiny.onnx | clean | 194 |"), "{md}");
    assert!(base.join("confusion-ht_tiny.onnx.png").is_file());
}

/// Labels of other scenes are refused before any scoring (their decision tables would
/// silently shrink); an --out that cannot be written is refused before any scoring too.
#[test]
fn foreign_labels_and_an_unwritable_out_are_refused_up_front() {
    let base = common::temp_dir("cli_eval_foreign");
    let other = base.join("other");
    assert_success(&run_preprocess(&common::csv_dir("forecasting_sample"), &common::map_dir(), &other, &["--label"]));
    let out = base.join("report");
    let o = run_eval(&["--labels", path_str(&other.join("labels")), "--model", "cv", "--out", path_str(&out)]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr_text(&o);
    assert!(e.contains("made from other scenes than --scenes") && e.contains("htkit label --scenes"), "{e}");
    assert!(!out.join("report.json").exists());
    let file = base.join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let o = run_eval(&["--model", "cv", "--out", path_str(&file.join("report"))]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr_text(&o);
    assert!(e.contains("cannot create") && e.contains("a-file/report"), "{e}");
}

/// A model name that is no file says which models are built in.
#[test]
fn a_model_that_is_no_file_names_the_built_in_ones() {
    let out = common::temp_dir("eval_cvv");
    let o = run_eval(&["--model", "cvv", "--out", path_str(&out)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr_text(&o).contains("cvv: cannot read") && stderr_text(&o).contains("built-in baselines cv and cyra"),
        "{}",
        stderr_text(&o)
    );
}

/// An `--out` used again holds only the new run's files: no noise figure or confusion matrix of
/// the earlier run stays beside the new report.
#[test]
fn a_reused_out_keeps_no_figures_of_the_earlier_run() {
    let out = common::temp_dir("eval_reused_out");
    eval(&out, &["--model", "cv", "--model", "cyra", "--sweep", "po=0.1"]);
    for f in ["noise.png", "noise.svg", "confusion-cyra.png", "confusion-cyra.svg"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    eval(&out, &["--model", "cv"]);
    for f in ["noise.png", "noise.svg", "confusion-cyra.png", "confusion-cyra.svg"] {
        assert!(!out.join(f).exists(), "{f} of the earlier run is still there");
    }
    assert!(out.join("confusion-cv.png").is_file() && out.join("report.json").is_file());
}
