//! `htkit check`: read and validate CSVs only (no maps, no output). The floor of preprocess.
pub const USAGE: &str = "\
Reads and validates every Argoverse 1 CSV of a directory, in parallel, and reports what
preprocess would reject at the reading stage. Nothing is written. Its throughput is the
floor that preprocess is measured against (scripts/bench.sh).

Usage:
    htkit check --csv-dir <dir> [--threads N]

Exit status: 0 every file reads; 1 some files are rejected (listed); 2 bad arguments.";

use clap::Args as ClapArgs;
use rayon::prelude::*;
use std::path::PathBuf;

use crate::batch;
use crate::progress::Progress;
use crate::sequence::read_sequence;

#[derive(ClapArgs, Debug, Clone)]
#[command(about = "Read and validate AV1 CSVs only (the parse floor)", long_about = USAGE)]
pub struct Args {
    /// Directory of AV1 forecasting CSVs
    #[arg(long)]
    pub csv_dir: PathBuf,
    /// Worker threads (0: one per core)
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: &Args) -> Result<i32, String> {
    let pool = batch::thread_pool(args.threads)?;
    let start = std::time::Instant::now();
    let inputs = batch::list_inputs(&args.csv_dir, ".csv")?;
    let progress = Progress::new("check", "sequences", inputs.len() as u64, args.quiet);
    let results: Vec<Result<usize, crate::rejection::Rejection>> = pool.install(|| {
        inputs
            .par_iter()
            .map(|p| {
                let r = read_sequence(p).map(|s| s.tracks.len());
                progress.inc(1);
                r
            })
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
    eprintln!(
        "check: {} files, {} read ({} tracks), {} rejected, {:.2} s, {:.0} sequences/s, {} threads{}",
        inputs.len(),
        inputs.len() - rejected,
        tracks,
        rejected,
        secs,
        inputs.len() as f64 / secs.max(1e-9),
        pool.current_num_threads(),
        batch::peak_rss_bytes().map(|b| format!(", peak memory {:.0} MiB", b as f64 / 1048576.0)).unwrap_or_default()
    );
    Ok(if rejected == 0 { 0 } else { 1 })
}
