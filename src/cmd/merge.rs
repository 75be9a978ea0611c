//! `htkit merge`: the single-run outputs of a run split over `--partition i/n`.
pub const ABOUT: &str = "\
After a preprocess, label or eval run split over --partition i/n (a Slurm array, a Kubernetes
Indexed Job), writes what one run over everything would have written: for a preprocess or label
output, summary.json and rejections.tsv of all shards (the counts and rejections of a single
run, in the same order, rebuilt from the shards' reports); for an eval --out holding parts
(eval.part-i-of-n.json), the report of all parts, equal to a single run's to the last bit except
the timings and the thread count. The part files are kept.";

/// The synopsis (clap prints it after "Usage:").
pub const USAGE: &str = "\
htkit merge <dir> [--scenes <dir>] [--quiet]";

pub const DETAILS: &str = "\
<dir> is the --out of the partitioned run (for label, its label directory, by default
<scenes>/labels). --scenes: the preprocess output of a label directory, when the path its
manifest recorded does not hold from here.

Examples:
    htkit merge out/train                  # after preprocess --partition i/16, i = 0..15
    htkit merge out/train/labels           # after label --partition i/16
    htkit merge out/report                 # after eval --partition i/4 --out out/report

Exit status: 0 merged; 1 merged, some inputs or shards were rejected (listed in
rejections.tsv); 2 not merged: a shard or part is not finished (named), or parts of
different runs are side by side.";

use clap::Args as ClapArgs;
use std::path::PathBuf;

use crate::error::Result;
use crate::jobs::merge;

#[derive(ClapArgs, Debug, Clone)]
#[command(about = "Merge the parts of a partitioned preprocess, label or eval run", long_about = ABOUT, override_usage = USAGE, after_long_help = DETAILS)]
pub struct Args {
    /// Output directory of the partitioned run
    pub dir: PathBuf,
    /// Preprocess output of a label directory (default: the one its manifest names)
    #[arg(long)]
    pub scenes: Option<PathBuf>,
    /// No summary on stderr
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: &Args) -> Result<i32> {
    merge::run(&args.dir, args.scenes.as_deref(), args.quiet)
}
