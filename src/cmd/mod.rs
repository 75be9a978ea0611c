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

use std::path::Path;

use crate::config::Config;
use crate::error::Result;

/// The thresholds: the defaults, overridden by `--config` when given.
pub(crate) fn load_config(path: Option<&Path>) -> Result<Config> {
    Config::load(path)
}
