//! The one loop every stage runs over the shards of an output (docs/reference.md §1.2):
//! take the shards of this `--partition`, skip those an earlier run finished, do the others in
//! parallel with a progress bar, and keep every report by shard index so that what follows
//! (summaries, reports) is in shard order whatever the thread count. preprocess, label and
//! eval implement [`ShardWork`]; merge uses [`finished_all`] over [`Shards`]; every stage
//! that writes a summary ends with [`write_run_files`].

use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

use super::progress::Progress;
use crate::error::{Context, Result};
use crate::rejection::Rejection;
use crate::util::fs::{pretty_json, write_atomic};
use crate::util::partition::Partition;

/// The planned shards of an output and how to tell a finished one.
pub trait Shards: Sync {
    /// What a finished shard records (its report).
    type Report: Send;
    /// How many shards the output plans.
    fn count(&self) -> usize;
    /// The shard's file name, for messages.
    fn name(&self, shard: usize) -> String;
    /// The report of a shard an earlier run finished; None when it is still to do; an error
    /// when the shard in place is not this output's (another run wrote it).
    fn finished(&self, shard: usize) -> Result<Option<Self::Report>>;
}

/// Shards that this stage can do.
pub trait ShardWork: Shards {
    /// Inputs (sequences, scenes) a shard holds: the progress total.
    fn inputs(&self, shard: usize) -> u64;
    /// Does one shard; reports progress in inputs (or input runs).
    fn run(&self, shard: usize, progress: &Progress) -> Result<Self::Report>;
}

/// What the progress bar says: `label`, the unit of counting, and how many units an input is
/// (eval counts scene runs: one scene × the runs).
pub struct ProgressSpec {
    pub label: &'static str,
    pub unit: &'static str,
    pub units_per_input: u64,
    pub quiet: bool,
}

/// The shards of one partition after a run.
#[derive(Debug)]
pub struct ShardRun<R> {
    /// Every shard of the partition by index: finished earlier or by this run.
    pub reports: BTreeMap<usize, R>,
    /// The shards this run did, ascending.
    pub done_now: Vec<usize>,
    /// The shards an earlier run had finished.
    pub skipped: Vec<usize>,
    /// Inputs of the shards this run did.
    pub inputs_now: u64,
}

/// Does the unfinished shards of `partition`, in parallel on the current rayon pool. The
/// first failure in shard order is returned, named by its shard; the others' reports are
/// kept by index.
pub fn run_shards<W: ShardWork>(work: &W, partition: Partition, spec: ProgressSpec) -> Result<ShardRun<W::Report>> {
    let mut reports = BTreeMap::new();
    let (mut pending, mut skipped) = (Vec::new(), Vec::new());
    for i in (0..work.count()).filter(|&i| partition.includes(i)) {
        match work.finished(i).context(format!("shard {}", work.name(i)))? {
            Some(r) => {
                reports.insert(i, r);
                skipped.push(i);
            }
            None => pending.push(i),
        }
    }
    let inputs_now: u64 = pending.iter().map(|&i| work.inputs(i)).sum();
    let progress = Progress::new(spec.label, spec.unit, inputs_now * spec.units_per_input, spec.quiet || pending.is_empty());
    let done: Vec<(usize, Result<W::Report>)> = pending.par_iter().map(|&i| (i, run_guarded(work, i, &progress))).collect();
    progress.finish();
    for (i, r) in done {
        reports.insert(i, r.context(format!("shard {}", work.name(i)))?);
    }
    Ok(ShardRun { reports, done_now: pending, skipped, inputs_now })
}

/// Runs one shard; a panic inside it (the parquet crate panics on some corrupt pages whose
/// digest was taken after they broke) becomes an error of that shard, so the other shards'
/// work is kept and the run ends with exit status 2 naming it.
fn run_guarded<W: ShardWork>(work: &W, shard: usize, progress: &Progress) -> Result<W::Report> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work.run(shard, progress))) {
        Ok(r) => r,
        Err(p) => {
            let what = p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned());
            Err(crate::error::Error::data(format!(
                "reading it failed inside a decoder ({}); the file is corrupt: make it again",
                what.unwrap_or_else(|| "a panic".into())
            )))
        }
    }
}

/// The reports of every planned shard in shard order, or the names of the shards that are not
/// finished (what merge refuses to summarise without); an error for a shard another run wrote.
pub fn finished_all<S: Shards>(shards: &S) -> Result<std::result::Result<Vec<S::Report>, Vec<String>>> {
    let (mut done, mut missing) = (Vec::new(), Vec::new());
    for i in 0..shards.count() {
        match shards.finished(i).context(format!("shard {}", shards.name(i)))? {
            Some(r) => done.push(r),
            None => missing.push(shards.name(i)),
        }
    }
    Ok(if missing.is_empty() { Ok(done) } else { Err(missing) })
}

/// Writes `rejections<suffix>.tsv` and `summary<suffix>.json` of a run into `out` (the
/// partition's suffix; none for a whole run or a merge) and returns the exit status: 0 when
/// nothing was rejected, else 1.
pub fn write_run_files<T: Serialize>(out: &Path, partition: Partition, rejections: &[Rejection], summary: &T) -> Result<i32> {
    let suffix = partition.suffix();
    write_atomic(&out.join(format!("rejections{suffix}.tsv")), rejections_tsv(rejections).as_bytes())?;
    write_atomic(&out.join(format!("summary{suffix}.json")), &pretty_json(summary)?)?;
    Ok(if rejections.is_empty() { 0 } else { 1 })
}

/// The rejection list as TSV text.
pub fn rejections_tsv(rejections: &[Rejection]) -> String {
    let mut tsv = String::from(Rejection::TSV_HEADER);
    tsv.push('\n');
    for r in rejections {
        tsv.push_str(&r.tsv_row());
        tsv.push('\n');
    }
    tsv
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// Six shards; 1 and 4 finished earlier; shard 3 fails; each records its index.
    struct Toy {
        ran: Mutex<Vec<usize>>,
        /// Shard 5 panics, as a decoder does on some corrupt pages.
        panics: bool,
    }

    impl Shards for Toy {
        type Report = usize;
        fn count(&self) -> usize {
            6
        }
        fn name(&self, shard: usize) -> String {
            format!("s{shard}")
        }
        fn finished(&self, shard: usize) -> Result<Option<usize>> {
            Ok([1, 4].contains(&shard).then_some(100 + shard))
        }
    }

    impl ShardWork for Toy {
        fn inputs(&self, shard: usize) -> u64 {
            shard as u64
        }
        fn run(&self, shard: usize, progress: &Progress) -> Result<usize> {
            self.ran.lock().unwrap().push(shard);
            progress.inc(self.inputs(shard));
            match shard {
                3 => Err(crate::error::Error::data("broken")),
                5 if self.panics => panic!("Num of bytes exceed MAX_VLQ_BYTE_LEN"),
                _ => Ok(shard),
            }
        }
    }

    fn spec() -> ProgressSpec {
        ProgressSpec { label: "toy", unit: "inputs", units_per_input: 1, quiet: true }
    }

    #[test]
    fn a_panicking_shard_is_an_error_naming_it() {
        let toy = Toy { ran: Mutex::new(Vec::new()), panics: true };
        let err = run_shards(&toy, Partition { index: 2, count: 3 }, spec()).unwrap_err().to_string();
        assert!(err.starts_with("shard s5: reading it failed inside a decoder (Num of bytes exceed MAX_VLQ_BYTE_LEN)"), "{err}");
        let mut ran = toy.ran.lock().unwrap().clone();
        ran.sort();
        assert_eq!(ran, [2, 5], "the other shard of the partition was done");
    }

    #[test]
    fn a_partition_skips_finished_shards_and_keeps_shard_order() {
        let toy = Toy { ran: Mutex::new(Vec::new()), panics: false };
        let run = run_shards(&toy, Partition { index: 1, count: 3 }, spec()).unwrap();
        assert_eq!(run.reports.into_iter().collect::<Vec<_>>(), [(1, 101), (4, 104)], "shards 1 and 4 are this partition's");
        assert!(run.done_now.is_empty() && toy.ran.lock().unwrap().is_empty());
        let run = run_shards(&toy, Partition { index: 2, count: 3 }, spec()).unwrap();
        assert_eq!((run.done_now, run.skipped, run.inputs_now), (vec![2, 5], vec![], 7));
        assert_eq!(run.reports.into_iter().collect::<Vec<_>>(), [(2, 2), (5, 5)]);
    }

    #[test]
    fn a_failed_shard_is_named_and_merge_lists_the_missing() {
        let toy = Toy { ran: Mutex::new(Vec::new()), panics: false };
        let err = run_shards(&toy, Partition::WHOLE, spec()).unwrap_err().to_string();
        assert!(err.starts_with("shard s3: ") && err.contains("broken"), "{err}");
        assert_eq!(finished_all(&toy).unwrap().unwrap_err(), ["s0", "s2", "s3", "s5"]);
    }
}
