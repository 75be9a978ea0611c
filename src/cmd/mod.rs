//! The command layer: one module per subcommand, each opening with its usage text. A command
//! parses its arguments, loads the config and hands a job to [`crate::jobs`]; it holds no stage
//! logic and never calls another command.
pub mod check;
pub mod eval;
pub mod label;
pub mod merge;
pub mod preprocess;
pub mod schema;
pub mod show;

use clap::Args as ClapArgs;
use std::path::{Path, PathBuf};

use crate::config::Config;
use crate::dataset::DatasetSource;
use crate::error::{Error, Result};

/// Where a run's inputs are, shared by preprocess and check: an Argoverse 1 CSV directory
/// (with, for preprocess, its map directory), an Argoverse 2 split directory or a WOMD
/// directory of Scenario TFRecord files.
#[derive(ClapArgs, Debug, Clone, Default)]
pub struct InputArgs {
    /// Argoverse 1: directory of forecasting CSVs (<sequence_id>.csv)
    #[arg(long)]
    pub csv_dir: Option<PathBuf>,
    /// Argoverse 1: directory with pruned_argoverse_<CITY>_<ID>_vector_map.xml
    #[arg(long)]
    pub map_dir: Option<PathBuf>,
    /// Argoverse 2: split directory of scenario folders (<id>/scenario_<id>.parquet + log_map_archive_<id>.json)
    #[arg(long, conflicts_with_all = ["csv_dir", "map_dir"])]
    pub scenario_dir: Option<PathBuf>,
    /// WOMD: directory of Scenario TFRecord files (*.tfrecord, *.tfrecord-NNNNN-of-NNNNN), many scenarios per file
    #[arg(long)]
    pub tfrecord_dir: Option<PathBuf>,
}

/// The refusal of WOMD's flag given with another dataset's (help text: it names the flags).
pub const WOMD_ALONE: &str = "--tfrecord-dir (WOMD) takes no --csv-dir, --map-dir or --scenario-dir: one dataset per run";

/// The refusal of a run without input flags (help text: it names the flags).
pub const NO_INPUT: &str = "no input: give --csv-dir <dir> --map-dir <dir> (Argoverse 1), --scenario-dir <dir> (Argoverse 2) \
or --tfrecord-dir <dir> (WOMD)";

impl InputArgs {
    /// The dataset named; `needs_maps`: Argoverse 1 needs --map-dir too.
    pub fn source(&self, needs_maps: bool) -> Result<DatasetSource> {
        if let Some(dir) = &self.tfrecord_dir {
            if self.csv_dir.is_some() || self.map_dir.is_some() || self.scenario_dir.is_some() {
                return Err(Error::usage(WOMD_ALONE));
            }
            return Ok(DatasetSource::womd(dir.clone()));
        }
        match (&self.csv_dir, &self.map_dir, &self.scenario_dir) {
            (None, None, Some(dir)) => Ok(DatasetSource::argoverse2(dir.clone())),
            (Some(csv), Some(map), None) => Ok(DatasetSource::argoverse1(csv.clone(), map.clone())),
            (Some(csv), None, None) if !needs_maps => Ok(DatasetSource::argoverse1(csv.clone(), PathBuf::new())),
            (Some(_), None, None) => Err(Error::usage("--csv-dir needs --map-dir (the Argoverse 1 city maps)")),
            (None, Some(_), None) => Err(Error::usage("--map-dir needs --csv-dir (Argoverse 1); Argoverse 2 takes --scenario-dir alone")),
            _ if self.scenario_dir.is_some() => {
                Err(Error::usage("--scenario-dir (Argoverse 2) takes no --csv-dir or --map-dir (Argoverse 1): one dataset per run"))
            }
            _ => Err(Error::usage(NO_INPUT)),
        }
    }
}

/// The thresholds: the defaults, overridden by `--config` when given.
pub(crate) fn load_config(path: Option<&Path>) -> Result<Config> {
    Config::load(path)
}
