//! The parts of a partitioned eval (`htkit eval --partition i/n`) and their merge.
//!
//! A part holds, for each scene shard it scored, the accumulators of every run exactly as a
//! whole run keeps them before it sums them: the per-agent scores (in Parquet, f64 bits as
//! computed) and the counts (decisions, lane counts, frames, scenes: integers, in JSON).
//! `htkit merge` reads the n parts, checks they are parts of one job, puts the shards back in
//! shard order and ends the way a whole run ends (`jobs::eval::finish`): the report is the
//! same to the last bit, except the timings and the thread count.
//!
//! Files, beside the report they become: `eval.part-i-of-n.json` (written last: its presence
//! means the part is complete) and `agents.part-i-of-n.parquet`.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use super::digest::ShardDigest;
use super::eval_report::{DataKey, ModelRecord, ModelsConfig, ScenesData};
use super::eval_rows::{read_part_rows, write_part_rows};
use crate::config::EvalConfig;
use crate::error::{Error, Result};
use crate::eval::noise::Noise;
use crate::eval::scoring::{AgentRow, RunAcc};
use crate::util::fs::{in_key_order, pretty_json, read_json, write_atomic};
use crate::util::partition::Partition;

/// Scored shards: (shard index, one accumulator per run).
pub type ShardAccs = Vec<(usize, Vec<RunAcc>)>;

pub const PART_FORMAT: &str = "htkit.eval_part/2";

/// One run of a job: the model, the noise level, the seed when a level is drawn several times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunKey {
    pub model: String,
    pub noise: Option<Noise>,
    pub seed: Option<u64>,
}

/// What an eval job is, whichever part of it a process ran: the parts of one job agree on
/// all of it but the way its data was named ([`Self::job`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalIdentity {
    /// report.json's `config`, less `threads`.
    #[serde(serialize_with = "in_key_order")]
    pub config: ModelsConfig,
    /// report.json's `data`: the scenes and labels and their manifests' hashes.
    #[serde(serialize_with = "in_key_order")]
    pub data: ScenesData,
    /// report.json's `models`: names, files, SHA-256.
    #[serde(serialize_with = "in_key_order")]
    pub models: Vec<ModelRecord>,
    pub runs: Vec<RunKey>,
    /// report.md's line under the title.
    pub header: String,
    pub eval_config: EvalConfig,
    /// Scene shards of the preprocess output: the parts together cover all of them.
    pub shards: usize,
}

/// What makes two parts parts of one job: the identity less the way the data was named (the
/// `--scenes` and `--labels` paths, the hashes of manifest files, which hold a path, and the
/// header line that quotes it). The data counts by its [`DataKey`].
#[derive(Debug, PartialEq)]
pub struct JobKey<'a> {
    pub config: &'a ModelsConfig,
    pub data: &'a DataKey,
    pub models: &'a [ModelRecord],
    pub runs: &'a [RunKey],
    pub eval_config: &'a EvalConfig,
    pub shards: usize,
}

impl EvalIdentity {
    /// The keys of [`JobKey`], in the order [`Self::differs_from`] compares them.
    pub const JOB_KEYS: [&'static str; 6] = ["config", "data", "models", "runs", "eval_config", "shards"];

    pub fn job(&self) -> JobKey<'_> {
        JobKey {
            config: &self.config,
            data: &self.data.key,
            models: &self.models,
            runs: &self.runs,
            eval_config: &self.eval_config,
            shards: self.shards,
        }
    }

    /// The first key of [`Self::JOB_KEYS`] on which `other` is another job, if any.
    pub fn differs_from(&self, other: &EvalIdentity) -> Option<&'static str> {
        let (a, b) = (self.job(), other.job());
        let same = [
            a.config == b.config,
            a.data == b.data,
            a.models == b.models,
            a.runs == b.runs,
            a.eval_config == b.eval_config,
            a.shards == b.shards,
        ];
        Self::JOB_KEYS.into_iter().zip(same).find(|(_, same)| !same).map(|(k, _)| k)
    }
}

/// The JSON side of a part.
#[derive(Debug, Serialize, Deserialize)]
struct PartFile {
    format: String,
    partition: (usize, usize),
    /// Size and CRC-32 of the part's rows (`agents.part-i-of-n.parquet`).
    rows_digest: ShardDigest,
    /// CRC-32 of this JSON's other fields as written (serde_json, compact), 8 hex digits: a
    /// changed count or identity is refused, not merged.
    #[serde(default)]
    checksum: String,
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
    let rows_digest = write_part_rows(&out.join(rows_name(p)), &rows)?;
    let mut file = PartFile {
        format: PART_FORMAT.to_string(),
        partition: (p.index, p.count),
        rows_digest,
        checksum: String::new(),
        identity: identity.clone(),
        threads,
        seconds,
        shards: shards
            .iter()
            .map(|(i, accs)| (*i, accs.iter().map(|a| PartAcc { rows: a.rows.len(), counts: a.counts_only() }).collect()))
            .collect(),
    };
    file.checksum = file.content_crc32()?;
    write_atomic(&out.join(json_name(p)), &pretty_json(&file)?)
}

impl PartFile {
    /// CRC-32 of the part with `checksum` blank, as compact JSON.
    fn content_crc32(&self) -> Result<String> {
        let blank = serde_json::json!("");
        let mut v = serde_json::to_value(self).map_err(|e| Error::data(format!("cannot serialise: {e}")))?;
        v["checksum"] = blank;
        Ok(format!("{:08x}", crc32fast::hash(v.to_string().as_bytes())))
    }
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
    let files = read_part_files(find_parts(out)?)?;
    let n = check_one_job(out, &files)?;
    let identity = files[0].1.identity.clone();
    let (mut shards, seconds, threads) = shards_of_parts(files, n)?;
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

/// The JSON side of each part at `paths`, in order, each checked to be an eval part of this
/// format.
fn read_part_files(paths: Vec<PathBuf>) -> Result<Vec<(PathBuf, PartFile)>> {
    let mut files: Vec<(PathBuf, PartFile)> = Vec::new();
    for path in paths {
        let v = read_json(&path)?;
        let part: PartFile =
            serde_json::from_value(v).map_err(|e| Error::Data { path: Some(path.clone()), message: format!("not an eval part ({e})") })?;
        if part.format != PART_FORMAT {
            return Err(Error::Data { path: Some(path), message: format!("format `{}`, expected {PART_FORMAT}", part.format) });
        }
        if part.content_crc32()? != part.checksum {
            return Err(Error::Data {
                path: Some(path),
                message: format!("checksum {} does not match its content: the part was changed or cut; run it again", part.checksum),
            });
        }
        files.push((path, part));
    }
    Ok(files)
}

/// Checks that the parts `files` (in `out`) are the parts of one job, every one of its n
/// there (at least one part): the same partition count n, the same identity (the error names
/// the first key that differs), no part of 0..n missing. Returns n.
fn check_one_job(out: &Path, files: &[(PathBuf, PartFile)]) -> Result<usize> {
    let Some((first_path, first)) = files.first() else {
        return Err(Error::usage(format!("{}: no eval parts (eval.part-i-of-n.json) to merge", out.display())));
    };
    let n = first.partition.1;
    for (path, part) in files {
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
        if let Some(key) = first.identity.differs_from(&part.identity) {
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
    Ok(n)
}

/// The scored shards of the parts `files` (of `n`), in part order, each run's accumulator
/// given back its rows from the part's Parquet file (which must hold exactly the rows its
/// counts say, in order); with the longest part's seconds and the threads of all parts.
fn shards_of_parts(files: Vec<(PathBuf, PartFile)>, n: usize) -> Result<(ShardAccs, f64, usize)> {
    let mut shards: ShardAccs = Vec::new();
    let (mut seconds, mut threads) = (0f64, 0usize);
    for (path, part) in files {
        seconds = seconds.max(part.seconds);
        threads += part.threads;
        let rows_path = path.with_file_name(rows_name(Partition { index: part.partition.0, count: n }));
        let mut rows = read_part_rows(&rows_path, &part.rows_digest)?.into_iter().peekable();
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
    Ok((shards, seconds, threads))
}
