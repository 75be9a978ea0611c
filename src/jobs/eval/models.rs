//! Models scored on scene shards (`--model`): the runs (model × noise level × seed) planned,
//! the shards streamed and scored in parallel with their labels (a part of them with
//! `--partition`), and the report or the part written; with `--submission`, the model's clean
//! run also becomes the challenge file ([`super::submission`]).

use rayon::prelude::*;
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use super::report::{self, header, manifest_hash, prepare_out};
use super::request::{LabelsSource, ModelsRequest, NoisePlan, ReportTarget};
use super::submission::{self as challenge, Recorder};
use crate::config::EvalConfig;
use crate::error::{Context, Error, Result};
use crate::eval::noise::Noise;
use crate::eval::scoring::{AgentSelection, RunAcc, RunSpec, score_scene};
use crate::jobs::label::ShardReport as LabelShardReport;
use crate::jobs::progress::Progress;
use crate::jobs::shard_run::{ProgressSpec, ShardWork, Shards, run_shards};
use crate::label::AgentLabel;
use crate::predict::{LaneInput, ModelSpec, Predictor};
use crate::scene::Scene;
use crate::shard::digest::digest_in_report;
use crate::shard::eval_part::{self, EvalIdentity, RunKey, ShardAccs};
use crate::shard::eval_report::{DataKey, ModelRecord, ModelsConfig, ScenesData};
use crate::shard::labels::read_labels;
use crate::shard::manifest::{LabelManifest, SceneManifest};
use crate::shard::reader::{DECODE_BATCH_ROWS, label_name, report_name, stream_shard};
use crate::shard::scenes::{EVAL_INPUT_COLUMNS, batch_to_lane_inputs, batch_to_scenes};
use crate::util::partition::Partition;

/// The columns the challenge metrics read beside [`EVAL_INPUT_COLUMNS`] (docs/reference.md §7.6).
pub(super) const CHALLENGE_TRUTH_COLUMNS: [&str; 5] =
    ["agent_heading", "agent_velocity", "agent_role", "agent_difficulty", "agent_box_size"];

thread_local! {
    /// One predictor per (worker thread, model): ONNX sessions are not shared across threads.
    static PREDICTORS: RefCell<HashMap<usize, Box<dyn Predictor>>> = RefCell::new(HashMap::new());
}

/// One run of a job: (model index, noise level, seed).
type Run = (usize, Option<Noise>, u64);

/// Scores the models of `req` and writes the report (or, with a partition, the part).
pub(super) fn run(req: &ModelsRequest, target: &ReportTarget, threads: usize, cfg: &EvalConfig) -> Result<()> {
    let start = Instant::now();
    // The scenes' time base first: the models are checked against it.
    let manifest = SceneManifest::read(&req.scenes)?;
    let time_base = manifest.data.time_base;
    let models: Vec<ModelSpec> =
        req.models.iter().map(|m| ModelSpec::parse_for(m, &time_base, Some(manifest.data.dataset), req.device)).collect::<Result<_>>()?;
    let labels_dir = scored_labels(&req.labels, &req.scenes, &manifest)?;
    let recorder = match &req.submission {
        Some(t) => Some(challenge::prepare(t, &manifest)?),
        None => {
            refuse_without_futures(&req.scenes, &manifest)?;
            None
        }
    };
    prepare_out(&target.dir)?;
    if req.partition != Partition::WHOLE {
        eval_part::remove_part(&target.dir, req.partition)?;
    }
    let files = manifest.files();
    let runs = plan_runs(&req.noise, models.len());
    let work = EvalWork {
        scenes_dir: &req.scenes,
        agents: req.agents,
        skip_parked: req.skip_parked,
        manifest: &manifest,
        files: &files,
        labels_dir: labels_dir.as_deref(),
        models: &models,
        runs: &runs,
        cfg,
        submission: recorder.as_ref(),
    };
    // One scene scored by one model at one level is one unit of work: with a sweep, the units
    // per second are what the machine does (scenes per second would read runs times slower).
    let (unit, units_per_input) = if runs.len() > 1 { ("scene runs", runs.len() as u64) } else { ("scenes", 1) };
    let spec = ProgressSpec { label: "eval", unit, units_per_input, quiet: target.quiet };
    // Merged in shard order: the figures depend neither on the thread count nor on the partitions.
    let per_shard: ShardAccs = run_shards(&work, req.partition, spec)?.reports.into_iter().collect();
    if req.submission.is_none() && req.partition == Partition::WHOLE {
        refuse_if_none_scored(&req.scenes, &per_shard)?;
    }
    let identity = identity(req, &work, cfg);
    if let (Some(t), Some(rec)) = (&req.submission, recorder) {
        challenge::write(t, rec, time_base.future_steps, target.quiet)?;
    }
    let seconds = start.elapsed().as_secs_f64();
    if req.partition == Partition::WHOLE {
        return report::finish(&target.dir, target.quiet, &identity, per_shard, seconds, threads);
    }
    write_part(target, req.partition, &identity, &per_shard, files.len(), (threads, seconds))
}

/// Writes part `p` of a partitioned run (its shards of `shards` in all) and says what is next.
fn write_part(
    target: &ReportTarget,
    p: Partition,
    id: &EvalIdentity,
    per_shard: &ShardAccs,
    shards: usize,
    (threads, seconds): (usize, f64),
) -> Result<()> {
    eval_part::write_part(&target.dir, p, id, per_shard, threads, seconds)?;
    if !target.quiet {
        let out = target.dir.display();
        eprintln!(
            "eval part {}/{}: {} of {shards} shards scored, {seconds:.2} s -> {out}; when every part is done: htkit merge {out}",
            p.index,
            p.count,
            per_shard.len(),
        );
    }
    Ok(())
}

/// The label output whose labels are scored, if any: `--labels` must be one, the default
/// `<scenes>/labels` is used when it is there; either must have been made from these scenes.
fn scored_labels(labels: &LabelsSource, scenes: &Path, manifest: &SceneManifest) -> Result<Option<std::path::PathBuf>> {
    let dir = labels.dir();
    let there = dir.join("manifest.json").is_file();
    if let (LabelsSource::Given(_), false) = (labels, there) {
        return Err(Error::usage(format!("--labels {}: no label manifest (run `htkit label` first)", dir.display())));
    }
    if !there {
        return Ok(None);
    }
    check_labels_match_scenes(dir, scenes, manifest)?;
    Ok(Some(dir.to_path_buf()))
}

/// Refuses, before any scoring, scene shards without futures (a test split) when no
/// submission is asked for: nothing would be scored. The first shard is looked at (one split
/// per output: a test split has no future anywhere); the run checks the rest.
fn refuse_without_futures(dir: &Path, manifest: &SceneManifest) -> Result<()> {
    let Some(first) = manifest.shards.iter().find(|s| s.inputs > 0 && dir.join(&s.file).is_file()) else { return Ok(()) };
    let (mut scenes, mut with_future) = (0usize, 0usize);
    for b in stream_shard(dir, &first.file, DECODE_BATCH_ROWS, Some(&["has_future"]))? {
        let b = b?;
        // Shards of an older htkit may lack the column: then the run says it at the end.
        let Some(col) = b.column_by_name("has_future").and_then(|c| c.as_any().downcast_ref::<arrow_array::BooleanArray>()) else {
            return Ok(());
        };
        scenes += b.num_rows();
        with_future += col.true_count();
    }
    if scenes > 0 && with_future == 0 {
        return Err(nothing_to_score(dir, &format!("no scene of its first shard {} ({scenes} scenes) has a future", first.file)));
    }
    Ok(())
}

/// The error of a run with nothing to score: a test split without `--submission`.
/// A whole run that scored no agent (the first shard had futures, none of the others did) is
/// refused as [`refuse_without_futures`] refuses a split without any.
fn refuse_if_none_scored(scenes_dir: &Path, per_shard: &ShardAccs) -> Result<()> {
    let scored: usize = per_shard.iter().flat_map(|(_, accs)| accs.iter()).map(|a| a.rows.len()).sum();
    let scenes: usize = per_shard.iter().filter_map(|(_, accs)| accs.first()).map(|a| a.scenes).sum();
    if scored == 0 && scenes > 0 {
        return Err(nothing_to_score(scenes_dir, &format!("none of its {scenes} scenes has an agent with a full future")));
    }
    Ok(())
}

fn nothing_to_score(dir: &Path, what: &str) -> Error {
    Error::usage(format!(
        "--scenes {}: {what}: a test split? Nothing to score; to forecast it give --submission <file> (the challenge's file: AV2 a .parquet, WOMD a .tar.gz; its scores come from the challenge server)",
        dir.display()
    ))
}

/// The runs of a job: each model's clean run once, each noise level once per seed.
fn plan_runs(noise: &NoisePlan, models: usize) -> Vec<Run> {
    (0..models)
        .flat_map(|m| {
            noise.levels.iter().flat_map(move |&l| {
                let draws = if l.is_some() { noise.seeds } else { 1 };
                (0..draws).map(move |i| (m, l, noise.seed.wrapping_add(i)))
            })
        })
        .collect()
}

/// Scoring the shards of a preprocess output as shard work: nothing is resumed (an eval is
/// redone whole, or by partition); each shard's report is one accumulator per run.
struct EvalWork<'a> {
    scenes_dir: &'a Path,
    /// Which agents are scored, and whether parked ones count in the decision metrics.
    agents: AgentSelection,
    skip_parked: bool,
    manifest: &'a SceneManifest,
    files: &'a [String],
    /// The label output, when the decisions are scored.
    labels_dir: Option<&'a Path>,
    models: &'a [ModelSpec],
    runs: &'a [Run],
    cfg: &'a EvalConfig,
    /// `--submission`: where run 0 (the model's clean run) leaves each scene's forecast.
    submission: Option<&'a Recorder>,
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
        for b in stream_shard(dir, file, DECODE_BATCH_ROWS, Some(&self.columns()))? {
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
    /// The scene columns read: the model inputs and the ground truth, and where the dataset's
    /// scenes carry the detail columns the challenge metrics' truth too (headings, velocities,
    /// roles, boxes).
    fn columns(&self) -> Vec<&'static str> {
        let mut c = EVAL_INPUT_COLUMNS.to_vec();
        if self.manifest.data.dataset.has_scene_details() {
            c.extend(CHALLENGE_TRUTH_COLUMNS);
        }
        c
    }

    /// Run `r` on a batch of scenes, in parallel, one predictor per (worker thread, model).
    fn score_batch(&self, r: usize, scenes: &[(Scene, LaneInput)], labels: &HashMap<String, Vec<AgentLabel>>) -> Vec<Result<RunAcc>> {
        let (m, noise, seed) = self.runs[r];
        let model = &self.models[m];
        let spec = RunSpec { run: r, noise, seed, agents: self.agents, skip_parked: self.skip_parked, cfg: self.cfg };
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
                        Some(sink) => challenge::score_and_record(s, lanes, labels, p.as_mut(), spec, sink),
                        None => score_scene(s, lanes, labels, p.as_mut(), spec),
                    }
                })
            })
            .collect()
    }
}

/// What the job is (report.json's config, data and models; the runs; the header): the same in
/// every part of a partitioned job.
fn identity(req: &ModelsRequest, work: &EvalWork, cfg: &EvalConfig) -> EvalIdentity {
    let (manifest, labels) = (work.manifest, work.labels_dir);
    let scenes = req.scenes.display().to_string();
    let data = ScenesData {
        key: DataKey {
            dataset: manifest.data.dataset,
            time_base: manifest.data.time_base,
            scenes_identity_sha256: manifest.identity_sha256(),
            labels_identity_sha256: labels.and_then(|d| LabelManifest::read(d).ok()).map(|m| m.identity_sha256()),
        },
        scenes: scenes.clone(),
        scenes_manifest_sha256: manifest_hash(&req.scenes),
        labels: labels.map(|d| d.display().to_string()),
        labels_manifest_sha256: labels.and_then(manifest_hash),
    };
    let config = ModelsConfig {
        agents: req.agents,
        seed: req.noise.seed,
        seeds: req.noise.seeds,
        skip_parked: req.skip_parked,
        levels: report::level_labels(&req.noise.levels),
        miss_threshold_m: cfg.miss_threshold,
        top_k: cfg.top_k,
        lane_threshold: cfg.lane_threshold,
    };
    let seeds = req.noise.seeds;
    let runs = work
        .runs
        .iter()
        .map(|&(m, level, seed)| RunKey {
            model: work.models[m].name(),
            noise: level,
            seed: (level.is_some() && seeds > 1).then_some(seed),
        })
        .collect();
    EvalIdentity {
        config,
        data,
        models: work.models.iter().map(model_record).collect(),
        runs,
        header: header(req.agents, manifest.data.dataset.has_scene_details(), &scenes, req.noise.seed),
        eval_config: cfg.clone(),
        shards: work.files.len(),
    }
}

/// A model as report.json lists it.
fn model_record(m: &ModelSpec) -> ModelRecord {
    match m {
        ModelSpec::Onnx(o) => {
            ModelRecord::Onnx { name: m.name(), file: o.path.display().to_string(), sha256: o.sha256(), device: o.device.name() }
        }
        _ => ModelRecord::Builtin { name: m.name(), builtin: true },
    }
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

/// The labels of a scene shard, by scene id, after checking that they were made from that
/// shard as it is now (its digest): a scene shard made again is not joined with stale labels.
fn labels_for_shard(labels_dir: &Path, scenes_dir: &Path, scene_file: &str) -> Result<HashMap<String, Vec<AgentLabel>>> {
    let file = label_name(scene_file);
    let report_path = labels_dir.join(report_name(&file));
    let report: LabelShardReport = crate::util::fs::read_json_as(&report_path).map_err(|_| {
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
