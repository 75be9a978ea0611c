//! `htkit label`: maneuver decisions and lane-decision ground truth for every agent.
pub const ABOUT: &str = "\
Labels every agent of every scene (paper Table 2; how each rule measures the motion: schemas/README.md): the maneuver decision S (yield +
stop), N (yield + nudge / lane change), D (yield + decrease speed), F (following), I (ignore),
U (too short or too broken to judge), with priority S > N > D > F > I, and the lane-decision
ground truth (the lane vectors the agent's future runs over). The rules work on cleaned
tracks (repeated positions of a moving object and impossible jumps become missing frames)
with 1 s least-squares speeds on the real timestamps; S agents still over the whole 5 s are
flagged `parked`. Each row names the rule that decided it.";

/// The synopsis (clap prints it after "Usage:").
pub const USAGE: &str = "\
htkit label --scenes <preprocess out dir> [--out <dir>] [--config htkit.toml]
                   [--partition i/n] [--threads N]
       htkit label --scenes <dir> --explain <scene id> [--config htkit.toml]";

pub const DETAILS: &str = "\
Writes <out>/labels-NNNNN.parquet for each scenes-NNNNN.parquet (one row per agent, keyed by
scene_id and agent_index), so relabelling with other thresholds never rewrites the scenes. The
default <out> is <scenes>/labels. Also manifest.json (the thresholds used, the scenes' identity
hash), a report per label shard (its counts, its size and CRC-32, and the digest of the scene
shard it was made from), summary.json (counts per class, yield share, U share,
positive:negative lane pairs, per city), rejections.tsv. Resumable and partitionable as
preprocess (`htkit merge <out>` after a partitioned run); after preprocess added shards to a
grown directory, a rerun labels only those. A scene shard whose checksum fails is listed as
bad_shard and the others are labelled.

--explain prints, for each agent of one scene, the cleaned quantities behind its label (the
lanes it drives with their time spans from t = 0, the nearest lane's brief flickers apart), the
rule that decided it and why each rule of higher priority did not.

Examples (after scripts/run_sample.sh):
    htkit label --scenes out/numbered_1_to_200 --out out/labels-again
    htkit label --scenes out/numbered_1_to_200 --explain numbered_1_to_200/1

Exit status: 0 every scene shard labelled; 1 some shards rejected (listed); 2 the run could
not be done.";

use clap::Args as ClapArgs;
use std::path::PathBuf;

use crate::error::Result;
use crate::jobs::Partition;
use crate::jobs::label::{self, LabelJob};

#[derive(ClapArgs, Debug, Clone)]
#[command(about = "Maneuver (S N D F I U) and lane-decision labels for every agent", long_about = ABOUT, override_usage = USAGE, after_long_help = DETAILS)]
pub struct Args {
    /// Output directory of `htkit preprocess`
    #[arg(long)]
    pub scenes: PathBuf,
    /// Output directory (default: <scenes>/labels)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// TOML file overriding the default thresholds
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Process only shards i, i+n, ... of n
    #[arg(long, value_parser = Partition::parse, default_value = "0/1")]
    pub partition: Partition,
    /// Worker threads (0: one per core)
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Print the measurements behind each agent's label in this scene, write nothing
    #[arg(long, value_name = "SCENE_ID")]
    pub explain: Option<String>,
    /// No progress output, no summary on stderr
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: &Args) -> Result<i32> {
    let cfg = super::load_config(args.config.as_deref())?;
    if let Some(id) = &args.explain {
        return label::explain(&args.scenes, id, &cfg);
    }
    let job = LabelJob {
        scenes: args.scenes.clone(),
        out: args.out.clone(),
        partition: args.partition,
        threads: args.threads,
        quiet: args.quiet,
    };
    label::run(&job, &cfg)
}
