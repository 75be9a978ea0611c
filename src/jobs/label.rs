//! The label job: maneuver and lane-decision labels for every agent of every scene shard
//! (docs/reference.md §4), one label shard per scene shard, resumable and partitionable; and `--explain`.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::progress::Progress;
use super::shard_run::{ProgressSpec, ShardWork, Shards, run_shards, write_run_files};
use super::{Partition, finished_report};
use crate::config::{Config, LabelConfig};
use crate::error::{Context, Error, Result};
use crate::label::{Maneuver, label_scene};
use crate::rejection::{RejectKind, Rejection};
use crate::scene::Scene;
use crate::shard::digest::{ShardDigest, digest_in_report};
use crate::shard::labels::{LabelRow, check_label_values, labels_to_batch};
use crate::shard::manifest::{DataInfo, LabelManifest, LabelShardEntry, MANIFEST, OutputKind, RunIdentity, SceneManifest};
use crate::shard::reader::{DECODE_BATCH_ROWS, label_name, report_name as shard_report_name, stream_shard};
use crate::shard::scenes::{LABEL_INPUT_COLUMNS, batch_to_scenes, find_scene};
use crate::shard::schema::{LABEL_SCHEMA_VERSION, label_schema};
use crate::shard::writer::{ParquetSink, data_metadata, writer_properties};
use crate::util::fs::{create_dir, pretty_json, write_atomic};
use crate::util::num::measured;

/// What a label run is asked to do (the `htkit label` arguments).
#[derive(Debug, Clone)]
pub struct LabelJob {
    /// Output directory of preprocess.
    pub scenes: PathBuf,
    /// Label output directory (default `<scenes>/labels`).
    pub out: Option<PathBuf>,
    pub partition: Partition,
    /// Worker threads (0: one per core).
    pub threads: usize,
    pub quiet: bool,
}

impl LabelJob {
    /// The label output directory (default <scenes>/labels).
    pub fn output_dir(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| self.scenes.join("labels"))
    }
}

/// Label counts of one city (or of all).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct LabelStats {
    pub scenes: usize,
    pub agents: usize,
    /// Agents per class, S N D F I U.
    pub classes: BTreeMap<String, usize>,
    /// Parked agents (S, still over the whole 5 s), counted apart too.
    #[serde(default)]
    pub parked: usize,
    /// Agents per deciding rule (label::Rule names).
    #[serde(default)]
    pub rules: BTreeMap<String, usize>,
    pub lane_positive: u64,
    pub lane_negative: u64,
    /// What cleaning found (docs/reference.md §4.1, §6.2).
    #[serde(default)]
    pub cleaning: CleaningCounts,
}

/// What cleaning found on the tracks of a run, in all or per city: frames dropped (repeats,
/// jumps), frames discounted at track ends, and where the dataset gives its own velocity, the
/// steps where that column disagrees with the robust speed by more than
/// `label.velocity_fault_speed` and the steps it says still while the positions move.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct CleaningCounts {
    /// Frames dropped as a repeated position of a moving object.
    pub repeated_frames: u64,
    /// Frames dropped as a physically impossible jump.
    pub jump_frames: u64,
    /// Observed steps within label.track_end_seconds of a track's first or last observation:
    /// kept, but their speed is the one fitted just inside (AV2).
    pub track_end_frames: u64,
    /// Agents whose track carries the dataset's velocity column (AV2).
    pub agents_with_velocity: u64,
    /// Velocity column off the robust speed at the track's first observed step ...
    pub velocity_first_row: u64,
    /// ... at its last (agents) ...
    pub velocity_last_row: u64,
    /// ... at other steps, below it (a lag: pulling away) ...
    pub velocity_low_steps: u64,
    /// ... at other steps, above it (a spike).
    pub velocity_high_steps: u64,
    /// Steps still by the velocity column while the positions move (a standing object whose
    /// position wanders or jumps), and the agents with any.
    pub standing_jump_steps: u64,
    pub standing_jump_agents: u64,
}

impl CleaningCounts {
    fn add(&mut self, m: &crate::label::Measurements) {
        let t = &m.track;
        self.repeated_frames += m.cleaned_repeated as u64;
        self.jump_frames += m.cleaned_jumps as u64;
        self.track_end_frames += t.end_frames as u64;
        self.agents_with_velocity += t.has_velocity as u64;
        self.velocity_first_row += t.velocity_first_row as u64;
        self.velocity_last_row += t.velocity_last_row as u64;
        self.velocity_low_steps += t.velocity_low as u64;
        self.velocity_high_steps += t.velocity_high as u64;
        self.standing_jump_steps += t.standing_jumps as u64;
        self.standing_jump_agents += (t.standing_jumps > 0) as u64;
    }

    fn merge(&mut self, o: &CleaningCounts) {
        self.repeated_frames += o.repeated_frames;
        self.jump_frames += o.jump_frames;
        self.track_end_frames += o.track_end_frames;
        self.agents_with_velocity += o.agents_with_velocity;
        self.velocity_first_row += o.velocity_first_row;
        self.velocity_last_row += o.velocity_last_row;
        self.velocity_low_steps += o.velocity_low_steps;
        self.velocity_high_steps += o.velocity_high_steps;
        self.standing_jump_steps += o.standing_jump_steps;
        self.standing_jump_agents += o.standing_jump_agents;
    }
}

impl LabelStats {
    fn add_scene(&mut self, rows: &[LabelRow]) {
        self.scenes += 1;
        for r in rows {
            self.agents += 1;
            *self.classes.entry(r.label.maneuver.letter().to_string()).or_insert(0) += 1;
            self.parked += r.label.parked() as usize;
            *self.rules.entry(r.label.rule.name().to_string()).or_insert(0) += 1;
            self.cleaning.add(&r.label.measured);
            if r.label.maneuver != Maneuver::Unknown {
                self.lane_positive += r.label.lane_positive.len() as u64;
                self.lane_negative += (r.num_vectors - r.label.lane_positive.len()) as u64;
            }
        }
    }

    fn merge(&mut self, o: &LabelStats) {
        self.scenes += o.scenes;
        self.agents += o.agents;
        for (k, v) in &o.classes {
            *self.classes.entry(k.clone()).or_insert(0) += v;
        }
        self.parked += o.parked;
        for (k, v) in &o.rules {
            *self.rules.entry(k.clone()).or_insert(0) += v;
        }
        self.lane_positive += o.lane_positive;
        self.lane_negative += o.lane_negative;
        self.cleaning.merge(&o.cleaning);
    }

    fn count(&self, m: Maneuver) -> usize {
        self.classes.get(m.letter()).copied().unwrap_or(0)
    }

    /// The summary view: counts, shares and the lane-pair balance.
    pub fn report(&self) -> ClassReport {
        let judged = self.agents - self.count(Maneuver::Unknown);
        let yields = self.count(Maneuver::Stop) + self.count(Maneuver::Nudge) + self.count(Maneuver::Decelerate);
        let share = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        ClassReport {
            agents: self.agents,
            cleaning: self.cleaning,
            class_shares_of_judged: Maneuver::JUDGED.iter().map(|m| (m.letter(), share(self.count(*m), judged))).collect(),
            classes: Maneuver::ALL.iter().map(|m| (m.letter(), self.count(*m))).collect(),
            lane_pairs_negative: self.lane_negative,
            lane_pairs_positive: self.lane_positive,
            negatives_per_positive: if self.lane_positive == 0 { 0.0 } else { self.lane_negative as f64 / self.lane_positive as f64 },
            parked: self.parked,
            rules: crate::label::Rule::ALL.iter().map(|r| (r.name(), self.rules.get(r.name()).copied().unwrap_or(0))).collect(),
            scenes: self.scenes,
            unknown_share: share(self.count(Maneuver::Unknown), self.agents),
            yield_share_of_judged: share(yields, judged),
            yield_share_of_judged_without_parked: share(yields - self.parked, judged - self.parked),
        }
    }
}

/// The label counts of a run, of all cities or one, as `summary.json` gives them. (Fields are
/// in alphabetical order, the order of the JSON keys.)
#[derive(Debug, Clone, Serialize)]
pub struct ClassReport {
    pub agents: usize,
    /// What cleaning found.
    pub cleaning: CleaningCounts,
    /// Share of each judged class (S N D F I) among the judged (not U) agents.
    pub class_shares_of_judged: BTreeMap<&'static str, f64>,
    /// Agents per class letter.
    pub classes: BTreeMap<&'static str, usize>,
    pub lane_pairs_negative: u64,
    pub lane_pairs_positive: u64,
    pub negatives_per_positive: f64,
    /// Parked agents (S, flagged): still over the whole 5 s.
    pub parked: usize,
    /// How many agents each rule decided (every rule, in priority order of label::Rule; the
    /// keys sort alphabetically in the JSON).
    pub rules: BTreeMap<&'static str, usize>,
    pub scenes: usize,
    /// Share of U among all agents.
    pub unknown_share: f64,
    /// Share of S, N and D among the judged (not U) agents.
    pub yield_share_of_judged: f64,
    /// The same with parked agents left out of both counts.
    pub yield_share_of_judged_without_parked: f64,
}

/// `summary.json` of a label run (keys in alphabetical order, as written).
#[derive(Debug, Clone, Serialize)]
pub struct LabelSummary {
    pub all: ClassReport,
    /// The `[label]` thresholds used (keys in name order, as written).
    #[serde(serialize_with = "crate::util::fs::in_key_order")]
    pub label_config: LabelConfig,
    pub partition: String,
    pub per_city: BTreeMap<String, ClassReport>,
    pub rejected: usize,
    /// Scenes labelled by this process per second, start-up included.
    pub scenes_per_second: f64,
    pub seconds: f64,
    pub shards_done: usize,
    pub shards_labelled_during_preprocess: usize,
    pub shards_skipped_as_finished: usize,
    pub threads: usize,
}

/// What a finished label shard records (`labels-NNNNN.report.json`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct ShardReport {
    pub shard: String,
    pub per_city: BTreeMap<String, LabelStats>,
    pub rejections: Vec<Rejection>,
    /// Size and CRC-32 of the label shard (none when its scene shard was rejected).
    pub digest: Option<ShardDigest>,
    /// Digest of the scene shard the labels were made from: eval checks the pair.
    pub scene_shard: Option<ShardDigest>,
    /// The identity of the label output that wrote it (its manifest's), checked by every reader.
    #[serde(default)]
    pub run_identity: Option<RunIdentity>,
}

/// The label rows of one scene's agents.
pub(crate) fn label_rows(scene: &Scene, cfg: &Config) -> Vec<LabelRow> {
    label_scene(scene, &cfg.label)
        .into_iter()
        .map(|l| LabelRow {
            scene_id: scene.scene_id.clone(),
            city: scene.city.clone(),
            object_class: scene.agents[l.agent_index].class.code(),
            num_vectors: scene.vectors.len(),
            label: l,
        })
        .collect()
}

/// The label rows and counts of one scene shard, gathered scene by scene in shard order, and
/// written as its label shard. `htkit label` fills it from a scene shard it reads,
/// `htkit preprocess --label` from the scenes it has just built: the files are the same.
pub(crate) struct ShardLabels {
    scene_shard: String,
    rows: Vec<LabelRow>,
    report: ShardReport,
}

impl ShardLabels {
    /// The labels of `scene_shard`, whose file has digest `scene_digest`.
    pub(crate) fn new(scene_shard: &str, scene_digest: Option<ShardDigest>) -> ShardLabels {
        ShardLabels {
            scene_shard: scene_shard.to_string(),
            rows: Vec::new(),
            report: ShardReport { shard: label_name(scene_shard), scene_shard: scene_digest, ..ShardReport::default() },
        }
    }

    /// The labels of `scene_shard` whose digest is not known yet (`preprocess --label` labels
    /// the scenes as it writes them): set by [`ShardLabels::made_from`] before writing.
    pub(crate) fn default_for(scene_shard: &str) -> ShardLabels {
        ShardLabels::new(scene_shard, None)
    }

    pub(crate) fn made_from(mut self, scene_digest: &ShardDigest) -> ShardLabels {
        self.report.scene_shard = Some(scene_digest.clone());
        self
    }

    /// Adds the rows of the shard's next scene.
    pub(crate) fn add(&mut self, scene: &Scene, rows: Vec<LabelRow>) {
        self.report.per_city.entry(scene.city.clone()).or_default().add_scene(&rows);
        self.rows.extend(rows);
    }

    /// Writes `labels-NNNNN.parquet` (one row group: about 17 rows per scene) and its report
    /// into `out`. The Parquet file is renamed into place last: its presence marks the shard
    /// finished.
    /// `data` is the dataset and time base of the scenes, written into the shard's metadata.
    pub(crate) fn write(mut self, out: &Path, cfg: &Config, data: &DataInfo) -> Result<ShardReport> {
        let run = RunIdentity::of_dir(out)?;
        let metadata = data_metadata(data.dataset, &data.time_base).into_iter().chain([run.metadata()]).collect();
        let props = writer_properties(&label_schema(), LABEL_SCHEMA_VERSION, cfg.output.zstd_level, 100_000, metadata);
        self.report.run_identity = Some(run);
        let batch = labels_to_batch(&self.rows);
        check_label_values(&batch, true).context(&self.scene_shard)?;
        let mut sink = ParquetSink::create(&out.join(label_name(&self.scene_shard)), label_schema(), props)?;
        sink.write(&batch)?;
        let closed = sink.close()?;
        self.report.digest = Some(closed.digest.clone());
        write_atomic(&out.join(report_name(&self.scene_shard)), &pretty_json(&self.report)?)?;
        closed.commit()?;
        Ok(self.report)
    }
}

/// Labels one scene shard. A shard that cannot be read is listed (`bad_shard`) and the others
/// go on; a label shard that cannot be written is an error of the run, naming the output (an
/// output's failure is never blamed on its input).
fn run_shard(scenes_dir: &Path, file: &str, out: &Path, cfg: &Config, data: &DataInfo, progress: &Progress) -> Result<ShardReport> {
    let path = scenes_dir.join(file);
    let reject = |e: Error| Rejection::new(path.display().to_string(), RejectKind::BadShard, e.to_string());
    let read = (|| -> Result<ShardLabels, Rejection> {
        if !path.is_file() {
            return Err(reject(Error::data("scene shard missing (preprocess not finished for it?)")));
        }
        let digest = digest_in_report(&scenes_dir.join(shard_report_name(file))).map_err(reject)?;
        let batches = stream_shard(scenes_dir, file, DECODE_BATCH_ROWS, Some(LABEL_INPUT_COLUMNS)).map_err(reject)?;
        let mut labels = ShardLabels::new(file, Some(digest));
        for b in batches {
            let scenes = batch_to_scenes(&b.map_err(reject)?, &data.time_base).map_err(reject)?;
            let labelled: Vec<Vec<LabelRow>> = scenes.par_iter().map(|s| label_rows(s, cfg)).collect();
            for (s, rows) in scenes.iter().zip(labelled) {
                labels.add(s, rows);
            }
            progress.inc(scenes.len() as u64);
        }
        Ok(labels)
    })();
    match read {
        Ok(labels) => labels.write(out, cfg, data),
        Err(r) => Ok(ShardReport { shard: label_name(file), rejections: vec![r], ..ShardReport::default() }),
    }
}

/// `labels-NNNNN.report.json` of a scene shard.
fn report_name(scene_shard: &str) -> String {
    shard_report_name(&label_name(scene_shard))
}

/// The label shards of a scene output's shards, as the shard loop sees them.
pub(crate) struct LabelShardFiles<'a> {
    pub scenes: &'a Path,
    pub out: &'a Path,
    /// The scene shard files, in shard order.
    pub files: &'a [String],
}

impl Shards for LabelShardFiles<'_> {
    type Report = ShardReport;
    fn count(&self) -> usize {
        self.files.len()
    }
    fn name(&self, shard: usize) -> String {
        label_name(&self.files[shard])
    }
    /// A label shard is finished when it is in place and was made from the scene shard as it
    /// is now (a scene shard made again, after a checksum failure, is labelled again).
    fn finished(&self, shard: usize) -> Result<Option<ShardReport>> {
        let file = &self.files[shard];
        let Some(report): Option<ShardReport> = finished_report(self.out, &label_name(file), &report_name(file))? else { return Ok(None) };
        let Ok(scene) = digest_in_report(&self.scenes.join(shard_report_name(file))) else { return Ok(None) };
        Ok((report.scene_shard.as_ref() == Some(&scene)).then_some(report))
    }
}

/// A label run as shard work.
struct LabelWork<'a> {
    files: LabelShardFiles<'a>,
    manifest: &'a SceneManifest,
    cfg: &'a Config,
    /// Shards `preprocess --label` labelled in this process, by scene shard name: done by this
    /// run without labelling them again.
    labelled: &'a BTreeMap<String, ShardReport>,
}

impl Shards for LabelWork<'_> {
    type Report = ShardReport;
    fn count(&self) -> usize {
        self.files.count()
    }
    fn name(&self, shard: usize) -> String {
        self.files.name(shard)
    }
    fn finished(&self, shard: usize) -> Result<Option<ShardReport>> {
        if self.labelled.contains_key(&self.files.files[shard]) {
            return Ok(None);
        }
        self.files.finished(shard)
    }
}

impl ShardWork for LabelWork<'_> {
    fn inputs(&self, shard: usize) -> u64 {
        let file = self.files.files[shard].as_str();
        if self.labelled.contains_key(file) { 0 } else { self.manifest.planned_inputs([file]) }
    }
    fn run(&self, shard: usize, progress: &Progress) -> Result<ShardReport> {
        let file = &self.files.files[shard];
        if let Some(r) = self.labelled.get(file) {
            return Ok(r.clone());
        }
        run_shard(self.files.scenes, file, self.files.out, self.cfg, &self.manifest.data, progress)
    }
}

/// Runs label; returns the exit status (0 every shard labelled, 1 some rejected).
pub fn run(job: &LabelJob, cfg: &Config) -> Result<i32> {
    let pool = super::thread_pool(job.threads)?;
    let threads = pool.current_num_threads();
    pool.install(|| {
        let start = std::time::Instant::now();
        open_output(job, cfg)?;
        run_labels(job, cfg, threads, start, BTreeMap::new())
    })
}

/// Creates the label output directory and its manifest, or checks that the one there holds
/// the same run (thresholds, scene manifest).
pub(crate) fn open_output(args: &LabelJob, cfg: &Config) -> Result<()> {
    let scene_manifest = SceneManifest::read(&args.scenes)?;
    cfg.label.check_time_base(&scene_manifest.data.time_base)?;
    let out = args.output_dir();
    create_dir(&out)?;
    let manifest = LabelManifest {
        kind: OutputKind::Labels,
        htkit_version: env!("CARGO_PKG_VERSION").into(),
        schema: LABEL_SCHEMA_VERSION.into(),
        data: scene_manifest.data.clone(),
        scenes: args.scenes.display().to_string(),
        scenes_identity_sha256: scene_manifest.identity_sha256(),
        label_config: cfg.label.clone(),
        shards: Some(scene_manifest.files().iter().map(|f| LabelShardEntry { file: label_name(f) }).collect()),
    };
    let existing = LabelManifest::read_existing(&out).map_err(|e| match e {
        Error::Data { path, message } => Error::Data { path, message: format!("{message}; use another --out") },
        e => e,
    })?;
    match existing {
        Some(old) => match old.differs_from(&manifest) {
            Some(key) => {
                Err(Error::usage(format!("{} holds a different run ({key} differs); use another --out or remove it", out.display())))
            }
            // The same run over scenes that grew (or an older htkit's manifest without a
            // shard list): the list is the scene manifest's now.
            None if old.shards != manifest.shards => write_atomic(&out.join(MANIFEST), &pretty_json(&manifest)?),
            None => Ok(()),
        },
        None => write_atomic(&out.join(MANIFEST), &pretty_json(&manifest)?),
    }
}

/// Labels the shards of the partition that are not labelled yet, then writes the summary.
/// `labelled` holds the shards this process has labelled already (`preprocess --label`), by
/// scene shard name; they count as done in this run.
pub(crate) fn run_labels(
    args: &LabelJob,
    cfg: &Config,
    threads: usize,
    start: std::time::Instant,
    labelled: BTreeMap<String, ShardReport>,
) -> Result<i32> {
    let scene_manifest = SceneManifest::read(&args.scenes)?;
    let files = scene_manifest.files();
    let out = args.output_dir();
    let work = LabelWork {
        files: LabelShardFiles { scenes: &args.scenes, out: &out, files: &files },
        manifest: &scene_manifest,
        cfg,
        labelled: &labelled,
    };
    // Shards in parallel, each streamed DECODE_BATCH_ROWS scenes at a time; the scenes of a
    // batch are labelled in parallel too.
    let spec = ProgressSpec { label: "label", unit: "scenes", units_per_input: 1, quiet: args.quiet };
    let run = run_shards(&work, args.partition, spec)?;
    let (all, per_city, rejections) = totals(run.reports.values());
    let seconds = start.elapsed().as_secs_f64();
    let labelled_now: usize = run.done_now.iter().flat_map(|i| run.reports[i].per_city.values()).map(|s| s.scenes).sum();
    let during_preprocess = run.done_now.iter().filter(|&&i| labelled.contains_key(&files[i])).count();
    let summary = LabelSummary {
        all: all.report(),
        label_config: cfg.label.clone(),
        partition: format!("{}/{}", args.partition.index, args.partition.count),
        per_city: per_city.iter().map(|(c, s)| (c.clone(), s.report())).collect(),
        rejected: rejections.len(),
        scenes_per_second: labelled_now as f64 / seconds.max(1e-9),
        seconds,
        shards_done: run.done_now.len(),
        shards_labelled_during_preprocess: during_preprocess,
        shards_skipped_as_finished: run.skipped.len(),
        threads,
    };
    let status = write_run_files(&out, args.partition, &rejections, &summary)?;
    let (done_now, skipped) = (run.done_now.len(), run.skipped.len());
    if !args.quiet {
        for r in &rejections {
            eprintln!("rejected: {r}");
        }
        print_stats("all", &all);
        // Per city where scenes have one (a dataset without cities has only the "all" line).
        for (c, s) in per_city.iter().filter(|(c, _)| !c.is_empty()) {
            print_stats(c, s);
        }
        eprintln!(
            "label [{}/{}]: {} shards done ({} already finished), {} rejected, {:.2} s, {:.0} scenes/s -> {}",
            args.partition.index,
            args.partition.count,
            done_now,
            skipped,
            rejections.len(),
            seconds,
            labelled_now as f64 / seconds.max(1e-9),
            out.display()
        );
    }
    Ok(status)
}

/// The counts of all cities and of each, and the rejections, of label shard reports (in the
/// order given: shard order).
pub(crate) fn totals<'a>(reports: impl Iterator<Item = &'a ShardReport>) -> (LabelStats, BTreeMap<String, LabelStats>, Vec<Rejection>) {
    let mut all = LabelStats::default();
    let mut per_city: BTreeMap<String, LabelStats> = BTreeMap::new();
    let mut rejections = Vec::new();
    for r in reports {
        for (city, s) in &r.per_city {
            all.merge(s);
            per_city.entry(city.clone()).or_default().merge(s);
        }
        rejections.extend(r.rejections.iter().cloned());
    }
    (all, per_city, rejections)
}

pub(crate) fn print_stats(name: &str, s: &LabelStats) {
    let r = s.report();
    let classes: Vec<String> = Maneuver::ALL.iter().map(|m| format!("{} {}", m.letter(), s.count(*m))).collect();
    eprintln!(
        "{name:>4}: {} scenes, {} agents: {} (S includes {} parked); yield {:.1}% of judged ({:.1}% without parked), U {:.1}%; lane pairs 1:{:.0} positive:negative",
        s.scenes,
        s.agents,
        classes.join(", "),
        s.parked,
        100.0 * r.yield_share_of_judged,
        100.0 * r.yield_share_of_judged_without_parked,
        100.0 * r.unknown_share,
        r.negatives_per_positive,
    );
    let c = &s.cleaning;
    if name == "all" {
        let rules: Vec<String> =
            crate::label::Rule::ALL.iter().map(|x| format!("{} {}", x.name(), s.rules.get(x.name()).copied().unwrap_or(0))).collect();
        eprintln!("{name:>4}: decided by rule: {}", rules.join(", "));
        let velocity = if c.agents_with_velocity == 0 {
            String::new()
        } else {
            format!(
                "; velocity column ({} agents) off the robust speed by > label.velocity_fault_speed at {} first and {} last rows, {} steps low, {} high; still by it while the positions move: {} steps of {} agents",
                c.agents_with_velocity,
                c.velocity_first_row,
                c.velocity_last_row,
                c.velocity_low_steps,
                c.velocity_high_steps,
                c.standing_jump_steps,
                c.standing_jump_agents
            )
        };
        eprintln!(
            "{name:>4}: cleaning: {} repeated and {} jump frames dropped, {} frames at track ends discounted{velocity}",
            c.repeated_frames, c.jump_frames, c.track_end_frames
        );
    }
}

/// `--explain`: prints, for each agent of one scene, the cleaned quantities behind its label,
/// the rule that decided it and why each rule of higher priority did not.
pub fn explain(scenes: &Path, scene_id: &str, cfg: &Config) -> Result<i32> {
    let scene = find_scene(scenes, scene_id)?;
    let rows = label_rows(&scene, cfg);
    let mut out = String::new();
    writeln!(
        out,
        "scene {} ({}), {} agents, {} lane vectors, timestamps {:.2}..{:.2} s",
        scene.scene_id,
        scene.city,
        scene.agents.len(),
        scene.vectors.len(),
        scene.timestamps.first().copied().unwrap_or(0.0),
        scene.timestamps.last().copied().unwrap_or(0.0)
    )
    .ok();
    for r in &rows {
        let m = &r.label.measured;
        let leader = match &m.leader {
            Some((id, gap)) => {
                let j = scene.agents.iter().position(|a| &a.track_id == id).map_or("?".to_string(), |j| j.to_string());
                format!("#{j} at {gap:.1} m")
            }
            None => "none".to_string(),
        };
        let driven = crate::label::runs::of(&scene, m, &cfg.label);
        writeln!(
            out,
            "\n#{} {} {} -> {} ({}){}",
            r.label.agent_index,
            r.label.track_id,
            scene.agents[r.label.agent_index].class.name(),
            r.label.maneuver.letter(),
            r.label.rule.name(),
            if r.label.parked() { ", parked" } else { "" }
        )
        .ok();
        writeln!(
            out,
            "   cleaned: {} history + {} future frames kept, {} repeated and {} jump frames dropped; robust v0 {}, min future {} m/s",
            m.valid_history,
            m.valid_future,
            m.cleaned_repeated,
            m.cleaned_jumps,
            measured(m.speed_t0, 2),
            measured(m.min_future_speed, 2)
        )
        .ok();
        let tf = &m.track;
        if tf.end_frames > 0 || tf.has_velocity {
            writeln!(
                out,
                "   track ends: {} steps do not measure speed; velocity column off the robust speed by > {} m/s at {} first / {} last row, {} steps low, {} high; still by it while the positions move: {} steps",
                tf.end_frames,
                cfg.label.velocity_fault_speed,
                tf.velocity_first_row,
                tf.velocity_last_row,
                tf.velocity_low,
                tf.velocity_high,
                tf.standing_jumps
            )
            .ok();
        }
        // A terminal wraps by itself: plain spaces.
        let plain = |s: String| s.replace('\u{a0}', " ");
        writeln!(out, "   lanes driven: {}", plain(driven.describe_driven())).ok();
        if let Some(b) = driven.describe_brief() {
            writeln!(out, "   brief nearest-lane flickers, not driven: {}", plain(b)).ok();
        }
        writeln!(out, "   leader {leader} (share {:.2}); {} lane-decision positives", m.follow_share, r.label.lane_positive.len()).ok();
        for line in crate::label::reasons(m, &cfg.label, &scene.time_base) {
            writeln!(out, "   {line}").ok();
        }
    }
    // A reader that stops early (`| head`) is not an error.
    match std::io::Write::write_all(&mut std::io::stdout().lock(), out.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => return Err(Error::io("write", Path::new("<stdout>"), e)),
        _ => {}
    }
    Ok(0)
}
