//! What a reader checks about a directory given as its dataset's that belongs to another
//! dataset's layout: kept here, beside the readers, so that no reader names a sibling. Each
//! guard says which flag takes the directory instead.

use std::path::Path;

use super::DatasetKind;
use super::av2::ScenarioFolder;
use crate::error::{Error, Result};

/// What to add to "no inputs of `kind`" when the directory `dir` holds another dataset's
/// inputs: Argoverse 2 scenario folders in a directory given as Argoverse 1's.
pub(super) fn other_dataset_hint(dir: &Path, kind: DatasetKind) -> &'static str {
    match kind {
        DatasetKind::Argoverse1 if holds_scenario_folders(dir) => " (it holds Argoverse 2 scenario folders: give it as --scenario-dir)",
        _ => "",
    }
}

/// Refuses a directory given as `kind`'s that also holds another dataset's inputs (one
/// directory, one dataset): Argoverse 1 CSVs in an Argoverse 2 split directory.
pub(super) fn refuse_other_dataset_files(dir: &Path, kind: DatasetKind) -> Result<()> {
    if kind != DatasetKind::Argoverse2 {
        return Ok(());
    }
    let csvs = crate::util::fs::list_file_names(dir, ".csv")?;
    match csvs.first() {
        None => Ok(()),
        Some(first) => Err(Error::usage(format!(
            "--scenario-dir {}: holds Argoverse 1 CSVs ({first}, {} in all) besides scenario folders; one directory, one dataset: give AV1 with --csv-dir and --map-dir",
            dir.display(),
            csvs.len()
        ))),
    }
}

/// Whether a directory holds a folder `<id>/` with a `scenario_<id>.parquet` (Argoverse 2's
/// layout, [`ScenarioFolder`]).
fn holds_scenario_folders(dir: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else { return false };
    entries.flatten().any(|e| ScenarioFolder::at(&e.path()).scenario_path().is_file())
}
