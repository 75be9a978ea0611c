//! `htkit eval`: score an ONNX model or a built-in baseline on labelled scene shards.
pub const USAGE: &str = "\
Scores models on scene shards (and their labels) as SPEC §5 defines: K=1 and K=6
minADE/minFDE (Argoverse's rule), MR at 2.0 m, brier-minFDE (mean and variance); per-class
maneuver precision/recall/F1, accuracy, macro F1, the yield class, the confusion matrix; lane
decision precision/recall/F1/accuracy and case-level recall. Optionally with input noise
(paper §4.5), one level or a sweep (paper Table 5 and Figure 6).

Usage:
    htkit eval --scenes <dir> [--labels <dir>] --model <model.onnx|cv|cyra> [--model ...]
               [--agents target|all] [--out report/] [--threads N]
               [--noise po=0.05] [--sweep po=0.01,0.03 --sweep pn=0.01,0.03] [--seed 7]
    htkit eval --predictions preds.parquet [--scenes <dir>] [--out report/]

--model may be given several times: the models are scored side by side. `cv` (constant
velocity, 6 speed-scaled modes) and `cyra` (constant yaw rate and acceleration) are built in.
--labels defaults to <scenes>/labels. --agents target scores the AGENT; all scores every agent
with a full future. The ONNX Runtime library is found in the repository's .venv, or where
python3 imports onnxruntime from, or at ORT_DYLIB_PATH.

Writes <out>/report.json (every figure, the config, model hashes, data manifest hashes),
report.md (tables laid out as the paper's Tables 3-5), agents.parquet (one row per scored
agent and run) and, with --sweep, noise.svg.";

use clap::Args as ClapArgs;
use rayon::prelude::*;
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crate::batch;
use crate::eval::metrics::{LaneCounter, TrajectoryScore, decision_metrics, score_trajectory, trajectory_metrics};
use crate::eval::noise::{self, Noise};
use crate::eval::report::{RunResult, increments, markdown, noise_svg};
use crate::label::Maneuver;
use crate::predict::baselines::{ConstantVelocity, ConstantYawRateAcceleration};
use crate::predict::contract::HORIZON;
use crate::predict::onnx::OnnxModel;
use crate::predict::{LaneInput, ModelInput, Prediction, Predictor};
use crate::scene::Scene;
use crate::shard::labels::{LabelRow, read_labels};
use crate::shard::pages::LanePages;
use crate::shard::reader::{
    DECODE_BATCH_ROWS, EVAL_INPUT_COLUMNS, EVAL_INPUT_COLUMNS_BUT_LANES, batch_to_lane_inputs, batch_to_scenes, label_name, lane_inputs_from_pages,
    scene_shards, stream_batches,
};
use crate::shard::writer::write_atomic;

#[derive(ClapArgs, Debug, Clone)]
#[command(about = "Score an ONNX model or a baseline: trajectory, decision and noise-robustness metrics", long_about = USAGE)]
pub struct Args {
    /// Output directory of `htkit preprocess`
    #[arg(long)]
    pub scenes: Option<PathBuf>,
    /// Output directory of `htkit label` (default: <scenes>/labels)
    #[arg(long)]
    pub labels: Option<PathBuf>,
    /// model.onnx, cv or cyra; repeat to compare models
    #[arg(long)]
    pub model: Vec<String>,
    /// Score predictions given as Parquet (scene_id, agent_index, trajectories, probabilities[, gt_future])
    #[arg(long)]
    pub predictions: Option<PathBuf>,
    /// target: the AGENT; all: every agent with a full future
    #[arg(long, default_value = "target", value_parser = ["target", "all"])]
    pub agents: String,
    /// One noise level, e.g. po=0.05 or pn=0.03
    #[arg(long, value_parser = Noise::parse)]
    pub noise: Option<Noise>,
    /// Noise levels to sweep, e.g. po=0.01,0.03,0.05,0.08 (repeatable)
    #[arg(long)]
    pub sweep: Vec<String>,
    /// Seed of the noise generator
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Report directory
    #[arg(long, default_value = "report")]
    pub out: PathBuf,
    /// Worker threads (0: one per core)
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress output, no summary on stderr
    #[arg(long)]
    pub quiet: bool,
}

/// A model to score.
#[derive(Clone)]
pub enum ModelSpec {
    Cv,
    Cyra,
    Onnx(Arc<OnnxModel>),
}

impl ModelSpec {
    pub fn parse(s: &str) -> Result<ModelSpec, String> {
        match s {
            "cv" => Ok(ModelSpec::Cv),
            "cyra" => Ok(ModelSpec::Cyra),
            path => Ok(ModelSpec::Onnx(Arc::new(OnnxModel::open(Path::new(path))?))),
        }
    }

    pub fn name(&self) -> String {
        match self {
            ModelSpec::Cv => "cv".into(),
            ModelSpec::Cyra => "cyra".into(),
            ModelSpec::Onnx(m) => m.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        }
    }

    fn predictor(&self) -> Result<Box<dyn Predictor>, String> {
        Ok(match self {
            ModelSpec::Cv => Box::new(ConstantVelocity),
            ModelSpec::Cyra => Box::new(ConstantYawRateAcceleration),
            ModelSpec::Onnx(m) => Box::new(m.predictor()?),
        })
    }
}

thread_local! {
    /// One predictor per (worker thread, model): ONNX sessions are not shared across threads.
    static PREDICTORS: RefCell<HashMap<usize, Box<dyn Predictor>>> = RefCell::new(HashMap::new());
}

/// One scored agent.
#[derive(Debug, Clone)]
pub struct AgentRow {
    pub scene_id: String,
    pub agent_index: usize,
    pub track_id: String,
    pub run: usize,
    pub score: TrajectoryScore,
    pub true_class: Option<Maneuver>,
    pub predicted_class: Option<Maneuver>,
}

fn argmax(x: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in x.iter().enumerate() {
        if v > x[best] {
            best = i;
        }
    }
    best
}

fn modes(p: &Prediction, a: usize) -> Vec<Vec<[f32; 2]>> {
    (0..p.num_modes).map(|k| p.trajectory(a, k).collect()).collect()
}

/// Evaluates one scene for one (model, noise level).
fn eval_scene(
    scene: &Scene,
    lanes: &LaneInput,
    labels: Option<&[LabelRow]>,
    predictor: &mut dyn Predictor,
    noise: Option<Noise>,
    seed: u64,
    all_agents: bool,
    run: usize,
) -> Result<RunAcc, String> {
    let mut out = RunAcc { scenes: 1, ..RunAcc::default() };
    let noisy;
    let agents: &[crate::scene::Agent] = match noise {
        Some(n) => {
            let (a, c, o) = noise::apply(scene, n, seed);
            out.corrupted = c;
            out.observed = o;
            noisy = a;
            &noisy
        }
        None => &scene.agents,
    };
    let input = ModelInput::new(agents, lanes);
    let t = Instant::now();
    let pred = predictor.predict(&input).map_err(|e| format!("scene {}: {e}", scene.scene_id))?;
    out.inference = t.elapsed().as_secs_f64();
    let selected = if all_agents { 0..scene.agents.len() } else { 0..1 };
    for a in selected {
        let agent = &scene.agents[a];
        let label = labels.and_then(|l| l.get(a)).filter(|l| l.label.agent_index == a && l.label.track_id == agent.track_id);
        let predicted = pred.maneuver(a).map(|m| Maneuver::ALL[argmax(m)]);
        if let (Some(l), Some(p)) = (label, predicted) {
            out.decisions.push((l.label.maneuver.code() as usize, p.code() as usize));
        }
        if let (Some(l), Some(lp)) = (label, pred.lane(a)) {
            if l.label.maneuver != Maneuver::Unknown {
                out.lanes.add(lp, &l.label.lane_positive, 0.5);
            }
        }
        if !agent.future_valid.iter().all(|&v| v) {
            out.partial += 1;
            continue;
        }
        let score = score_trajectory(&modes(&pred, a), pred.probabilities(a), &agent.future, 6, 2.0);
        out.rows.push(AgentRow {
            scene_id: scene.scene_id.clone(),
            agent_index: a,
            track_id: agent.track_id.clone(),
            run,
            score,
            true_class: label.map(|l| l.label.maneuver),
            predicted_class: predicted,
        });
    }
    Ok(out)
}

/// Accumulated results of one run (model × noise level): of one scene, of a shard, of all.
#[derive(Debug, Default)]
struct RunAcc {
    rows: Vec<AgentRow>,
    decisions: Vec<(usize, usize)>,
    lanes: LaneCounter,
    partial: u64,
    corrupted: u64,
    observed: u64,
    inference: f64,
    scenes: usize,
}

impl RunAcc {
    fn merge(&mut self, o: RunAcc) {
        self.rows.extend(o.rows);
        self.decisions.extend(o.decisions);
        self.lanes.merge(&o.lanes);
        self.partial += o.partial;
        self.corrupted += o.corrupted;
        self.observed += o.observed;
        self.inference += o.inference;
        self.scenes += o.scenes;
    }
}

pub fn run(args: &Args) -> Result<i32, String> {
    let pool = batch::thread_pool(args.threads)?;
    let threads = pool.current_num_threads();
    pool.install(|| {
        if let Some(p) = &args.predictions {
            return run_predictions(args, p, threads);
        }
        run_models(args, threads)
    })
}

fn levels(args: &Args) -> Result<Vec<Option<Noise>>, String> {
    let mut levels = vec![None];
    if let Some(n) = args.noise {
        if !args.sweep.is_empty() {
            return Err("--noise and --sweep do not go together".into());
        }
        levels = vec![Some(n)];
    }
    for s in &args.sweep {
        levels.extend(noise::parse_sweep(s).map_err(|e| format!("--sweep {e}"))?.into_iter().map(Some));
    }
    Ok(levels)
}

fn manifest_hash(dir: &Path) -> Option<String> {
    std::fs::read(dir.join("manifest.json")).ok().map(|b| batch::sha256_hex(&b))
}

fn run_models(args: &Args, threads: usize) -> Result<i32, String> {
    let start = Instant::now();
    let scenes_dir = args.scenes.clone().ok_or("--scenes is required (or --predictions)")?;
    if args.model.is_empty() {
        return Err("--model is required: a .onnx file, cv or cyra".into());
    }
    let models: Vec<ModelSpec> = args.model.iter().map(|m| ModelSpec::parse(m)).collect::<Result<_, _>>()?;
    let levels = levels(args)?;
    let labels_dir = args.labels.clone().unwrap_or_else(|| scenes_dir.join("labels"));
    let has_labels = labels_dir.join("manifest.json").is_file();
    if args.labels.is_some() && !has_labels {
        return Err(format!("--labels {}: no label manifest (run `htkit label` first)", labels_dir.display()));
    }
    let (manifest, shards) = scene_shards(&scenes_dir)?;
    let runs: Vec<(usize, Option<Noise>)> = (0..models.len()).flat_map(|m| levels.iter().map(move |l| (m, *l))).collect();
    let all = args.agents == "all";
    let progress = crate::progress::Progress::new("eval", "scenes", manifest["inputs"].as_u64().unwrap_or(0), args.quiet);

    // Shards in parallel (each streamed a batch at a time, its scenes in parallel too), merged
    // in shard order: the figures do not depend on the thread count.
    let per_shard: Vec<Result<Vec<RunAcc>, String>> = shards
        .par_iter()
        .map(|file| -> Result<Vec<RunAcc>, String> {
            let path = scenes_dir.join(file);
            if !path.is_file() {
                return Err(format!("{}: scene shard missing", path.display()));
            }
            let labels: HashMap<String, Vec<LabelRow>> = if has_labels {
                let lp = labels_dir.join(label_name(file));
                let rows = read_labels(&lp).map_err(|e| format!("{}: {e}", lp.display()))?;
                let mut m: HashMap<String, Vec<LabelRow>> = HashMap::new();
                for r in rows {
                    m.entry(r.scene_id.clone()).or_default().push(r);
                }
                m
            } else {
                HashMap::new()
            };
            let mut accs: Vec<RunAcc> = (0..runs.len()).map(|_| RunAcc::default()).collect();
            let in_file = |e: String| format!("{}: {e}", path.display());
            // The lane columns straight from their pages when they are laid out as htkit
            // writes them (they are most of the decoding time), else through Arrow with the
            // other columns.
            let mut lane_pages = LanePages::open(&path).map_err(in_file)?;
            let columns = if lane_pages.is_some() { EVAL_INPUT_COLUMNS_BUT_LANES } else { EVAL_INPUT_COLUMNS };
            for b in stream_batches(&path, DECODE_BATCH_ROWS, Some(columns)).map_err(in_file)? {
                let b = b.map_err(in_file)?;
                let lanes = match &mut lane_pages {
                    Some(pages) => pages.next_rows(b.num_rows()).and_then(|rows| lane_inputs_from_pages(&b, rows)),
                    None => batch_to_lane_inputs(&b),
                };
                let decoded = lanes.and_then(|l| Ok(batch_to_scenes(&b)?.into_iter().zip(l).collect::<Vec<_>>()));
                let scenes: Vec<(Scene, LaneInput)> = decoded.map_err(in_file)?;
                for (r, &(m, level)) in runs.iter().enumerate() {
                    let model = &models[m];
                    let evals: Vec<Result<RunAcc, String>> = scenes
                        .par_iter()
                        .map(|(s, lanes)| {
                            PREDICTORS.with(|cell| {
                                let mut map = cell.borrow_mut();
                                if !map.contains_key(&m) {
                                    map.insert(m, model.predictor()?);
                                }
                                let p = map.get_mut(&m).expect("inserted");
                                eval_scene(s, lanes, labels.get(&s.scene_id).map(|v| v.as_slice()), p.as_mut(), level, args.seed, all, r)
                            })
                        })
                        .collect();
                    let acc = &mut accs[r];
                    for e in evals {
                        acc.merge(e?);
                    }
                }
                progress.inc(scenes.len() as u64);
            }
            Ok(accs)
        })
        .collect();
    let mut accs: Vec<RunAcc> = (0..runs.len()).map(|_| RunAcc::default()).collect();
    for shard in per_shard {
        for (acc, part) in accs.iter_mut().zip(shard?) {
            acc.merge(part);
        }
    }
    progress.finish();
    let seconds = start.elapsed().as_secs_f64();
    let results: Vec<RunResult> = runs
        .iter()
        .zip(&accs)
        .map(|(&(m, level), acc)| result(&models[m].name(), level, acc, seconds, runs.len()))
        .collect();
    let model_info: Vec<serde_json::Value> = models
        .iter()
        .map(|m| match m {
            ModelSpec::Onnx(o) => serde_json::json!({"name": m.name(), "file": o.path.display().to_string(), "sha256": o.sha256()}),
            _ => serde_json::json!({"name": m.name(), "builtin": true}),
        })
        .collect();
    let config = serde_json::json!({
        "agents": args.agents,
        "seed": args.seed,
        "threads": threads,
        "levels": levels.iter().map(|l| l.map_or("clean".to_string(), |n| n.label())).collect::<Vec<_>>(),
        "miss_threshold_m": 2.0,
        "top_k": 6,
        "lane_threshold": 0.5,
    });
    let data = serde_json::json!({
        "scenes": scenes_dir.display().to_string(),
        "scenes_manifest_sha256": manifest_hash(&scenes_dir),
        "labels": has_labels.then(|| labels_dir.display().to_string()),
        "labels_manifest_sha256": if has_labels { manifest_hash(&labels_dir) } else { None },
    });
    let rows: Vec<&AgentRow> = accs.iter().flat_map(|a| a.rows.iter()).collect();
    write_outputs(args, &results, &rows, &runs.iter().map(|&(m, l)| (models[m].name(), l)).collect::<Vec<_>>(), config, data, model_info)?;
    Ok(0)
}

fn result(model: &str, level: Option<Noise>, acc: &RunAcc, seconds: f64, runs: usize) -> RunResult {
    let scores: Vec<TrajectoryScore> = acc.rows.iter().map(|r| r.score).collect();
    RunResult {
        model: model.to_string(),
        noise: level,
        scenes: acc.scenes,
        trajectory: trajectory_metrics(&scores),
        left_out_partial_future: acc.partial,
        decision: (!acc.decisions.is_empty()).then(|| decision_metrics(&acc.decisions)),
        lane: Some(acc.lanes.metrics()).filter(|l| l.pairs > 0),
        corrupted_frames: acc.corrupted,
        observed_frames: acc.observed,
        corrupted_share: if acc.observed == 0 { 0.0 } else { acc.corrupted as f64 / acc.observed as f64 },
        seconds: seconds / runs.max(1) as f64,
        inference_seconds: acc.inference,
        scenes_per_second: acc.scenes as f64 * runs as f64 / seconds.max(1e-9),
    }
}

fn write_outputs(
    args: &Args,
    results: &[RunResult],
    rows: &[&AgentRow],
    runs: &[(String, Option<Noise>)],
    config: serde_json::Value,
    data: serde_json::Value,
    models: Vec<serde_json::Value>,
) -> Result<(), String> {
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let report = serde_json::json!({
        "htkit_version": env!("CARGO_PKG_VERSION"),
        "config": config,
        "data": data,
        "models": models,
        "results": results,
    });
    write_atomic(&args.out.join("report.json"), &serde_json::to_vec_pretty(&report).map_err(|e| e.to_string())?)?;
    let header = format!(
        "Agents scored: {} (`--agents {}`); data: {}; seed {}.",
        if args.agents == "all" { "every agent with a full future" } else { "the AGENT of each scene" },
        args.agents,
        report["data"]["scenes"].as_str().unwrap_or("predictions"),
        args.seed
    );
    write_atomic(&args.out.join("report.md"), markdown(results, &header).as_bytes())?;
    if results.iter().any(|r| r.noise.is_some()) {
        write_atomic(&args.out.join("noise.svg"), noise_svg(&increments(results)).as_bytes())?;
    }
    write_agent_rows(&args.out.join("agents.parquet"), rows, runs)?;
    if !args.quiet {
        for r in results {
            let t = &r.trajectory;
            eprintln!(
                "eval {} [{}]: {} agents ({} partial futures left out): K=1 ADE {:.4} FDE {:.4}; K=6 minADE {:.4} minFDE {:.4} MR {:.4} brier {:.4}{}{}",
                r.model,
                r.level(),
                t.agents,
                r.left_out_partial_future,
                t.ade_k1.mean,
                t.fde_k1.mean,
                t.min_ade_k6.mean,
                t.min_fde_k6.mean,
                t.mr_k6.mean,
                t.brier_min_fde_k6.mean,
                r.decision.as_ref().map(|d| format!("; decision acc {:.3} macro F1 {:.3} ({} U left out)", d.accuracy, d.macro_f1, d.left_out_unknown)).unwrap_or_default(),
                r.lane.as_ref().map(|l| format!("; lane F1 {:.3}", l.f1)).unwrap_or_default(),
            );
        }
        eprintln!("report in {}", args.out.display());
    }
    Ok(())
}

fn write_agent_rows(path: &Path, rows: &[&AgentRow], runs: &[(String, Option<Noise>)]) -> Result<(), String> {
    use arrow_array::{ArrayRef, BooleanArray, Float64Array, Int32Array, RecordBatch, StringArray};
    let s = |f: &dyn Fn(&AgentRow) -> String| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(|r| f(r)))) };
    let x = |f: &dyn Fn(&TrajectoryScore) -> f64| -> ArrayRef { Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| f(&r.score)))) };
    let columns: Vec<ArrayRef> = vec![
        s(&|r| r.scene_id.clone()),
        Arc::new(Int32Array::from_iter_values(rows.iter().map(|r| r.agent_index as i32))),
        s(&|r| r.track_id.clone()),
        s(&|r| runs[r.run].0.clone()),
        s(&|r| runs[r.run].1.map_or("clean".to_string(), |n| n.label())),
        x(&|t| t.ade_k1),
        x(&|t| t.fde_k1),
        x(&|t| t.min_ade_k6),
        x(&|t| t.min_fde_k6),
        Arc::new(BooleanArray::from(rows.iter().map(|r| r.score.miss_k6).collect::<Vec<_>>())),
        x(&|t| t.brier_min_fde_k6),
        s(&|r| r.true_class.map_or(String::new(), |m| m.letter().to_string())),
        s(&|r| r.predicted_class.map_or(String::new(), |m| m.letter().to_string())),
    ];
    let schema = crate::shard::schema::eval_agent_schema();
    let batch = RecordBatch::try_new(schema.clone(), columns).map_err(|e| e.to_string())?;
    let props = crate::shard::writer::writer_properties(&schema, crate::shard::schema::EVAL_AGENT_SCHEMA_VERSION, 1, 1 << 20);
    let mut sink = crate::shard::writer::ParquetSink::create(path, schema, props)?;
    sink.write(&batch)?;
    sink.finish()
}

/// `--predictions`: score trajectories a user already has.
fn run_predictions(args: &Args, path: &Path, threads: usize) -> Result<i32, String> {
    use arrow_array::{Float32Array, Int32Array, StringArray};
    use crate::shard::reader::{Nested, column, read_batches};
    let start = Instant::now();
    let err = |e: String| format!("--predictions {}: {e}", path.display());
    // Ground truth from the predictions file when it has gt_future, else from --scenes.
    let mut futures: HashMap<(String, usize), (String, Vec<[f32; 2]>, bool)> = HashMap::new();
    let mut rows = Vec::new();
    let mut partial = 0u64;
    let batches = read_batches(path).map_err(err)?;
    let needs_scenes = batches.iter().any(|b| b.column_by_name("gt_future").is_none());
    if needs_scenes {
        let dir = args.scenes.clone().ok_or_else(|| err("no gt_future column: give --scenes for the ground truth".into()))?;
        let (_, files) = scene_shards(&dir)?;
        for f in files {
            for s in crate::shard::reader::read_scenes(&dir.join(f))? {
                for (i, a) in s.agents.iter().enumerate() {
                    futures.insert((s.scene_id.clone(), i), (a.track_id.clone(), a.future.to_vec(), a.future_valid.iter().all(|&v| v)));
                }
            }
        }
    }
    for b in &batches {
        let ids = column::<StringArray>(b, "scene_id").map_err(err)?;
        let idx = column::<Int32Array>(b, "agent_index").map_err(err)?;
        let traj = Nested::<Float32Array>::new(b, "trajectories", &[HORIZON, 2]).map_err(err)?;
        let prob = Nested::<Float32Array>::new(b, "probabilities", &[]).map_err(err)?;
        let gt = b.column_by_name("gt_future").map(|_| Nested::<Float32Array>::new(b, "gt_future", &[2])).transpose().map_err(err)?;
        for r in 0..b.num_rows() {
            let key = (ids.value(r).to_string(), idx.value(r) as usize);
            let modes: Vec<Vec<[f32; 2]>> = traj
                .row(r)
                .map(|k| (0..HORIZON).map(|t| [traj.values.value(traj.base(k) + 2 * t), traj.values.value(traj.base(k) + 2 * t + 1)]).collect())
                .collect();
            let p: Vec<f32> = prob.row(r).map(|k| prob.values.value(prob.base(k))).collect();
            if modes.is_empty() || modes.len() != p.len() {
                return Err(err(format!("row {r}: {} trajectories and {} probabilities", modes.len(), p.len())));
            }
            let (track, future, full) = match &gt {
                Some(g) => {
                    let f: Vec<[f32; 2]> = g.row(r).map(|k| [g.values.value(g.base(k)), g.values.value(g.base(k) + 1)]).collect();
                    let full = f.len() == HORIZON;
                    (String::new(), f, full)
                }
                None => futures.get(&key).cloned().ok_or_else(|| err(format!("scene {} agent {} is not in --scenes", key.0, key.1)))?,
            };
            if !full {
                partial += 1;
                continue;
            }
            let score = score_trajectory(&modes, &p, &future, 6, 2.0);
            rows.push(AgentRow { scene_id: key.0, agent_index: key.1, track_id: track, run: 0, score, true_class: None, predicted_class: None });
        }
    }
    let acc = RunAcc { rows, partial, scenes: 0, ..RunAcc::default() };
    let seconds = start.elapsed().as_secs_f64();
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let results = vec![result(&name, None, &acc, seconds, 1)];
    let refs: Vec<&AgentRow> = acc.rows.iter().collect();
    let config = serde_json::json!({"agents": "as given", "threads": threads, "miss_threshold_m": 2.0, "top_k": 6});
    let data = serde_json::json!({
        "predictions": path.display().to_string(),
        "predictions_sha256": batch::sha256_file(path).ok(),
        "scenes": args.scenes.as_ref().map(|d| d.display().to_string()),
        "scenes_manifest_sha256": args.scenes.as_ref().and_then(|d| manifest_hash(d)),
    });
    write_outputs(args, &results, &refs, &[(name.clone(), None)], config, data, vec![serde_json::json!({"name": name, "predictions": true})])?;
    Ok(0)
}
