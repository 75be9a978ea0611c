//! The parts of a partitioned eval (`htkit eval --partition i/n`) and their merge.
//!
//! A part holds, for each scene shard it scored, the accumulators of every run exactly as a
//! whole run keeps them before it sums them: the per-agent scores (in Parquet, f64 bits as
//! computed) and the counts (decisions, lane counts, frames, scenes: integers, in JSON).
//! `htkit merge` reads the n parts, checks they are parts of one job, puts the shards back in
//! shard order and ends the way a whole run ends ([`super::eval::finish`]): the report is the
//! same to the last bit, except the timings and the thread count.
//!
//! Files, beside the report they become: `eval.part-i-of-n.json` (written last: its presence
//! means the part is complete) and `agents.part-i-of-n.parquet`.

use arrow_array::{ArrayRef, BooleanArray, Float64Array, Int8Array, Int32Array, RecordBatch, StringArray};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::Partition;
use crate::config::EvalConfig;
use crate::error::{Context, Error, Result};
use crate::eval::metrics::TrajectoryScore;
use crate::eval::noise::Noise;
use crate::eval::scoring::{AgentRow, RunAcc};
use crate::maneuver::Maneuver;
use crate::shard::reader::{column, read_batches};
use crate::shard::schema::{EVAL_PART_SCHEMA_VERSION, eval_part_schema};
use crate::shard::writer::{ParquetSink, writer_properties};
use crate::util::fs::{pretty_json, read_json, write_atomic};

/// Scored shards: (shard index, one accumulator per run).
pub type ShardAccs = Vec<(usize, Vec<RunAcc>)>;

pub const PART_FORMAT: &str = "htkit.eval_part/1";

/// One run of a job: the model, the noise level, the seed when a level is drawn several times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunKey {
    pub model: String,
    pub noise: Option<Noise>,
    pub seed: Option<u64>,
}

/// What an eval job is, whichever part of it a process ran: the parts of one job agree on
/// all of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalIdentity {
    /// report.json's `config`, less `threads`.
    pub config: serde_json::Value,
    /// report.json's `data`: the scenes and labels and their manifests' hashes.
    pub data: serde_json::Value,
    /// report.json's `models`: names, files, SHA-256.
    pub models: Vec<serde_json::Value>,
    pub runs: Vec<RunKey>,
    /// report.md's line under the title.
    pub header: String,
    pub eval_config: EvalConfig,
    /// Scene shards of the preprocess output: the parts together cover all of them.
    pub shards: usize,
}

/// The JSON side of a part.
#[derive(Debug, Serialize, Deserialize)]
struct PartFile {
    format: String,
    partition: (usize, usize),
    identity: EvalIdentity,
    threads: usize,
    seconds: f64,
    /// (shard index, accumulators per run).
    shards: Vec<(usize, Vec<PartAcc>)>,
}

/// A run's accumulator of one shard, its rows counted here and kept in the Parquet file.
#[derive(Debug, Serialize, Deserialize)]
struct PartAcc {
    rows: usize,
    #[serde(flatten)]
    counts: RunAcc,
}

fn json_name(p: Partition) -> String {
    format!("eval{}.json", p.suffix())
}

fn rows_name(p: Partition) -> String {
    format!("agents{}.parquet", p.suffix())
}

/// Removes a part's files before the part is scored again (a killed part leaves none that
/// look complete).
pub fn remove_part(out: &Path, p: Partition) -> Result<()> {
    for name in [json_name(p), rows_name(p), format!("{}.partial", rows_name(p))] {
        let path = out.join(name);
        if path.exists() {
            std::fs::remove_file(&path).map_err(|e| Error::io("remove", &path, e))?;
        }
    }
    Ok(())
}

/// Writes part `p`: the rows first, the JSON last.
pub fn write_part(out: &Path, p: Partition, identity: &EvalIdentity, shards: &ShardAccs, threads: usize, seconds: f64) -> Result<()> {
    let rows: Vec<(usize, &AgentRow)> =
        shards.iter().flat_map(|(i, accs)| accs.iter().flat_map(move |a| a.rows.iter().map(move |r| (*i, r)))).collect();
    write_rows(&out.join(rows_name(p)), &rows)?;
    let file = PartFile {
        format: PART_FORMAT.to_string(),
        partition: (p.index, p.count),
        identity: identity.clone(),
        threads,
        seconds,
        shards: shards
            .iter()
            .map(|(i, accs)| (*i, accs.iter().map(|a| PartAcc { rows: a.rows.len(), counts: a.counts_only() }).collect()))
            .collect(),
    };
    write_atomic(&out.join(json_name(p)), &pretty_json(&file)?)
}

fn write_rows(path: &Path, rows: &[(usize, &AgentRow)]) -> Result<()> {
    let i32s =
        |f: &dyn Fn(usize, &AgentRow) -> i32| -> ArrayRef { Arc::new(Int32Array::from_iter_values(rows.iter().map(|(s, r)| f(*s, r)))) };
    let f64s = |f: &dyn Fn(&TrajectoryScore) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(rows.iter().map(|(_, r)| f(&r.score))))
    };
    let class = |f: &dyn Fn(&AgentRow) -> Option<Maneuver>| -> ArrayRef {
        Arc::new(Int8Array::from_iter_values(rows.iter().map(|(_, r)| f(r).map_or(-1, |m| m.code()))))
    };
    let columns: Vec<ArrayRef> = vec![
        i32s(&|s, _| s as i32),
        i32s(&|_, r| r.run as i32),
        Arc::new(StringArray::from_iter_values(rows.iter().map(|(_, r)| r.scene_id.as_str()))),
        i32s(&|_, r| r.agent_index as i32),
        Arc::new(StringArray::from_iter_values(rows.iter().map(|(_, r)| r.track_id.as_str()))),
        f64s(&|t| t.ade_k1),
        f64s(&|t| t.fde_k1),
        f64s(&|t| t.min_ade_k6),
        f64s(&|t| t.min_fde_k6),
        Arc::new(BooleanArray::from(rows.iter().map(|(_, r)| r.score.miss_k6).collect::<Vec<_>>())),
        f64s(&|t| t.brier_min_fde_k6),
        i32s(&|_, r| r.score.best_mode as i32),
        class(&|r| r.true_class),
        class(&|r| r.predicted_class),
    ];
    let schema = eval_part_schema();
    let batch = RecordBatch::try_new(schema.clone(), columns).map_err(|e| Error::data(format!("part rows: {e}"))).in_file(path)?;
    let mut sink = ParquetSink::create(path, schema.clone(), writer_properties(&schema, EVAL_PART_SCHEMA_VERSION, 1, 1 << 20, Vec::new()))?;
    sink.write(&batch)?;
    sink.finish().map(|_| ())
}

/// (shard, run, row) of every row of a part's Parquet file, in file order.
fn read_rows(path: &Path) -> Result<Vec<(usize, usize, AgentRow)>> {
    let mut out = Vec::new();
    let class = |c: i8| if c < 0 { None } else { Maneuver::ALL.get(c as usize).copied() };
    for b in read_batches(path).in_file(path)? {
        let get_i32 = |name: &str| column::<Int32Array>(&b, name).in_file(path);
        let get_f64 = |name: &str| column::<Float64Array>(&b, name).in_file(path);
        let (shard, run, agent, best) = (get_i32("shard")?, get_i32("run")?, get_i32("agent_index")?, get_i32("best_mode")?);
        let (ade1, fde1, ade6, fde6, brier) =
            (get_f64("ade_k1")?, get_f64("fde_k1")?, get_f64("min_ade_k6")?, get_f64("min_fde_k6")?, get_f64("brier_min_fde_k6")?);
        let miss = column::<BooleanArray>(&b, "miss_k6").in_file(path)?;
        let (ids, tracks) = (column::<StringArray>(&b, "scene_id").in_file(path)?, column::<StringArray>(&b, "track_id").in_file(path)?);
        let (t, p) = (column::<Int8Array>(&b, "true_class").in_file(path)?, column::<Int8Array>(&b, "predicted_class").in_file(path)?);
        for r in 0..b.num_rows() {
            let score = TrajectoryScore {
                ade_k1: ade1.value(r),
                fde_k1: fde1.value(r),
                min_ade_k6: ade6.value(r),
                min_fde_k6: fde6.value(r),
                miss_k6: miss.value(r),
                brier_min_fde_k6: brier.value(r),
                best_mode: best.value(r).max(0) as usize,
            };
            let row = AgentRow {
                scene_id: ids.value(r).to_string(),
                agent_index: agent.value(r).max(0) as usize,
                track_id: tracks.value(r).to_string(),
                run: run.value(r).max(0) as usize,
                score,
                true_class: class(t.value(r)),
                predicted_class: class(p.value(r)),
            };
            out.push((shard.value(r).max(0) as usize, row.run, row));
        }
    }
    Ok(out)
}

/// The eval parts in `out` (their JSON files), if any.
pub fn find_parts(out: &Path) -> Result<Vec<PathBuf>> {
    let mut parts: Vec<PathBuf> = crate::util::fs::list_files(out, ".json")?
        .into_iter()
        .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("eval.part-")))
        .collect();
    parts.sort();
    Ok(parts)
}

/// What merging the parts in `out` gives: the job, the scored shards with their rows, the
/// longest part's seconds and the threads of all parts.
pub struct Merged {
    pub identity: EvalIdentity,
    pub shards: ShardAccs,
    pub seconds: f64,
    pub threads: usize,
    pub parts: usize,
}

/// Reads and checks the parts in `out`: one job, every part of 0..n there once, every shard
/// scored once.
pub fn merge_parts(out: &Path) -> Result<Merged> {
    let paths = find_parts(out)?;
    let mut files: Vec<(PathBuf, PartFile)> = Vec::new();
    for path in paths {
        let v = read_json(&path)?;
        let part: PartFile =
            serde_json::from_value(v).map_err(|e| Error::Data { path: Some(path.clone()), message: format!("not an eval part ({e})") })?;
        if part.format != PART_FORMAT {
            return Err(Error::Data { path: Some(path), message: format!("format `{}`, expected {PART_FORMAT}", part.format) });
        }
        files.push((path, part));
    }
    let Some((first_path, first)) = files.first() else {
        return Err(Error::usage(format!("{}: no eval parts (eval.part-i-of-n.json) to merge", out.display())));
    };
    let n = first.partition.1;
    for (path, part) in &files {
        if part.partition.1 != n {
            return Err(Error::usage(format!(
                "{}: parts of {} and of {} partitions side by side ({} and {}); remove the parts of the older run",
                out.display(),
                n,
                part.partition.1,
                first_path.display(),
                path.display()
            )));
        }
        if part.identity != first.identity {
            let key = ["config", "data", "models", "runs", "header", "eval_config", "shards"]
                .into_iter()
                .find(|k| {
                    serde_json::to_value(&part.identity).ok().map(|v| v[k].clone())
                        != serde_json::to_value(&first.identity).ok().map(|v| v[k].clone())
                })
                .unwrap_or("identity");
            return Err(Error::usage(format!(
                "{} and {} are parts of different eval runs ({key} differs); run every part with the same arguments",
                first_path.display(),
                path.display()
            )));
        }
    }
    let present: Vec<usize> = files.iter().map(|(_, p)| p.partition.0).collect();
    let missing: Vec<String> = (0..n).filter(|i| !present.contains(i)).map(|i| format!("{i}/{n}")).collect();
    if !missing.is_empty() {
        return Err(Error::usage(format!(
            "{}: {} of {n} eval parts missing (--partition {}); run them, then merge again",
            out.display(),
            missing.len(),
            missing.join(", ")
        )));
    }
    let identity = first.identity.clone();
    let mut shards: ShardAccs = Vec::new();
    let (mut seconds, mut threads) = (0f64, 0usize);
    for (path, part) in files {
        seconds = seconds.max(part.seconds);
        threads += part.threads;
        let rows_path = path.with_file_name(rows_name(Partition { index: part.partition.0, count: n }));
        let mut rows = read_rows(&rows_path)?.into_iter().peekable();
        for (index, parts) in part.shards {
            let mut accs = Vec::with_capacity(parts.len());
            for (run, PartAcc { rows: want, counts: mut acc }) in parts.into_iter().enumerate() {
                while acc.rows.len() < want {
                    match rows.next() {
                        Some((s, r, row)) if s == index && r == run => acc.rows.push(row),
                        _ => {
                            return Err(Error::Data {
                                path: Some(rows_path.clone()),
                                message: format!("rows of shard {index} run {run} do not match the part's counts ({want} expected)"),
                            });
                        }
                    }
                }
                accs.push(acc);
            }
            shards.push((index, accs));
        }
        if rows.peek().is_some() {
            return Err(Error::Data { path: Some(rows_path), message: "more rows than the part's counts".into() });
        }
    }
    shards.sort_by_key(|(i, _)| *i);
    let indices: Vec<usize> = shards.iter().map(|(i, _)| *i).collect();
    if indices != (0..identity.shards).collect::<Vec<_>>() {
        return Err(Error::usage(format!(
            "{}: the parts scored shards {:?}, expected each of 0..{} once",
            out.display(),
            indices,
            identity.shards
        )));
    }
    Ok(Merged { identity, shards, seconds, threads, parts: n })
}
