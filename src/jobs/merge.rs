//! The merge job: after a run split over `--partition i/n` (a Slurm array, a Kubernetes
//! Indexed Job), one `htkit merge <dir>` writes what a single run would have written.
//!
//! - a preprocess or label output: `summary.json` and `rejections.tsv` of all shards, rebuilt
//!   from the shards' own reports (the counts and the rejection list of a single run, in the
//!   same order; the part summaries only give the timings);
//! - an eval `--out` with parts: the report of all parts ([`crate::shard::eval_part`]).
//!
//! A shard or part that is not finished is an error that names it (exit 2): a merge never
//! writes a summary or a report of less than the whole.

use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::label::{self as label_job, ClassReport, LabelShardFiles};
use super::preprocess::{SceneShardFiles, ShardReport, count_by_reason, planned_shards};
use super::shard_run::{finished_all, write_run_files};
use crate::error::{Error, Result};
use crate::rejection::Rejection;
use crate::shard::eval_part;
use crate::shard::manifest::{LabelManifest, OutputKind, SceneManifest, output_kind};
use crate::util::fs::read_json;
use crate::util::partition::Partition;

/// What the part summaries of a partitioned run say about the run's time.
#[derive(Debug, Serialize)]
pub struct Parts {
    /// Part summaries found (`summary.part-i-of-n.json`).
    pub found: Vec<String>,
    /// The longest part: the wall time when the parts ran side by side.
    pub longest_seconds: f64,
    /// All parts together: the CPU-side cost.
    pub total_seconds: f64,
}

/// `summary.json` of a merged preprocess output.
#[derive(Debug, Serialize)]
pub struct PreprocessTotals {
    pub split: String,
    pub partition: String,
    pub inputs: usize,
    pub scenes_written: usize,
    pub rejected: usize,
    pub rejected_by_reason: BTreeMap<String, usize>,
    pub map_lanes_dropped: usize,
    /// The per-input maps' counts summed (Argoverse 2), as a single run's summary has them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub map_counts: Option<crate::jobs::preprocess::MapCountTotals>,
    pub shards: usize,
    pub parts: Parts,
}

/// `summary.json` of a merged label output.
#[derive(Debug, Serialize)]
pub struct LabelTotals {
    pub all: ClassReport,
    /// The `[label]` thresholds (keys in name order, as written).
    #[serde(serialize_with = "crate::util::fs::in_key_order")]
    pub label_config: crate::config::LabelConfig,
    pub partition: String,
    pub per_city: BTreeMap<String, ClassReport>,
    pub rejected: usize,
    pub shards: usize,
    pub parts: Parts,
}

/// Runs merge on `dir`; returns the exit status (0 complete, 1 complete with rejections).
/// `scenes` is the preprocess output of a label output when its manifest's path is stale.
pub fn run(dir: &Path, scenes: Option<&Path>, quiet: bool) -> Result<i32> {
    if !dir.is_dir() {
        return Err(Error::usage(format!("{}: not a directory", dir.display())));
    }
    if !eval_part::find_parts(dir)?.is_empty() {
        let m = eval_part::merge_parts(dir)?;
        let parts = m.parts;
        super::eval::finish(dir, quiet, &m.identity, m.shards, m.seconds, m.threads)?;
        if !quiet {
            eprintln!("merge: {parts} eval parts -> {}", dir.join("report.md").display());
        }
        return Ok(0);
    }
    let path = dir.join("manifest.json");
    if !path.is_file() {
        return Err(Error::usage(format!(
            "{}: nothing to merge (no manifest.json of preprocess or label, no eval.part-i-of-n.json)",
            dir.display()
        )));
    }
    match output_kind(dir)? {
        OutputKind::Labels => merge_labels(dir, &LabelManifest::read_listed(dir, false)?, scenes, quiet),
        OutputKind::Scenes => merge_scenes(dir, &SceneManifest::read(dir)?, quiet),
    }
}

fn parts(dir: &Path) -> Result<Parts> {
    let mut found = Vec::new();
    let (mut longest, mut total) = (0f64, 0f64);
    for p in crate::util::fs::list_files(dir, ".json")? {
        let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if !name.starts_with("summary.part-") {
            continue;
        }
        let seconds = read_json(&p)?["seconds"].as_f64().unwrap_or(0.0);
        longest = longest.max(seconds);
        total += seconds;
        found.push(name);
    }
    // part-2-of-16 before part-10-of-16.
    found.sort_by_key(|name| {
        let nums: Vec<usize> = name.split(|c: char| !c.is_ascii_digit()).filter_map(|x| x.parse().ok()).collect();
        (nums.get(1).copied(), nums.first().copied(), name.clone())
    });
    Ok(Parts { found, longest_seconds: longest, total_seconds: total })
}

fn unfinished(dir: &Path, missing: &[String], total: usize) -> Error {
    let shown: Vec<&str> = missing.iter().take(8).map(String::as_str).collect();
    Error::usage(format!(
        "{}: {} of {total} shards not finished ({}{}); run the partitions that hold them again (shard k is in partition k mod n), then merge",
        dir.display(),
        missing.len(),
        shown.join(", "),
        if missing.len() > shown.len() { ", …" } else { "" }
    ))
}

fn merge_scenes(dir: &Path, manifest: &SceneManifest, quiet: bool) -> Result<i32> {
    let plan = planned_shards(manifest);
    let reports: Vec<ShardReport> =
        finished_all(&SceneShardFiles { out: dir, plan: &plan })?.map_err(|missing| unfinished(dir, &missing, plan.len()))?;
    let mut rejections: Vec<Rejection> = manifest.map_rejections.clone();
    let map_counts = crate::jobs::preprocess::MapCountTotals::total(reports.iter().map(|r| r.map_counts.as_ref()));
    let map_lanes_dropped = rejections.len() + map_counts.map_or(0, |c| c.dropped_lanes);
    rejections.extend(reports.iter().flat_map(|r| r.rejections.iter().cloned()));
    let summary = PreprocessTotals {
        split: manifest.split.clone(),
        partition: "merged".into(),
        inputs: reports.iter().map(|r| r.inputs).sum(),
        scenes_written: reports.iter().map(|r| r.scenes).sum(),
        rejected: rejections.len(),
        rejected_by_reason: count_by_reason(&rejections),
        map_lanes_dropped,
        map_counts,
        shards: plan.len(),
        parts: parts(dir)?,
    };
    let status = write_run_files(dir, Partition::WHOLE, &rejections, &summary)?;
    if !quiet {
        eprintln!(
            "merge: {} shard(s), {} inputs, {} scenes, {} rejected -> {}",
            summary.shards,
            summary.inputs,
            summary.scenes_written,
            summary.rejected,
            dir.join("summary.json").display()
        );
    }
    Ok(status)
}

fn merge_labels(dir: &Path, manifest: &LabelManifest, scenes: Option<&Path>, quiet: bool) -> Result<i32> {
    // The scene shards: --scenes, the path the label manifest recorded, or the parent of a
    // default `<scenes>/labels`.
    let recorded = Some(manifest.scenes_dir());
    let candidates: Vec<PathBuf> =
        scenes.map(Path::to_path_buf).into_iter().chain(recorded).chain(dir.parent().map(Path::to_path_buf)).collect();
    let scenes_dir = candidates.into_iter().find(|d| d.join("manifest.json").is_file()).ok_or_else(|| {
        Error::usage(format!("{}: cannot find the scene shards it labels; give --scenes <preprocess output>", dir.display()))
    })?;
    let files = SceneManifest::read(&scenes_dir)?.files();
    let reports = finished_all(&LabelShardFiles { scenes: &scenes_dir, out: dir, files: &files })?
        .map_err(|missing| unfinished(dir, &missing, files.len()))?;
    let (all, per_city, rejections) = label_job::totals(reports.iter());
    let summary = LabelTotals {
        all: all.report(),
        label_config: manifest.label_config.clone(),
        partition: "merged".into(),
        per_city: per_city.iter().map(|(c, s)| (c.clone(), s.report())).collect(),
        rejected: rejections.len(),
        shards: files.len(),
        parts: parts(dir)?,
    };
    let status = write_run_files(dir, Partition::WHOLE, &rejections, &summary)?;
    if !quiet {
        label_job::print_stats("all", &all);
        eprintln!("merge: {} label shard(s), {} rejected -> {}", files.len(), rejections.len(), dir.join("summary.json").display());
    }
    Ok(status)
}
