//! The preprocess job: Argoverse 1 CSVs + vector maps → Parquet scene shards, each shard built
//! in parallel, resumable and partitionable (SPEC §1, §3); with `label` also the label shards in
//! the same pass.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::label::{self as label_job, LabelJob, ShardLabels, label_rows};
use super::plan::PlannedShard;
use super::progress::Progress;
use super::{Partition, finished_report, peak_rss_bytes};
use crate::config::Config;
use crate::error::{Context, Error, Result};
use crate::map::CityMap;
use crate::map::xml::{find_map_file, map_file_name, read_city_map};
use crate::rejection::{RejectKind, Rejection};
use crate::scene::{Scene, build_scene};
use crate::sequence::{CITIES, read_sequence};
use crate::shard::digest::ShardDigest;
use crate::shard::labels::LabelRow;
use crate::shard::schema::{SCENE_SCHEMA_VERSION, scene_schema};
use crate::shard::writer::{ParquetSink, scene_writer_properties, scenes_to_batch};
use crate::util::fs::{create_dir, pretty_json, write_atomic};

/// What a preprocess run is asked to do (the `htkit preprocess` arguments).
#[derive(Debug, Clone)]
pub struct PreprocessJob {
    pub csv_dir: PathBuf,
    pub map_dir: PathBuf,
    pub out: PathBuf,
    /// The split name of the scene ids; default from the CSV directory ([`super::default_split`]).
    pub split: Option<String>,
    pub partition: Partition,
    /// Worker threads (0: one per core).
    pub threads: usize,
    /// Also label every scene in the same pass, into `<out>/labels`.
    pub label: bool,
    pub quiet: bool,
}

/// What a finished shard records about itself (`scenes-NNNNN.report.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ShardReport {
    pub shard: String,
    pub inputs: usize,
    pub scenes: usize,
    pub rejections: Vec<Rejection>,
    /// Size and SHA-256 of the shard file, checked by every reader.
    pub digest: ShardDigest,
}

/// The result of a run, printed and written as summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub split: String,
    pub partition: String,
    pub inputs: usize,
    /// Scenes in this partition's shards, those finished by an earlier run included.
    pub scenes_written: usize,
    /// Of which written by this run (the rest were in shards already finished).
    pub scenes_written_now: usize,
    pub rejected: usize,
    pub rejected_by_reason: BTreeMap<String, usize>,
    pub map_lanes_dropped: usize,
    pub shards_done: usize,
    pub shards_skipped_as_finished: usize,
    pub seconds: f64,
    /// Start-up: listing the inputs and loading the city maps (once per run, whatever its size).
    pub startup_seconds: f64,
    pub sequences_per_second: f64,
    /// Sequences per second after the start-up: what a large run approaches.
    pub sequences_per_second_after_startup: f64,
    pub peak_rss_mib: Option<f64>,
    pub threads: usize,
    /// Whether the scenes were labelled in the same pass (`--label`); `seconds` includes it.
    pub labelled: bool,
}

pub(crate) fn shard_name(i: usize) -> String {
    format!("scenes-{i:05}.parquet")
}

fn report_name(i: usize) -> String {
    crate::shard::reader::report_name(&shard_name(i))
}

/// The city maps found in `map_dir`, read in parallel. A missing map is `None` (its sequences
/// are rejected); a malformed one is an error.
pub(crate) fn load_maps(map_dir: &Path, cfg: &Config) -> Result<BTreeMap<String, Option<Arc<CityMap>>>> {
    if !map_dir.is_dir() {
        return Err(Error::usage(format!("--map-dir {}: not a directory", map_dir.display())));
    }
    let th_o = cfg.adjacency.overlap_distance;
    let loaded: Vec<(String, Option<Result<CityMap>>)> = CITIES
        .par_iter()
        .map(|&(city, id)| {
            let map = find_map_file(map_dir, city, id).map(|p| read_city_map(&p, city, th_o).map_err(Error::from));
            (city.to_string(), map)
        })
        .collect();
    let mut maps = BTreeMap::new();
    for (city, m) in loaded {
        maps.insert(city, m.transpose()?.map(Arc::new));
    }
    if maps.values().all(|m| m.is_none()) {
        return Err(Error::usage(format!(
            "--map-dir {}: no vector map found (expected {} or {})",
            map_dir.display(),
            map_file_name("PIT", 10314),
            map_file_name("MIA", 10316)
        )));
    }
    Ok(maps)
}

fn process_input(
    path: &Path,
    split: &str,
    maps: &BTreeMap<String, Option<Arc<CityMap>>>,
    cfg: &Config,
    map_dir: &Path,
) -> Result<Scene, Rejection> {
    let name = path.display().to_string();
    let seq = read_sequence(path)?;
    let map = match maps.get(&seq.city) {
        Some(Some(m)) => m,
        _ => {
            let id = CITIES.iter().find(|(c, _)| *c == seq.city).map(|c| c.1).unwrap_or(0);
            return Err(Rejection::new(
                &name,
                RejectKind::MissingMap,
                format!("no vector map for {} in {} (expected {})", seq.city, map_dir.display(), map_file_name(&seq.city, id)),
            ));
        }
    };
    build_scene(&seq, split, map, &cfg.scene, &cfg.adjacency, &name)
}

/// What every shard of a run shares.
struct ShardJob<'a> {
    out: &'a Path,
    split: &'a str,
    maps: &'a BTreeMap<String, Option<Arc<CityMap>>>,
    cfg: &'a Config,
    map_dir: &'a Path,
    /// The label output directory with --label.
    labels: Option<&'a Path>,
    progress: &'a Progress,
}

/// Builds and writes one shard (and with --label its label shard); returns the reports.
fn run_shard(index: usize, inputs: &[PathBuf], job: &ShardJob) -> Result<(ShardReport, Option<label_job::ShardReport>)> {
    let ShardJob { out, split, maps, cfg, map_dir, labels, progress } = *job;
    let mut sink = ParquetSink::create(
        &out.join(shard_name(index)),
        scene_schema(),
        scene_writer_properties(cfg.output.zstd_level, cfg.output.row_group_size),
    )?;
    let mut rejections = Vec::new();
    let mut scenes_written = 0;
    let mut shard_labels = labels.map(|_| ShardLabels::default_for(&shard_name(index)));
    for chunk in inputs.chunks(cfg.output.row_group_size) {
        // Scenes of a row group are built (and labelled) in parallel and kept in input order.
        let built: Vec<(Result<Scene, Rejection>, Option<Vec<LabelRow>>)> = chunk
            .par_iter()
            .map(|path| {
                let scene = process_input(path, split, maps, cfg, map_dir);
                let rows = scene.as_ref().ok().filter(|_| labels.is_some()).map(|s| label_rows(s, cfg));
                progress.inc(1);
                (scene, rows)
            })
            .collect();
        let mut scenes = Vec::with_capacity(chunk.len());
        for (scene, rows) in built {
            match scene {
                Ok(s) => {
                    if let (Some(l), Some(rows)) = (shard_labels.as_mut(), rows) {
                        l.add(&s, rows);
                    }
                    scenes.push(s)
                }
                Err(r) => rejections.push(r),
            }
        }
        if !scenes.is_empty() {
            sink.write(&scenes_to_batch(&scenes))?;
            scenes_written += scenes.len();
        }
    }
    // The report (with the digest) before the shard is renamed into place.
    let closed = sink.close()?;
    let report =
        ShardReport { shard: shard_name(index), inputs: inputs.len(), scenes: scenes_written, rejections, digest: closed.digest.clone() };
    write_atomic(&out.join(report_name(index)), &pretty_json(&report)?)?;
    closed.commit()?;
    // The label shard after the scene shard: a run killed in between labels it when resumed.
    let label_report = match (shard_labels, labels) {
        (Some(l), Some(dir)) => Some(l.made_from(&report.digest).write(dir, cfg)?),
        _ => None,
    };
    Ok((report, label_report))
}

/// The manifest keys that say what an output is; a later run into the same output must agree
/// on all of them (it may bring more inputs).
pub const IDENTITY_KEYS: [&str; 5] = ["htkit_version", "schema", "split", "config", "maps"];

/// Plans the shards of `out` under its manifest lock: the plan of an earlier run continued
/// with the inputs it does not hold yet ([`super::plan`]), written back to `manifest.json` when
/// it grew. Partitions of one run compute the same plan whichever comes first.
fn plan_output(
    out: &Path,
    identity: serde_json::Value,
    map_rejections: &[&Rejection],
    inputs: &[String],
    per_shard: usize,
) -> Result<Vec<PlannedShard>> {
    let path = out.join("manifest.json");
    let _lock = super::lock_output(out)?;
    let earlier: Vec<PlannedShard> = match std::fs::read(&path) {
        Err(_) => Vec::new(),
        Ok(text) => {
            let old: serde_json::Value = serde_json::from_slice(&text)
                .map_err(|e| Error::Data { path: Some(path.clone()), message: format!("unreadable manifest ({e}); use another --out") })?;
            for key in IDENTITY_KEYS {
                if old.get(key) != identity.get(key) {
                    return Err(Error::usage(format!(
                        "{} holds a different run ({key} differs); use another --out or remove it",
                        out.display()
                    )));
                }
            }
            planned_shards(&old).ok_or_else(|| Error::Data {
                path: Some(path.clone()),
                message: "no shard plan (`shards[].files`): written by an older htkit; use another --out".into(),
            })?
        }
    };
    let planned = super::plan::plan(&earlier, inputs, per_shard, shard_name).map_err(|gone| {
        let examples: Vec<String> = gone.examples.iter().map(|(s, i)| format!("{i} (in {s})")).collect();
        Error::usage(format!(
            "{}: {} input(s) of its shards are no longer in the CSV directory, e.g. {}; a run may add inputs to an output, not take them away: use another --out",
            out.display(),
            gone.count,
            examples.join(", ")
        ))
    })?;
    if earlier.is_empty() || planned.len() != earlier.len() {
        let mut manifest = identity;
        manifest["map_rejections"] = serde_json::to_value(map_rejections).map_err(|e| Error::data(format!("cannot serialise: {e}")))?;
        manifest["inputs"] = planned.iter().map(|s| s.inputs.len()).sum::<usize>().into();
        manifest["shards"] = planned
            .iter()
            .map(|s| serde_json::json!({"file": s.file, "inputs": s.inputs.len(), "files": s.inputs}))
            .collect::<Vec<_>>()
            .into();
        write_atomic(&path, &pretty_json(&manifest)?)?;
    }
    Ok(planned)
}

/// The shard plan a manifest records.
pub(crate) fn planned_shards(manifest: &serde_json::Value) -> Option<Vec<PlannedShard>> {
    manifest["shards"]
        .as_array()?
        .iter()
        .map(|s| {
            let files = s["files"].as_array()?.iter().map(|f| f.as_str().map(String::from)).collect::<Option<Vec<_>>>()?;
            Some(PlannedShard { file: s["file"].as_str()?.to_string(), inputs: files })
        })
        .collect()
}

fn read_report(out: &Path, index: usize) -> Option<ShardReport> {
    finished_report(out, &shard_name(index), &report_name(index))
}

/// Runs preprocess; returns the exit status (0 clean, 1 with rejections).
pub fn run(job: &PreprocessJob, cfg: &Config) -> Result<i32> {
    let pool = super::thread_pool(job.threads)?;
    pool.install(|| run_in_pool(job, cfg, pool.current_num_threads()))
}

fn run_in_pool(args: &PreprocessJob, cfg: &Config, threads: usize) -> Result<i32> {
    let start = std::time::Instant::now();
    if !args.csv_dir.is_dir() {
        return Err(Error::usage(format!("--csv-dir {}: not a directory", args.csv_dir.display())));
    }
    let inputs = super::list_inputs(&args.csv_dir, ".csv")?;
    if inputs.is_empty() {
        return Err(Error::usage(format!("--csv-dir {}: no .csv files", args.csv_dir.display())));
    }
    let split = args.split.clone().unwrap_or_else(|| super::default_split(&args.csv_dir));
    create_dir(&args.out)?;
    let maps = load_maps(&args.map_dir, cfg)?;
    let startup_seconds = start.elapsed().as_secs_f64();

    let map_info: BTreeMap<&str, serde_json::Value> = maps
        .iter()
        .map(|(city, m)| {
            let v = match m {
                Some(m) => serde_json::json!({
                    "file": m.path().file_name().map(|n| n.to_string_lossy().into_owned()),
                    "sha256": m.source_sha256,
                    "counts": m.counts,
                }),
                None => serde_json::Value::Null,
            };
            (city.as_str(), v)
        })
        .collect();
    let identity = serde_json::json!({
        "htkit_version": env!("CARGO_PKG_VERSION"),
        "schema": SCENE_SCHEMA_VERSION,
        "split": split,
        "config": cfg.preprocess_json(),
        "maps": map_info,
    });
    let names: Vec<String> = inputs.iter().map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()).collect();
    let map_rejections: Vec<&Rejection> = maps.values().flatten().flat_map(|m| m.rejections.iter()).collect();
    let planned = plan_output(&args.out, identity, &map_rejections, &names, cfg.output.scenes_per_shard)?;
    let shards: Vec<Vec<PathBuf>> = planned.iter().map(|s| s.inputs.iter().map(|n| args.csv_dir.join(n)).collect()).collect();

    // --label: the label output is opened (or checked) before any work is done.
    let label_job = args.label.then(|| LabelJob {
        scenes: args.out.clone(),
        out: None,
        partition: args.partition,
        threads: args.threads,
        quiet: args.quiet,
    });
    if let Some(lj) = &label_job {
        label_job::open_output(lj, cfg)?;
    }
    let labels_dir = label_job.as_ref().map(LabelJob::output_dir);

    let mine: Vec<usize> = (0..shards.len()).filter(|&i| args.partition.includes(i)).collect();
    let finished: BTreeMap<usize, ShardReport> = mine.iter().filter_map(|&i| read_report(&args.out, i).map(|r| (i, r))).collect();
    let pending: Vec<usize> = mine.iter().copied().filter(|i| !finished.contains_key(i)).collect();
    let total: usize = pending.iter().map(|&i| shards[i].len()).sum();
    let progress = Progress::new("preprocess", "sequences", total as u64, args.quiet);
    let job = ShardJob {
        out: &args.out,
        split: &split,
        maps: &maps,
        cfg,
        map_dir: &args.map_dir,
        labels: labels_dir.as_deref(),
        progress: &progress,
    };
    let results: Vec<(usize, Result<(ShardReport, Option<label_job::ShardReport>)>)> =
        pending.par_iter().map(|&i| (i, run_shard(i, &shards[i], &job))).collect();
    progress.finish();

    let mut reports: BTreeMap<usize, ShardReport> = finished.clone();
    let mut labelled: BTreeMap<String, label_job::ShardReport> = BTreeMap::new();
    for (i, r) in results {
        let (report, label_report) = r.context(format!("shard {}", shard_name(i)))?;
        reports.insert(i, report);
        if let Some(l) = label_report {
            labelled.insert(shard_name(i), l);
        }
    }
    let mut rejections: Vec<Rejection> = maps.values().flatten().flat_map(|m| m.rejections.iter().cloned()).collect();
    let map_lanes_dropped = rejections.len();
    rejections.extend(reports.values().flat_map(|r| r.rejections.iter().cloned()));
    let mut by_reason = BTreeMap::new();
    for r in &rejections {
        *by_reason.entry(r.kind.code().to_string()).or_insert(0) += 1;
    }
    let inputs_here: usize = reports.values().map(|r| r.inputs).sum();
    let seconds = start.elapsed().as_secs_f64();
    let summary = Summary {
        split,
        partition: format!("{}/{}", args.partition.index, args.partition.count),
        inputs: inputs_here,
        scenes_written: reports.values().map(|r| r.scenes).sum(),
        scenes_written_now: reports.iter().filter(|(i, _)| !finished.contains_key(i)).map(|(_, r)| r.scenes).sum(),
        rejected: rejections.len(),
        rejected_by_reason: by_reason,
        map_lanes_dropped,
        shards_done: pending.len(),
        shards_skipped_as_finished: finished.len(),
        seconds,
        startup_seconds,
        sequences_per_second: total as f64 / seconds.max(1e-9),
        sequences_per_second_after_startup: total as f64 / (seconds - startup_seconds).max(1e-9),
        peak_rss_mib: peak_rss_bytes().map(|b| b as f64 / (1024.0 * 1024.0)),
        threads,
        labelled: args.label,
    };
    let suffix = args.partition.suffix();
    write_atomic(&args.out.join(format!("rejections{suffix}.tsv")), super::rejections_tsv(&rejections).as_bytes())?;
    write_atomic(&args.out.join(format!("summary{suffix}.json")), &pretty_json(&summary)?)?;
    if !args.quiet {
        print_summary(&summary, &rejections);
    }
    let status = if rejections.is_empty() { 0 } else { 1 };
    // --label: the label summary; shards finished by an earlier, killed run are labelled now.
    match &label_job {
        Some(lj) => Ok(status.max(label_job::run_labels(lj, cfg, threads, start, labelled)?)),
        None => Ok(status),
    }
}

fn print_summary(s: &Summary, rejections: &[Rejection]) {
    const SHOW: usize = 20;
    for r in rejections.iter().take(SHOW) {
        eprintln!("rejected: {r}");
    }
    if rejections.len() > SHOW {
        eprintln!("... {} more in rejections.tsv", rejections.len() - SHOW);
    }
    eprintln!(
        "preprocess {} [{}]: {} scenes ({} written now), {} rejected{}, {} shards done ({} already finished), {:.2} s: start-up (inputs, maps) {:.2} s, then {:.0} sequences/s; {} threads{}",
        s.split,
        s.partition,
        s.scenes_written,
        s.scenes_written_now,
        s.rejected,
        if s.rejected_by_reason.is_empty() {
            String::new()
        } else {
            format!(" ({})", s.rejected_by_reason.iter().map(|(k, v)| format!("{k}: {v}")).collect::<Vec<_>>().join(", "))
        },
        s.shards_done,
        s.shards_skipped_as_finished,
        s.seconds,
        s.startup_seconds,
        s.sequences_per_second_after_startup,
        s.threads,
        s.peak_rss_mib.map(|m| format!(", peak memory {m:.0} MiB")).unwrap_or_default()
    );
}
