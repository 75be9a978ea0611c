//! `htkit preprocess`: Argoverse 1 CSVs + vector maps, Argoverse 2 scenarios + their maps, or
//! WOMD Scenario TFRecords → Parquet scene shards.
pub const ABOUT: &str = "\
Turns Argoverse 1 forecasting CSVs and the city vector maps, Argoverse 2 scenario folders
(each scenario's Parquet and its local map JSON), or WOMD Scenario TFRecord files (many
scenarios per file, each with its map), into Parquet scene shards
(one row per sequence: agents, lane vectors and the 16 lane-graph relations of the paper's Table 1; every field: schemas/README.md).";

/// The synopsis (clap prints it after "Usage:").
pub const USAGE: &str = "\
htkit preprocess --csv-dir <dir> --map-dir <dir> --out <dir> [--label]  (Argoverse 1)
       htkit preprocess --scenario-dir <dir> --out <dir> [--label]              (Argoverse 2)
       htkit preprocess --tfrecord-dir <dir> --out <dir> [--label]              (WOMD)
                        [--split <name>] [--partition i/n] [--threads N] [--config htkit.toml]";

pub const DETAILS: &str = "\
Argoverse 1: --csv-dir holds <sequence_id>.csv files, --map-dir the two city vector maps.
Argoverse 2: --scenario-dir is a split directory (train, val, test) of scenario folders
<id>/scenario_<id>.parquet + <id>/log_map_archive_<id>.json; each scenario has its own map, and a
scenario whose map is missing or malformed is rejected with its reason while the others go on.
WOMD: --tfrecord-dir is a split directory of Scenario TFRecord files (*.tfrecord,
*.tfrecord-NNNNN-of-NNNNN); every record is a scene <split>/<scenario_id>, one shard per file
(output.scenes_per_shard does not apply; the manifest says so in shard_plan), and a corrupt
record is a rejection naming the file and the record index while the others go on.
Scenes have the dataset's time base (AV1 20 + 30 frames, AV2 50 + 60 steps, WOMD 11 + 80 steps
of 0.1 s), recorded in the manifest and every shard; one output directory holds one dataset.

Writes <out>/scenes-NNNNN.parquet (consecutive blocks of `output.scenes_per_shard` inputs in a
stable order; WOMD one file each), one <out>/scenes-NNNNN.report.json per shard (its rejected inputs, its size and
CRC-32, checked by every reader), manifest.json (config, map hashes, htkit version, the input
files of each shard), rejections.tsv and summary.json.
Rerunning with the same arguments redoes only the shards that are not finished. With
--partition i/n only shards i, i+n, i+2n, ... are done, so n jobs together equal one run;
`htkit merge <out>` then writes the summary and rejections of all of them.

A directory that has grown since the last run (new sequences arrived) gets new shards for the
inputs no shard holds yet, after the others; finished shards are never rewritten. An input of a
finished shard that is gone, or another config or split, is refused: use another --out. The
partitions of one run plan the same shards: the first to start adds the new inputs, the others
take its plan, and inputs that arrive in between wait for the next run.
The manifest records each input file's size and modification time (a stat, not a digest); an
input of a finished shard edited in place since is named in a warning and the shard is kept as
it was read: remove the shard and its report to read it again. Every shard carries its run's
identity (htkit.run_identity, and in its report): a shard copied in from another run (another
config) is refused by every reader and by reruns, naming it and what differs.

--label also labels every scene in the same pass, as `htkit label --scenes <out>` would: it
writes the same files into <out>/labels (with the [label] thresholds of --config) without
reading the scenes back. Labels can still be redone later with `htkit label`.

Examples (the sample data beside the repository):
    htkit preprocess --csv-dir ../shared/data/argoverse1/csv/numbered_1_to_200 \\
        --map-dir ../shared/data/argoverse1/maps/derived_vector_maps --out out/numbered_1_to_200 --label
    htkit preprocess --scenario-dir ../shared/data/argoverse2 --out out/argoverse2 --label
    htkit preprocess --tfrecord-dir ../shared/data/womd --out out/womd --label

Exit status: 0 all inputs became scenes; 1 finished, some inputs rejected (listed);
2 the run could not be done (bad arguments, malformed map, output not writable, inputs of
finished shards gone). scripts/slurm/*.sbatch and scripts/nightly.sh map 1 to 0 for schedulers.";

use clap::Args as ClapArgs;
use std::path::PathBuf;

use crate::error::Result;
use crate::jobs::Partition;
use crate::jobs::preprocess::{self, PreprocessJob};

#[derive(ClapArgs, Debug, Clone)]
#[command(about = "Argoverse 1 or 2 sequences + HD maps, or WOMD TFRecords → Parquet scene shards", long_about = ABOUT, override_usage = USAGE, after_long_help = DETAILS)]
pub struct Args {
    #[command(flatten)]
    pub input: super::InputArgs,
    /// Output directory
    #[arg(long)]
    pub out: PathBuf,
    /// Split name used in scene ids (default: the input directory's name, or its parent's for AV1's .../data)
    #[arg(long)]
    pub split: Option<String>,
    /// Process only shards i, i+n, ... of n
    #[arg(long, value_parser = Partition::parse, default_value = "0/1")]
    pub partition: Partition,
    /// Worker threads (0: one per core)
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// TOML file overriding the default thresholds
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also label every scene in the same pass (into <out>/labels, as `htkit label` would)
    #[arg(long)]
    pub label: bool,
    /// No progress output, no summary on stderr
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: &Args) -> Result<i32> {
    let cfg = super::load_config(args.config.as_deref())?;
    let job = PreprocessJob {
        source: args.input.source(true)?,
        out: args.out.clone(),
        split: args.split.clone(),
        partition: args.partition,
        threads: args.threads,
        label: args.label,
        quiet: args.quiet,
    };
    preprocess::run(&job, &cfg)
}
