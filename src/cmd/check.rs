//! `htkit check`: read and validate the sequences only (no maps, no output). The floor of
//! preprocess.
pub const ABOUT: &str = "\
Reads and validates every Argoverse 1 CSV of a directory, every Argoverse 2 scenario Parquet
of a split directory, or every record of the WOMD Scenario TFRecord files of a directory, in
parallel, and reports what preprocess would reject at the reading stage (maps are not read). Nothing is written. Its throughput is the
floor that preprocess is measured against (scripts/bench.sh).";

/// The synopsis (clap prints it after "Usage:").
pub const USAGE: &str = "\
htkit check --csv-dir <dir> | --scenario-dir <dir> | --tfrecord-dir <dir> [--threads N]";

pub const DETAILS: &str = "\
Example:
    htkit check --csv-dir ../shared/data/argoverse1/csv/numbered_1_to_200
    htkit check --scenario-dir ../shared/data/argoverse2
    htkit check --tfrecord-dir ../shared/data/womd

Exit status: 0 every file reads; 1 some files (WOMD: records) are rejected (listed); 2 bad arguments.";

use clap::Args as ClapArgs;

use crate::error::Result;
use crate::jobs::check;

#[derive(ClapArgs, Debug, Clone)]
#[command(about = "Read and validate AV1 CSVs, AV2 scenarios or WOMD records only (the parse floor)", long_about = ABOUT, override_usage = USAGE, after_long_help = DETAILS)]
pub struct Args {
    #[command(flatten)]
    pub input: super::InputArgs,
    /// Worker threads (0: one per core)
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: &Args) -> Result<i32> {
    check::run(&args.input.source(false)?, args.threads, args.quiet)
}
