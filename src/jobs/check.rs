//! The check job: read and validate a dataset's sequences only (no maps, no output), the floor
//! preprocess is measured against.

use rayon::prelude::*;

use super::progress::Progress;
use crate::dataset::DatasetSource;
use crate::error::Result;
use crate::rejection::Rejection;

/// Reads every input of `source` in parallel and prints what was rejected and the throughput;
/// returns the exit status (0 every input reads, 1 some rejected).
pub fn run(source: &DatasetSource, threads: usize, quiet: bool) -> Result<i32> {
    let pool = super::thread_pool(threads)?;
    let start = std::time::Instant::now();
    let inputs = source.list_inputs()?;
    let progress = Progress::new("check", "sequences", inputs.len() as u64, quiet);
    // Per input, the track count of each of its scenes (or why not), in order.
    let results: Vec<Result<usize, Rejection>> = pool.install(|| {
        inputs
            .par_iter()
            .map(|p| {
                let r: Vec<Result<usize, Rejection>> = source.read_sequences(p).map(|s| s.map(|s| s.tracks.len())).collect();
                progress.inc(1);
                r
            })
            .collect::<Vec<_>>()
            .into_iter()
            .flatten()
            .collect()
    });
    progress.finish();
    let secs = start.elapsed().as_secs_f64();
    let mut rejected = 0;
    let mut tracks = 0;
    for r in &results {
        match r {
            Ok(n) => tracks += n,
            Err(e) => {
                rejected += 1;
                eprintln!("rejected: {e}");
            }
        }
    }
    // A file of many scenes (WOMD) says how many it read; one scene per file reads as before.
    let read = results.len() - rejected;
    let scenes = if results.len() == inputs.len() { String::new() } else { format!(" ({} scenes)", results.len()) };
    eprintln!(
        "check: {} files{scenes}, {read} read ({} tracks), {} rejected, {:.2} s, {:.0} sequences/s, {} threads{}",
        inputs.len(),
        tracks,
        rejected,
        secs,
        results.len() as f64 / secs.max(1e-9),
        pool.current_num_threads(),
        super::peak_rss_bytes().map(|b| format!(", peak memory {:.0} MiB", b as f64 / 1048576.0)).unwrap_or_default()
    );
    Ok(if rejected == 0 { 0 } else { 1 })
}
