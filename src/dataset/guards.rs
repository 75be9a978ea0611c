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
/// given as Argoverse 2's (one directory, one dataset); WOMD TFRecords and no CSV in one given
/// as Argoverse's; CSVs or scenario folders and no TFRecord in one given as WOMD's. None where
/// nothing is amiss.
pub(super) fn wrong_dataset(kind: DatasetKind, dir: &Path) -> Option<Error> {
    let csvs = crate::util::fs::list_file_names(dir, ".csv").unwrap_or_default();
    match kind {
        DatasetKind::Argoverse1 if csvs.is_empty() && holds_scenario_folders(dir) => Some(Error::usage(format!(
            "--csv-dir {}: no .csv files (it holds Argoverse 2 scenario folders: give it as --scenario-dir)",
            dir.display()
        ))),
        DatasetKind::Argoverse1 | DatasetKind::Argoverse2 if csvs.is_empty() && holds_tfrecords(dir) => Some(Error::usage(format!(
            "{} {}: holds WOMD TFRecord files ({}): give it as --tfrecord-dir",
            if kind == DatasetKind::Argoverse1 { "--csv-dir" } else { "--scenario-dir" },
            dir.display(),
            super::womd::list_inputs(dir).map(|n| n[0].clone()).unwrap_or_default()
        ))),
        DatasetKind::Womd if !holds_tfrecords(dir) && !csvs.is_empty() => Some(Error::usage(format!(
            "--tfrecord-dir {}: no TFRecord files (it holds Argoverse 1 CSVs such as {}: give it as --csv-dir with --map-dir)",
            dir.display(),
            csvs[0]
        ))),
        DatasetKind::Womd if !holds_tfrecords(dir) && holds_scenario_folders(dir) => Some(Error::usage(format!(
            "--tfrecord-dir {}: no TFRecord files (it holds Argoverse 2 scenario folders: give it as --scenario-dir)",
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

/// Whether a directory holds a WOMD TFRecord file ([`super::womd::list_inputs`]).
fn holds_tfrecords(dir: &Path) -> bool {
    super::womd::list_inputs(dir).is_ok()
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
        let e = DatasetSource::womd(dir.join("val")).list_inputs().unwrap_err().to_string();
        assert!(e.contains("no TFRecord files (it holds Argoverse 1 CSVs such as 1.csv: give it as --csv-dir"), "{e}");
        std::fs::remove_file(dir.join("val/1.csv")).unwrap();
        let e = DatasetSource::womd(dir.join("val")).list_inputs().unwrap_err().to_string();
        assert!(e.contains("(it holds Argoverse 2 scenario folders: give it as --scenario-dir)"), "{e}");
        std::fs::create_dir_all(dir.join("womd")).unwrap();
        std::fs::write(dir.join("womd/training.tfrecord-00000-of-00001"), "").unwrap();
        for s in [DatasetSource::argoverse1(dir.join("womd"), dir.clone()), DatasetSource::argoverse2(dir.join("womd"))] {
            let e = s.list_inputs().unwrap_err().to_string();
            assert!(e.contains("holds WOMD TFRecord files (training.tfrecord-00000-of-00001): give it as --tfrecord-dir"), "{e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
