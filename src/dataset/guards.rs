//! What is checked about a directory given as one dataset's that holds another dataset's
//! inputs (the wrong flag): kept here, beside the readers and asked before any of them lists
//! its inputs ([`super::DatasetSource::list_inputs`]), so that no reader names a sibling. Each
//! refusal says which flag takes the directory instead.

use std::path::Path;

use super::DatasetKind;
use super::av2::ScenarioFolder;
use crate::error::Error;

/// The refusal of `dir`, given as `kind`'s, where it holds another dataset's inputs: Argoverse 2
/// scenario folders and no CSV in a directory given as Argoverse 1's; Argoverse 1 CSVs in one
/// given as Argoverse 2's (one directory, one dataset). None where nothing is amiss.
pub(super) fn wrong_dataset(kind: DatasetKind, dir: &Path) -> Option<Error> {
    let csvs = crate::util::fs::list_file_names(dir, ".csv").unwrap_or_default();
    match kind {
        DatasetKind::Argoverse1 if csvs.is_empty() && holds_scenario_folders(dir) => Some(Error::usage(format!(
            "--csv-dir {}: no .csv files (it holds Argoverse 2 scenario folders: give it as --scenario-dir)",
            dir.display()
        ))),
        DatasetKind::Argoverse2 if !csvs.is_empty() => Some(Error::usage(format!(
            "--scenario-dir {}: holds Argoverse 1 CSVs ({}, {} in all) besides scenario folders; one directory, one dataset: give AV1 with --csv-dir and --map-dir",
            dir.display(),
            csvs[0],
            csvs.len()
        ))),
        _ => None,
    }
}

/// Whether a directory holds a folder `<id>/` with a `scenario_<id>.parquet` (Argoverse 2's
/// layout, [`ScenarioFolder`]).
fn holds_scenario_folders(dir: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else { return false };
    entries.flatten().any(|e| ScenarioFolder::at(&e.path()).scenario_path().is_file())
}

#[cfg(test)]
mod tests {
    use super::super::DatasetSource;

    #[test]
    fn a_directory_of_the_other_dataset_is_refused_naming_the_flag_it_needs() {
        let dir = std::env::temp_dir().join(format!("htkit-guards-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("val/abc")).unwrap();
        std::fs::write(dir.join("val/abc/scenario_abc.parquet"), "").unwrap();
        let av1 = DatasetSource::argoverse1(dir.join("val"), dir.clone());
        assert!(
            av1.list_inputs()
                .unwrap_err()
                .to_string()
                .contains("no .csv files (it holds Argoverse 2 scenario folders: give it as --scenario-dir)")
        );
        assert_eq!(DatasetSource::argoverse2(dir.join("val")).list_inputs().unwrap(), ["abc"]);
        std::fs::write(dir.join("val/1.csv"), "").unwrap();
        let e = DatasetSource::argoverse2(dir.join("val")).list_inputs().unwrap_err().to_string();
        assert!(e.contains("holds Argoverse 1 CSVs (1.csv, 1 in all)") && e.contains("--csv-dir"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
