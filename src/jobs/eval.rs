//! The eval job: streams scene shards and their labels, runs each model (× noise level) on
//! every scene in parallel, and writes the report (docs/reference.md §5); or scores a predictions file.

use rayon::prelude::*;
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use super::Partition;
use super::label::ShardReport as LabelShardReport;
use super::progress::Progress;
use super::shard_run::{ProgressSpec, ShardWork, Shards, run_shards};
use crate::config::EvalConfig;
use crate::dataset::ChallengeFormat;
use crate::error::{Context, Error, Result};
use crate::eval::metrics::score_trajectory;
use crate::eval::noise::{self, Noise};
use crate::eval::report::{self, RunResult, markdown};
use crate::eval::scoring::{AgentRow, AgentSelection, RunAcc, RunSpec, score_scene};
use crate::label::AgentLabel;
use crate::maneuver::Maneuver;
use crate::predict::{Device, LaneInput, ModelInput, ModelSpec, Prediction, Predictor};
use crate::render::Format;
use crate::render::figures::{self, NoisePoint};
use crate::scene::Scene;
use crate::shard::digest::digest_in_report;
use crate::shard::eval_part::{self, EvalIdentity, RunKey, ShardAccs};
use crate::shard::eval_rows::write_agent_rows;
use crate::shard::labels::read_labels;
use crate::shard::manifest::{LabelManifest, SceneManifest};
use crate::shard::predictions::PredictionsFile;
use crate::shard::reader::{DECODE_BATCH_ROWS, label_name, report_name, stream_shard};
use crate::shard::scenes::{EVAL_INPUT_COLUMNS, batch_to_lane_inputs, batch_to_scenes, read_scenes};
use crate::shard::submission::{self, Expected, PredictionsFormat, ScenarioForecast};
use crate::util::fs::{create_dir, pretty_json, read_json, write_atomic};
use crate::util::hash::{sha256_file, sha256_hex};

/// What an eval run is asked to do (the `htkit eval` arguments).
#[derive(Debug, Clone)]
pub struct EvalJob {
    pub scenes: Option<PathBuf>,
    pub labels: Option<PathBuf>,
    /// model.onnx files, `cv` or `cyra`.
    pub models: Vec<String>,
    pub predictions: Option<PathBuf>,
    pub agents: AgentSelection,
    pub noise: Option<Noise>,
    /// `--sweep` values, e.g. `po=0.01,0.03`.
    pub sweep: Vec<String>,
    pub seed: u64,
    /// Draws of each noise level: seeds `seed`, `seed + 1`, … (at least 1).
    pub seeds: u64,
    /// Leave parked agents out of the decision and lane metrics.
    pub skip_parked: bool,
    pub out: PathBuf,
    /// `--partition i/n`: score the shards i, i+n, … and write a part for `htkit merge`.
    pub partition: Partition,
    pub threads: usize,
    pub quiet: bool,
    /// Where ONNX models run (`--device`).
    pub device: Device,
    /// `--submission <file>`: the AV2 challenge Parquet of the (one) model's clean predictions.
    pub submission: Option<PathBuf>,
}

impl EvalJob {
    fn agents_arg(&self) -> &'static str {
        match self.agents {
            AgentSelection::Target => "target",
            AgentSelection::Scored => "scored",
            AgentSelection::All => "all",
        }
    }
}

thread_local! {
    /// One predictor per (worker thread, model): ONNX sessions are not shared across threads.
    static PREDICTORS: RefCell<HashMap<usize, Box<dyn Predictor>>> = RefCell::new(HashMap::new());
}

/// Runs eval; returns the exit status (0).
pub fn run(args: &EvalJob, cfg: &EvalConfig) -> Result<i32> {
    let pool = super::thread_pool(args.threads)?;
    let threads = pool.current_num_threads();
    pool.install(|| {
        if let Some(p) = &args.predictions {
            if args.partition != Partition::WHOLE {
                return Err(Error::usage("--partition splits the scoring of --scenes shards; a --predictions file is scored whole"));
            }
            if args.submission.is_some() {
                return Err(Error::usage(
                    "--submission writes a model's predictions (--model); --predictions scores a file that is already written",
                ));
            }
            return run_predictions(args, p, threads, cfg);
        }
        run_models(args, threads, cfg)
    })
}

fn levels(args: &EvalJob) -> Result<Vec<Option<Noise>>> {
    let mut levels = vec![None];
    if let Some(n) = args.noise {
        if !args.sweep.is_empty() {
            return Err(Error::usage("--noise and --sweep do not go together"));
        }
        levels = vec![Some(n)];
    }
    for s in &args.sweep {
        levels.extend(noise::parse_sweep(s).map_err(|e| Error::usage(format!("--sweep {e}")))?.into_iter().map(Some));
    }
    Ok(levels)
}

fn manifest_hash(dir: &Path) -> Option<String> {
    std::fs::read(dir.join("manifest.json")).ok().map(|b| sha256_hex(&b))
}

/// One run of a job: (model index, noise level, seed).
type Run = (usize, Option<Noise>, u64);

/// The runs of a job: each model's clean run once, each noise level once per seed.
fn plan_runs(args: &EvalJob, models: usize, levels: &[Option<Noise>]) -> Vec<Run> {
    let seeds = args.seeds;
    (0..models)
        .flat_map(|m| {
            levels.iter().flat_map(move |&l| {
                let draws = if l.is_some() { seeds } else { 1 };
                (0..draws).map(move |i| (m, l, args.seed.wrapping_add(i)))
            })
        })
        .collect()
}

/// Scoring the shards of a preprocess output as shard work: nothing is resumed (an eval is
/// redone whole, or by partition); each shard's report is one accumulator per run.
struct EvalWork<'a> {
    scenes_dir: &'a Path,
    manifest: &'a SceneManifest,
    files: &'a [String],
    /// The label output, when the decisions are scored.
    labels_dir: Option<&'a Path>,
    models: &'a [ModelSpec],
    runs: &'a [Run],
    args: &'a EvalJob,
    cfg: &'a EvalConfig,
    /// `--submission`: where run 0 (the model's clean run) leaves each scene's forecast.
    submission: Option<&'a Mutex<Vec<Recorded>>>,
}

impl Shards for EvalWork<'_> {
    type Report = Vec<RunAcc>;
    fn count(&self) -> usize {
        self.files.len()
    }
    fn name(&self, shard: usize) -> String {
        self.files[shard].clone()
    }
    fn finished(&self, _: usize) -> Result<Option<Vec<RunAcc>>> {
        Ok(None)
    }
}

impl ShardWork for EvalWork<'_> {
    fn inputs(&self, shard: usize) -> u64 {
        self.manifest.planned_inputs([self.files[shard].as_str()])
    }

    /// The shard streamed a batch at a time, its scenes scored in parallel: the lane columns
    /// straight into model inputs, the rest into scenes without lanes.
    fn run(&self, shard: usize, progress: &Progress) -> Result<Vec<RunAcc>> {
        let (file, dir, time_base) = (&self.files[shard], self.scenes_dir, &self.manifest.data.time_base);
        let path = dir.join(file);
        let labels = match self.labels_dir {
            Some(l) => labels_for_shard(l, dir, file)?,
            None => HashMap::new(),
        };
        let mut accs: Vec<RunAcc> = (0..self.runs.len()).map(|_| RunAcc::default()).collect();
        for b in stream_shard(dir, file, DECODE_BATCH_ROWS, Some(EVAL_INPUT_COLUMNS))? {
            let b = b?;
            let decoded = batch_to_lane_inputs(&b).and_then(|l| Ok(batch_to_scenes(&b, time_base)?.into_iter().zip(l).collect::<Vec<_>>()));
            let scenes: Vec<(Scene, LaneInput)> = decoded.in_file(&path)?;
            for (r, acc) in accs.iter_mut().enumerate() {
                for e in self.score_batch(r, &scenes, &labels) {
                    acc.merge(e?);
                }
            }
            progress.inc((scenes.len() * self.runs.len()) as u64);
        }
        Ok(accs)
    }
}

impl EvalWork<'_> {
    /// Run `r` on a batch of scenes, in parallel, one predictor per (worker thread, model).
    fn score_batch(&self, r: usize, scenes: &[(Scene, LaneInput)], labels: &HashMap<String, Vec<AgentLabel>>) -> Vec<Result<RunAcc>> {
        let (m, noise, seed) = self.runs[r];
        let (args, model) = (self.args, &self.models[m]);
        let spec = RunSpec { run: r, noise, seed, agents: args.agents, skip_parked: args.skip_parked, cfg: self.cfg };
        scenes
            .par_iter()
            .map(|(s, lanes)| {
                PREDICTORS.with(|cell| {
                    let mut map = cell.borrow_mut();
                    if let std::collections::hash_map::Entry::Vacant(e) = map.entry(m) {
                        e.insert(model.predictor()?);
                    }
                    let p = map.get_mut(&m).expect("inserted");
                    let labels = labels.get(&s.scene_id).map(|v| v.as_slice());
                    match self.submission.filter(|_| r == 0) {
                        Some(sink) => score_and_record(s, lanes, labels, p.as_mut(), spec, sink),
                        None => score_scene(s, lanes, labels, p.as_mut(), spec),
                    }
                })
            })
            .collect()
    }
}

fn run_models(args: &EvalJob, threads: usize, cfg: &EvalConfig) -> Result<i32> {
    let start = Instant::now();
    let scenes_dir = args.scenes.clone().ok_or_else(|| Error::usage("--scenes is required (or --predictions)"))?;
    if args.models.is_empty() {
        return Err(Error::usage("--model is required: a .onnx file, cv or cyra"));
    }
    // The scenes' time base first: the models are checked against it.
    let manifest = SceneManifest::read(&scenes_dir)?;
    let (shards, time_base) = (manifest.files(), manifest.data.time_base);
    let dataset = manifest.data.dataset;
    let models: Vec<ModelSpec> =
        args.models.iter().map(|m| ModelSpec::parse_for(m, &time_base, Some(dataset), args.device)).collect::<Result<_>>()?;
    let levels = levels(args)?;
    let labels_dir = args.labels.clone().unwrap_or_else(|| scenes_dir.join("labels"));
    let has_labels = labels_dir.join("manifest.json").is_file();
    if args.labels.is_some() && !has_labels {
        return Err(Error::usage(format!("--labels {}: no label manifest (run `htkit label` first)", labels_dir.display())));
    }
    if has_labels {
        check_labels_match_scenes(&labels_dir, &scenes_dir, &manifest)?;
    }
    if args.seeds == 0 {
        return Err(Error::usage("--seeds must be at least 1"));
    }
    if let Some(path) = &args.submission {
        check_submission_request(args, &manifest, path)?;
    }
    prepare_out(&args.out)?;
    if args.partition != Partition::WHOLE {
        eval_part::remove_part(&args.out, args.partition)?;
    }
    let runs = plan_runs(args, models.len(), &levels);
    let recorded = args.submission.as_ref().map(|_| Mutex::new(Vec::new()));
    let work = EvalWork {
        scenes_dir: &scenes_dir,
        manifest: &manifest,
        files: &shards,
        labels_dir: has_labels.then_some(labels_dir.as_path()),
        models: &models,
        runs: &runs,
        args,
        cfg,
        submission: recorded.as_ref(),
    };
    // One scene scored by one model at one level is one unit of work: with a sweep, the units
    // per second are what the machine does (scenes per second would read runs times slower).
    let (unit, units_per_input) = if runs.len() > 1 { ("scene runs", runs.len() as u64) } else { ("scenes", 1) };
    let spec = ProgressSpec { label: "eval", unit, units_per_input, quiet: args.quiet };
    // Merged in shard order: the figures depend neither on the thread count nor on the partitions.
    let per_shard: ShardAccs = run_shards(&work, args.partition, spec)?.reports.into_iter().collect();
    let identity = eval_identity(args, cfg, &work, &levels);
    if let (Some(path), Some(rec)) = (&args.submission, recorded) {
        let rec = rec.into_inner().map_err(|_| Error::data("a worker panicked while recording the submission"))?;
        write_submission(path, rec, time_base.future_steps, args.quiet)?;
    }
    let seconds = start.elapsed().as_secs_f64();
    if args.partition != Partition::WHOLE {
        eval_part::write_part(&args.out, args.partition, &identity, &per_shard, threads, seconds)?;
        if !args.quiet {
            eprintln!(
                "eval part {}/{}: {} of {} shards scored, {:.2} s -> {}; when every part is done: htkit merge {}",
                args.partition.index,
                args.partition.count,
                per_shard.len(),
                shards.len(),
                seconds,
                args.out.display(),
                args.out.display()
            );
        }
        return Ok(0);
    }
    finish(&args.out, args.quiet, &identity, per_shard, seconds, threads)?;
    Ok(0)
}

/// What the job is (report.json's config, data and models; the runs; the header): the same
/// in every part of a partitioned job.
fn eval_identity(args: &EvalJob, cfg: &EvalConfig, work: &EvalWork, levels: &[Option<Noise>]) -> EvalIdentity {
    let (models, manifest, scenes_dir) = (work.models, work.manifest, work.scenes_dir);
    let model_info: Vec<serde_json::Value> = models
        .iter()
        .map(|m| match m {
            ModelSpec::Onnx(o) => {
                serde_json::json!({"name": m.name(), "file": o.path.display().to_string(), "sha256": o.sha256(), "device": o.device.name()})
            }
            _ => serde_json::json!({"name": m.name(), "builtin": true}),
        })
        .collect();
    let config = serde_json::json!({
        "agents": args.agents_arg(),
        "seed": args.seed,
        "seeds": args.seeds,
        "skip_parked": args.skip_parked,
        "levels": levels.iter().map(|l| l.map_or("clean".to_string(), |n| n.label())).collect::<Vec<_>>(),
        "miss_threshold_m": cfg.miss_threshold,
        "top_k": cfg.top_k,
        "lane_threshold": cfg.lane_threshold,
    });
    let data = serde_json::json!({
        "dataset": manifest.data.dataset,
        "time_base": manifest.data.time_base,
        "scenes": scenes_dir.display().to_string(),
        "scenes_manifest_sha256": manifest_hash(scenes_dir),
        "scenes_identity_sha256": manifest.identity_sha256(),
        "labels": work.labels_dir.map(|d| d.display().to_string()),
        "labels_manifest_sha256": work.labels_dir.and_then(manifest_hash),
        "labels_identity_sha256": work.labels_dir.and_then(|d| LabelManifest::read(d).ok()).map(|m| m.identity_sha256()),
    });
    let seeds = args.seeds;
    EvalIdentity {
        config,
        data,
        models: model_info,
        runs: work
            .runs
            .iter()
            .map(|&(m, level, seed)| RunKey { model: models[m].name(), noise: level, seed: (level.is_some() && seeds > 1).then_some(seed) })
            .collect(),
        header: header(args, &scenes_dir.display().to_string()),
        eval_config: cfg.clone(),
        shards: work.files.len(),
    }
}

/// The report of scored shards: the accumulators merged in shard order, the figures, the
/// files. A whole run ends here, and so does `htkit merge` of the parts of a partitioned run,
/// from the same accumulators: the same figures to the last bit.
pub(crate) fn finish(out: &Path, quiet: bool, id: &EvalIdentity, mut per_shard: ShardAccs, seconds: f64, threads: usize) -> Result<()> {
    per_shard.sort_by_key(|(i, _)| *i);
    let mut accs: Vec<RunAcc> = (0..id.runs.len()).map(|_| RunAcc::default()).collect();
    for (_, shard) in per_shard {
        for (acc, part) in accs.iter_mut().zip(shard) {
            acc.merge(part);
        }
    }
    let results: Vec<RunResult> = id
        .runs
        .iter()
        .zip(&accs)
        .map(|(k, acc)| {
            let mut r = acc.result(&k.model, k.noise, seconds, id.runs.len());
            r.seed = k.seed;
            r
        })
        .collect();
    let mut config = id.config.clone();
    config["threads"] = threads.into();
    let rows: Vec<&AgentRow> = accs.iter().flat_map(|a| a.rows.iter()).collect();
    write_outputs(out, quiet, &id.header, &id.eval_config, &results, &rows, config, id.data.clone(), id.models.clone())
}

/// The line under report.md's title: which agents, which data, which seed.
fn header(args: &EvalJob, data: &str) -> String {
    format!(
        "Agents scored: {} (`--agents {}`); data: {}; seed {}.",
        match args.agents {
            AgentSelection::All => "every agent with a full future",
            AgentSelection::Target => "the AGENT (AV2: the focal track) of each scene",
            AgentSelection::Scored => "the focal and the scored tracks of each scene (AV2's object_category 3 and 2; AV1: the AGENT)",
        },
        args.agents_arg(),
        data,
        args.seed
    )
}

#[allow(clippy::too_many_arguments)]
fn write_outputs(
    out: &Path,
    quiet: bool,
    header: &str,
    cfg: &EvalConfig,
    results: &[RunResult],
    rows: &[&AgentRow],
    config: serde_json::Value,
    data: serde_json::Value,
    models: Vec<serde_json::Value>,
) -> Result<()> {
    // `--out` was made and probed by prepare_out. Everything else first, report.json last: a
    // run that fails on the way leaves no report.json, the file that says a report is complete.
    write_agent_rows(&out.join("agents.parquet"), rows, results)?;
    if results.iter().any(|r| r.noise.is_some()) {
        let svg = figures::noise_figure(&noise_series(results));
        super::show::write_picture(&out.join("noise.png"), svg.clone(), Format::Png)?;
        write_atomic(&out.join("noise.svg"), svg.as_bytes())?;
    }
    // The maneuver confusion matrix of each model on clean inputs.
    let judged: Vec<&str> = Maneuver::JUDGED.iter().map(|m| m.letter()).collect();
    for r in results.iter().filter(|r| r.noise.is_none()) {
        let Some(d) = &r.decision else { continue };
        let name: String = r.model.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '-' { c } else { '_' }).collect();
        let svg = figures::confusion_figure(
            &format!("Maneuver decisions of {} (clean inputs)", r.model),
            &judged,
            &Maneuver::LETTERS,
            &d.confusion,
        );
        super::show::write_picture(&out.join(format!("confusion-{name}.png")), svg.clone(), Format::Png)?;
        write_atomic(&out.join(format!("confusion-{name}.svg")), svg.as_bytes())?;
    }
    let report = serde_json::json!({
        "htkit_version": env!("CARGO_PKG_VERSION"),
        "config": config,
        "data": data,
        "models": models,
        "results": results,
    });
    write_atomic(&out.join("report.md"), markdown(results, header, cfg).as_bytes())?;
    write_atomic(&out.join("report.json"), &pretty_json(&report)?)?;
    if !quiet {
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
                r.decision
                    .as_ref()
                    .map(|d| format!("; decision acc {:.3} macro F1 {:.3} ({} U left out)", d.accuracy, d.macro_f1, d.left_out_unknown))
                    .unwrap_or_default(),
                r.lane.as_ref().map(|l| format!("; lane F1 {:.3}", l.f1)).unwrap_or_default(),
            );
        }
        eprintln!("report in {}", out.display());
    }
    Ok(())
}

/// The ground truth of `--scenes` by (scene id, agent index): track id, future positions, and
/// whether the future is complete.
type KnownFutures = HashMap<(String, usize), (String, Vec<[f32; 2]>, bool)>;

/// Every agent's future in the preprocess output `dir`, and its future steps.
fn known_futures(dir: &Path) -> Result<(KnownFutures, usize)> {
    let manifest = SceneManifest::read(dir)?;
    let mut futures: KnownFutures = HashMap::new();
    for f in manifest.files() {
        for s in read_scenes(dir, &f, &manifest.data.time_base)? {
            for (i, a) in s.agents.iter().enumerate() {
                futures.insert((s.scene_id.clone(), i), (a.track_id.clone(), a.future.to_vec(), a.future_valid.iter().all(|&v| v)));
            }
        }
    }
    Ok((futures, manifest.data.time_base.future_steps))
}

/// Labels made from other scenes (another split, an older preprocess) would be joined on
/// scene ids that do not match, and the decision tables would silently shrink: refused.
fn check_labels_match_scenes(labels_dir: &Path, scenes_dir: &Path, scene_manifest: &SceneManifest) -> Result<()> {
    let labels = LabelManifest::read(labels_dir)?;
    let want = scene_manifest.identity_sha256();
    if labels.scenes_identity_sha256 == want {
        return Ok(());
    }
    Err(Error::usage(format!(
        "--labels {}: made from other scenes than --scenes {} (its scenes' identity hash is {}, theirs is {want}); label these scenes with `htkit label --scenes {}`",
        labels_dir.display(),
        scenes_dir.display(),
        labels.scenes_identity_sha256,
        scenes_dir.display()
    )))
}

/// Creates `--out` and checks it takes files before any scoring; a report left there by an
/// earlier run (and a partial file of a killed one) is removed first, so a run that fails
/// leaves no complete-looking report.
fn prepare_out(out: &Path) -> Result<()> {
    create_dir(out)?;
    let probe = out.join(".htkit-write-test");
    std::fs::write(&probe, b"").map_err(|e| Error::io("write to", out, e))?;
    let _ = std::fs::remove_file(&probe);
    for p in earlier_report_files(out)? {
        std::fs::remove_file(&p).map_err(|e| Error::io("remove", &p, e))?;
    }
    Ok(())
}

/// The files of an earlier report in `out`: report.json and .md, the agent rows (and a partial
/// file of a killed run), and the figures (noise.*, confusion-*.*), which a new run that draws
/// other figures (other models, no noise) would otherwise leave beside its report.
fn earlier_report_files(out: &Path) -> Result<Vec<std::path::PathBuf>> {
    let fixed = ["report.json", "report.md", "agents.parquet", "agents.parquet.partial"];
    let mut found: Vec<std::path::PathBuf> = fixed.iter().map(|n| out.join(n)).filter(|p| p.exists()).collect();
    for e in std::fs::read_dir(out).map_err(|e| Error::io("list", out, e))? {
        let e = e.map_err(|e| Error::io("list", out, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let figure = (name.starts_with("noise.") || name.starts_with("confusion-"))
            && (name.ends_with(".png") || name.ends_with(".svg") || name.ends_with(".partial"));
        if figure && e.path().is_file() {
            found.push(e.path());
        }
    }
    found.sort();
    Ok(found)
}

/// `--predictions`: score trajectories a user already has.
fn run_predictions(args: &EvalJob, path: &Path, threads: usize, cfg: &EvalConfig) -> Result<i32> {
    if submission::detect_format(path)? == PredictionsFormat::Av2Submission {
        return run_submission_file(args, path, threads, cfg);
    }
    let start = Instant::now();
    prepare_out(&args.out)?;
    let file = PredictionsFile::open(path)?;
    if !file.has_gt_future() && args.scenes.is_none() {
        return Err(file.error("no gt_future column: give --scenes for the ground truth".into()));
    }
    // With --scenes, every (scene, agent) must be one of theirs, gt_future given or not, and
    // the horizon is their time base's; without, the length of the first row's gt_future.
    let known = match &args.scenes {
        Some(dir) => Some(known_futures(dir)?),
        None => None,
    };
    let (horizon, horizon_source) = match &known {
        Some((_, h)) => (*h, "the future steps of --scenes"),
        None => (file.first_gt_future_len()?.unwrap_or(0), "the length of the file's first gt_future"),
    };
    let (mut rows, mut partial) = (Vec::new(), 0u64);
    for p in file.rows(horizon, horizon_source)? {
        let known = known.as_ref().map(|(k, _)| k.get(&(p.scene_id.clone(), p.agent_index)));
        if let Some(None) = known {
            return Err(file.error(format!("row {}: scene {} agent {} is not in --scenes", p.row, p.scene_id, p.agent_index)));
        }
        let known = known.flatten();
        let (track, future, full) = match p.gt_future {
            Some(f) => (known.map(|k| k.0.clone()).unwrap_or_default(), f, true),
            None => known
                .cloned()
                .ok_or_else(|| file.error(format!("row {}: scene {} agent {} is not in --scenes", p.row, p.scene_id, p.agent_index)))?,
        };
        if !full {
            partial += 1;
            continue;
        }
        let score = score_trajectory(&p.modes, &p.probabilities, &future, cfg.top_k, cfg.miss_threshold);
        rows.push(AgentRow {
            scene_id: p.scene_id,
            agent_index: p.agent_index,
            track_id: track,
            run: 0,
            score,
            true_class: None,
            predicted_class: None,
        });
    }
    let acc = RunAcc { rows, partial, scenes: 0, ..RunAcc::default() };
    let config = serde_json::json!({"agents": "as given", "threads": threads, "miss_threshold_m": cfg.miss_threshold, "top_k": cfg.top_k});
    let data = serde_json::json!({
        "predictions": path.display().to_string(),
        "predictions_sha256": sha256_file(path).ok(),
        "scenes": args.scenes.as_ref().map(|d| d.display().to_string()),
        "scenes_manifest_sha256": args.scenes.as_ref().and_then(|d| manifest_hash(d)),
    });
    let shown = args.scenes.as_ref().map_or("predictions".to_string(), |d| d.display().to_string());
    write_predictions_report(args, cfg, path, start, &acc, (config, data), &shown, serde_json::json!({"predictions": true}))
}

/// The report of a predictions file scored: one run named after the file; `shown` is the data
/// named in the report's first line, `model` the file's entry in report.json (its name added).
#[allow(clippy::too_many_arguments)]
fn write_predictions_report(
    args: &EvalJob,
    cfg: &EvalConfig,
    path: &Path,
    start: Instant,
    acc: &RunAcc,
    (config, data): (serde_json::Value, serde_json::Value),
    shown: &str,
    mut model: serde_json::Value,
) -> Result<i32> {
    let seconds = start.elapsed().as_secs_f64();
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let results = vec![acc.result(&name, None, seconds, 1)];
    let refs: Vec<&AgentRow> = acc.rows.iter().collect();
    model["name"] = serde_json::Value::String(name);
    write_outputs(&args.out, args.quiet, &header(args, shown), cfg, &results, &refs, config, data, vec![model])?;
    Ok(0)
}

/// The labels of a scene shard, by scene id, after checking that they were made from that
/// shard as it is now (its digest): a scene shard made again is not joined with stale labels.
fn labels_for_shard(labels_dir: &Path, scenes_dir: &Path, scene_file: &str) -> Result<HashMap<String, Vec<AgentLabel>>> {
    let file = label_name(scene_file);
    let report_path = labels_dir.join(report_name(&file));
    let report: LabelShardReport =
        read_json(&report_path).and_then(|v| serde_json::from_value(v).map_err(|e| Error::data(e.to_string()))).map_err(|_| {
            Error::usage(format!(
                "--labels {}: no {file} (label shard of {scene_file}); run `htkit label --scenes {}` to label the shards added since",
                labels_dir.display(),
                scenes_dir.display()
            ))
        })?;
    let scene = digest_in_report(&scenes_dir.join(report_name(scene_file)))?;
    if report.scene_shard.as_ref() != Some(&scene) {
        return Err(Error::usage(format!(
            "--labels {}: {file} was made from another {scene_file} than the one in {} now; run `htkit label --scenes {}` again",
            labels_dir.display(),
            scenes_dir.display(),
            scenes_dir.display()
        )));
    }
    let mut m: HashMap<String, Vec<AgentLabel>> = HashMap::new();
    for r in read_labels(labels_dir, &file)? {
        m.entry(r.scene_id).or_default().push(r.label);
    }
    Ok(m)
}

/// A curve per (model, noise kind): the K=6 minFDE increment against p, from p = 0 (the clean run).
fn noise_series(results: &[RunResult]) -> Vec<(String, Vec<NoisePoint>)> {
    let mut out: Vec<(String, Vec<NoisePoint>)> = Vec::new();
    let levels = report::noise_levels(results);
    let mut models: Vec<&str> = results.iter().map(|r| r.model.as_str()).collect();
    models.dedup();
    for model in models {
        let Some(base) = results.iter().find(|r| r.model == model && r.noise.is_none()) else { continue };
        let b = base.trajectory.min_fde_k6.mean;
        for kind in [noise::NoiseKind::Po, noise::NoiseKind::Pn] {
            let mut pts = vec![NoisePoint { p: 0.0, increment: 0.0, ratio: 0.0, lowest: 0.0, highest: 0.0 }];
            for l in levels.iter().filter(|l| l.model == model && l.noise.kind == kind) {
                let d: Vec<f64> = l.draws.iter().map(|r| r.trajectory.min_fde_k6.mean - b).collect();
                let (_, lowest, highest) = report::spread_of(&d);
                let increment = d.iter().sum::<f64>() / d.len() as f64;
                pts.push(NoisePoint { p: l.noise.p, increment, ratio: if b > 0.0 { increment / b } else { 0.0 }, lowest, highest });
            }
            if pts.len() > 1 {
                pts.sort_by(|a, b| a.p.total_cmp(&b.p));
                out.push((format!("{model} {}", kind.name()), pts));
            }
        }
    }
    out
}

// ---- AV2 challenge submissions (docs/reference.md §6.3): `--submission` writes one from the
// model's clean run, `--predictions` reads one back and scores it as the model was scored.

/// One scene's forecast as run 0 made it: what the submission must hold for the scene, the
/// forecast, and the model's number of modes (more than 6 are cut to 6).
type Recorded = (Expected, ScenarioForecast, usize);

/// A predictor that keeps a copy of each prediction it makes, for the submission file.
struct Recording<'a> {
    inner: &'a mut dyn Predictor,
    last: Option<Prediction>,
}

impl Predictor for Recording<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn predict(&mut self, input: &ModelInput) -> Result<Prediction> {
        let p = self.inner.predict(input)?;
        self.last = Some(p.clone());
        Ok(p)
    }
}

/// [`score_scene`], the prediction also turned into the scene's submission forecast (scored
/// agents or not: a test-split scene has no future but is forecast all the same).
fn score_and_record(
    scene: &Scene,
    lanes: &LaneInput,
    labels: Option<&[AgentLabel]>,
    predictor: &mut dyn Predictor,
    spec: RunSpec,
    sink: &Mutex<Vec<Recorded>>,
) -> Result<RunAcc> {
    let mut rec = Recording { inner: predictor, last: None };
    let acc = score_scene(scene, lanes, labels, &mut rec, spec)?;
    let pred = rec.last.ok_or_else(|| Error::scene(&scene.scene_id, "no prediction to write to the submission"))?;
    let expected = submission::expected(scene, |a| spec.agents.selects(scene, a));
    let forecast = submission::scenario_forecast(scene, &pred, &expected);
    sink.lock().map_err(|_| Error::data("a worker panicked while recording the submission"))?.push((expected, forecast, pred.num_modes));
    Ok(acc)
}

/// `--submission` is refused before anything is scored where it cannot be written: more than
/// one model, `--agents all`, a partition, shards that are not AV2's 60-step horizon, a folder
/// that does not exist. Otherwise an earlier file at the path is removed.
fn check_submission_request(args: &EvalJob, manifest: &SceneManifest, path: &Path) -> Result<()> {
    let arg = format!("--submission {}", path.display());
    if args.models.len() != 1 {
        return Err(Error::usage(format!("{arg}: one file is one model's predictions; give one --model, not {}", args.models.len())));
    }
    if args.agents == AgentSelection::All {
        return Err(Error::usage(format!(
            "{arg}: the challenge forecasts the focal track (--agents target, the single-agent challenge) or the focal and the scored tracks (--agents scored, the multi-agent one), not --agents all"
        )));
    }
    if args.partition != Partition::WHOLE {
        return Err(Error::usage(format!("{arg}: a submission holds every scenario; it is not written by a --partition")));
    }
    let (dataset, steps) = (manifest.data.dataset, manifest.data.time_base.future_steps);
    if !ChallengeFormat::Av2Parquet.takes(dataset, steps) {
        let (kind, challenge) = ChallengeFormat::Av2Parquet.dataset();
        return Err(Error::usage(format!(
            "{arg}: the AV2 challenge's format needs {kind} shards ({} future steps); --scenes are {dataset} ({steps} future steps)",
            challenge.horizon
        )));
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !parent.is_dir() {
        return Err(Error::usage(format!("{arg}: no folder {}", parent.display())));
    }
    // As with the report: a file an earlier run left there goes now, so a run that fails on
    // the way (a model error, a refused file) leaves no submission that looks like its own.
    for p in [path.to_path_buf(), crate::util::fs::partial_path(path)] {
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| Error::io("remove", &p, e))?;
        }
    }
    Ok(())
}

/// Checks the recorded forecasts (in scenario id order) against the scenes and writes them;
/// a refused file leaves nothing at `path`.
fn write_submission(path: &Path, mut rec: Vec<Recorded>, horizon: usize, quiet: bool) -> Result<()> {
    let arg = format!("--submission {}", path.display());
    rec.sort_by(|a, b| a.0.scenario_id.cmp(&b.0.scenario_id));
    let most_modes = rec.iter().map(|r| r.2).max().unwrap_or(0);
    let (expected, forecasts): (Vec<Expected>, Vec<ScenarioForecast>) = rec.into_iter().map(|(e, f, _)| (e, f)).unzip();
    let rows = submission::write(path, &forecasts, &expected, horizon).context(&arg)?;
    if !quiet {
        if most_modes > submission::MAX_MODES {
            eprintln!(
                "submission: the model gives up to {most_modes} modes; the {} most probable worlds (mean mode probability over a scenario's forecast tracks) are kept, renormalised",
                submission::MAX_MODES
            );
        }
        let tracks: usize = forecasts.iter().map(|f| f.tracks.len()).sum();
        eprintln!("submission: {} scenarios, {tracks} tracks, {rows} rows -> {}", forecasts.len(), path.display());
    }
    Ok(())
}

/// A scene as a submission is scored against it: its frame and the required tracks (scene
/// order) with their futures.
struct SubmissionTruth {
    expected: Expected,
    frame: crate::util::geometry::SceneFrame,
    /// (agent index, future, whether all of it is observed) of each required track.
    agents: Vec<(usize, Vec<[f32; 2]>, bool)>,
}

/// Every scene of the preprocess output `dir`, in shard order, reduced to what scoring a
/// submission needs.
fn submission_truths(dir: &Path, manifest: &SceneManifest, agents: AgentSelection) -> Result<Vec<SubmissionTruth>> {
    let mut out = Vec::new();
    for file in manifest.files() {
        for b in stream_shard(dir, &file, DECODE_BATCH_ROWS, Some(EVAL_INPUT_COLUMNS))? {
            for s in batch_to_scenes(&b?, &manifest.data.time_base).in_file(&dir.join(&file))? {
                let expected = submission::expected(&s, |a| agents.selects(&s, a));
                let agents = (0..s.agents.len())
                    .filter(|&a| a == 0 || agents.selects(&s, a))
                    .map(|a| (a, s.agents[a].future.clone(), s.agents[a].future_valid.iter().all(|&v| v)))
                    .collect();
                out.push(SubmissionTruth { expected, frame: s.frame, agents });
            }
        }
    }
    Ok(out)
}

/// `--predictions` given an AV2 challenge submission: checked against the scenes of `--scenes`
/// (every defect named, nothing scored if there is one), converted to the scene frame, and
/// scored by §5.3 with the scenario's probabilities for every track.
fn run_submission_file(args: &EvalJob, path: &Path, threads: usize, cfg: &EvalConfig) -> Result<i32> {
    let start = Instant::now();
    let arg = format!("--predictions {}", path.display());
    let Some(dir) = &args.scenes else {
        return Err(Error::usage(format!(
            "{arg} is an AV2 challenge submission: give --scenes, the scene shards of its scenarios (their frames and ground truth)"
        )));
    };
    if args.agents == AgentSelection::All {
        return Err(Error::usage(format!(
            "{arg}: a submission forecasts the focal track (--agents target) or the focal and the scored tracks (--agents scored), not --agents all"
        )));
    }
    prepare_out(&args.out)?;
    let manifest = SceneManifest::read(dir)?;
    let (dataset, horizon) = (manifest.data.dataset, manifest.data.time_base.future_steps);
    if dataset.challenge().map(|c| c.format) != Some(ChallengeFormat::Av2Parquet) {
        return Err(Error::usage(format!("{arg} is an AV2 challenge submission; --scenes {} are {dataset} shards", dir.display())));
    }
    let truths = submission_truths(dir, &manifest, args.agents)?;
    let expected: Vec<Expected> = truths.iter().map(|t| t.expected.clone()).collect();
    let (forecasts, mut defects) = submission::read(path)?;
    defects.extend(submission::check(&forecasts, &expected, horizon));
    if !defects.is_empty() {
        return Err(Error::Context {
            context: arg,
            source: Box::new(Error::data(format!("not scored: {}", submission::defects_message(&defects)))),
        });
    }
    let by_id: HashMap<&str, &ScenarioForecast> = forecasts.iter().map(|f| (f.scenario_id.as_str(), f)).collect();
    let (mut rows, mut partial, mut not_required) = (Vec::new(), 0u64, 0usize);
    for t in &truths {
        let f = by_id[t.expected.scenario_id.as_str()];
        let tracks: HashMap<&str, &submission::TrackForecast> = f.tracks.iter().map(|x| (x.track_id.as_str(), x)).collect();
        not_required += f.tracks.len() - t.expected.required.len();
        let probabilities: Vec<f32> = f.probabilities.iter().map(|&p| p as f32).collect();
        for ((a, future, full), track_id) in t.agents.iter().zip(&t.expected.required) {
            if !full {
                partial += 1;
                continue;
            }
            let to_scene = |p: &[f64; 2]| {
                let q = t.frame.to_scene(*p);
                [q[0] as f32, q[1] as f32]
            };
            let modes: Vec<Vec<[f32; 2]>> = tracks[track_id.as_str()].modes.iter().map(|m| m.iter().map(to_scene).collect()).collect();
            let score = score_trajectory(&modes, &probabilities, future, cfg.top_k, cfg.miss_threshold);
            rows.push(AgentRow {
                scene_id: t.expected.scene_id.clone(),
                agent_index: *a,
                track_id: track_id.clone(),
                run: 0,
                score,
                true_class: None,
                predicted_class: None,
            });
        }
    }
    let acc = RunAcc { rows, partial, scenes: truths.len(), ..RunAcc::default() };
    let config = serde_json::json!({
        "agents": args.agents_arg(),
        "threads": threads,
        "miss_threshold_m": cfg.miss_threshold,
        "top_k": cfg.top_k,
    });
    let data = serde_json::json!({
        "predictions": path.display().to_string(),
        "predictions_format": "av2_submission",
        "predictions_sha256": sha256_file(path).ok(),
        "scenarios": forecasts.len(),
        "tracks_not_scored": not_required,
        "dataset": manifest.data.dataset,
        "time_base": manifest.data.time_base,
        "scenes": dir.display().to_string(),
        "scenes_manifest_sha256": manifest_hash(dir),
        "scenes_identity_sha256": manifest.identity_sha256(),
    });
    if !args.quiet && not_required > 0 {
        eprintln!(
            "eval: {not_required} forecast tracks of the submission are not selected by --agents {} and not scored",
            args.agents_arg()
        );
    }
    write_predictions_report(
        args,
        cfg,
        path,
        start,
        &acc,
        (config, data),
        &dir.display().to_string(),
        serde_json::json!({"predictions": true, "format": "av2_submission"}),
    )
}
