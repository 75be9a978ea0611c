//! The stages as batch jobs: [`preprocess`], [`label`] and [`eval`] runs (inputs, shards,
//! manifests, partitions, resumption, progress, summaries). Below them the shard, eval, label
//! and scene layers hold the formats and the math; above them `cmd` only parses arguments.
//!
//! This module holds the plumbing the three share (docs/reference.md §1): partitions,
//! finished-shard checks, thread pools, the output lock and peak-memory reporting.

pub mod check;
pub mod eval;
pub mod label;
pub mod merge;
pub mod plan;
pub mod preprocess;
pub mod progress;
pub mod shard_run;
pub mod show;

use std::path::Path;

use crate::error::{Error, Result};

pub use crate::util::partition::Partition;

/// A rayon pool of `threads` threads (0: one per core).
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (n, note) = pool_size(threads, cores, std::env::var("SLURM_CPUS_PER_TASK").ok().as_deref());
    if let Some(note) = note {
        eprintln!("htkit: {note}");
    }
    rayon::ThreadPoolBuilder::new().num_threads(n).build().map_err(|e| Error::usage(format!("cannot start {n} threads: {e}")))
}

/// At most this many threads per available core: past it, threads only add memory and
/// switching (and 100,000 of them wedge a machine).
pub const MAX_THREADS_PER_CORE: usize = 4;

/// The worker count for `--threads`: 0 means the cores this process may use (the affinity
/// mask and cgroup quota, as std sees them) and, under Slurm, no more than the task's
/// SLURM_CPUS_PER_TASK; more than MAX_THREADS_PER_CORE per core is capped, with a note.
pub fn pool_size(threads: usize, cores: usize, slurm_cpus: Option<&str>) -> (usize, Option<String>) {
    let cores = cores.max(1);
    if threads == 0 {
        let slurm = slurm_cpus.and_then(|s| s.trim().parse::<usize>().ok()).filter(|&n| n > 0);
        return (slurm.map_or(cores, |n| n.min(cores)), None);
    }
    let cap = MAX_THREADS_PER_CORE * cores;
    if threads > cap {
        return (cap, Some(format!("--threads {threads} capped at {cap} ({MAX_THREADS_PER_CORE} per core, {cores} cores available)")));
    }
    (threads, None)
}

/// Peak resident memory of this process in bytes (Linux; None elsewhere).
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Holds `<out>/manifest.lock` exclusively until dropped: partitions of one run that start
/// together plan and write the manifest one after the other. An advisory lock (flock), so a
/// process that dies releases it; it works on local disks and on NFS v4 / Lustre.
pub fn lock_output(out: &Path) -> Result<std::fs::File> {
    let path = out.join("manifest.lock");
    let file =
        std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(&path).map_err(|e| Error::io("create", &path, e))?;
    file.lock().map_err(|e| Error::io("lock", &path, e))?;
    Ok(file)
}

/// The report of a finished shard: `report` when the shard file `shard` is in place (it is
/// renamed last, so its presence means the shard is complete), None when it is still to do.
/// A shard in place that another run wrote (its report's or its footer's run identity is not
/// that of `out`'s manifest: a shard copied in from a run with other settings) is an error
/// naming it and what differs: it is neither kept as finished nor overwritten.
pub fn finished_report<T: serde::de::DeserializeOwned>(out: &Path, shard: &str, report: &str) -> Result<Option<T>> {
    if !out.join(shard).is_file() {
        return Ok(None);
    }
    let Ok(text) = std::fs::read(out.join(report)) else { return Ok(None) };
    let Some(found) = crate::shard::manifest::RunIdentity::in_report(&text) else { return Ok(None) };
    crate::shard::manifest::RunIdentity::of_dir(out)?.check_report(found.as_ref(), &out.join(shard))?;
    crate::shard::reader::check_shard_footer(out, shard)?;
    Ok(serde_json::from_slice(&text).ok())
}

#[cfg(test)]
mod tests {

    #[test]
    fn threads_are_capped_and_follow_slurm() {
        assert_eq!(pool_size(0, 2, None), (2, None));
        assert_eq!(pool_size(0, 16, Some("4")), (4, None), "a Slurm task uses its CPUs, not the node's");
        assert_eq!(pool_size(0, 2, Some("8")), (2, None));
        assert_eq!(pool_size(0, 2, Some("x")), (2, None));
        assert_eq!(pool_size(8, 2, Some("1")), (8, None), "an explicit count stands up to the cap");
        let (n, note) = pool_size(100_000, 2, None);
        assert_eq!(n, 8);
        assert!(note.unwrap().contains("--threads 100000 capped at 8"));
    }

    use super::*;
}
