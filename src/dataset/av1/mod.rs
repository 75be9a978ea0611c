//! Argoverse 1 motion forecasting (docs/reference.md §2.1, §2.2): one CSV per sequence
//! ([`csv`]) and one vector map per city ([`xml`]), read once per run and shared by every
//! sequence of that city.

pub mod csv;
pub mod xml;

use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::{Dataset, DatasetKind, Input, Inputs, Reads, one_read};
use crate::error::{Error, Result};
use crate::map::{CityMap, LaneMap, MapsIdentity};
use crate::rejection::{RejectKind, Rejection};
use crate::sequence::Sequence;
use crate::timebase::{Tick, TimeBase};

/// The dataset's name in manifests and shard metadata.
pub const NAME: &str = "argoverse1";

/// 20 history frames (t = -19 .. 0) and 30 future frames at an irregular tick: a frame is the
/// rank of a distinct timestamp, nominally 0.1 s apart.
pub const TIME_BASE: TimeBase = TimeBase { history_steps: 20, future_steps: 30, tick: Tick::ByRank { nominal_seconds: 0.1 } };

/// The cities of Argoverse 1 and their map ids.
pub const CITIES: [(&str, u32); 2] = [("PIT", 10314), ("MIA", 10316)];

/// The `*.csv` files of a directory (not recursive) in a stable order: numeric stems in numeric
/// order, then the rest by name.
pub fn list_inputs(csv_dir: &Path) -> Result<Vec<String>> {
    if !csv_dir.is_dir() {
        return Err(Error::usage(format!("--csv-dir {}: not a directory", csv_dir.display())));
    }
    let names = crate::util::fs::list_file_names(csv_dir, ".csv")?;
    if names.is_empty() {
        return Err(Error::usage(format!("--csv-dir {}: no .csv files", csv_dir.display())));
    }
    Ok(names)
}

/// Where the inputs of an Argoverse 1 run are: the CSV directory and the map directory (empty
/// where no map is read: `htkit check`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Av1Inputs {
    pub csv_dir: PathBuf,
    pub map_dir: PathBuf,
}

impl Inputs for Av1Inputs {
    fn kind(&self) -> DatasetKind {
        DatasetKind::Argoverse1
    }
    fn input_dir(&self) -> &Path {
        &self.csv_dir
    }
    fn list_inputs(&self) -> Result<Vec<String>> {
        list_inputs(&self.csv_dir)
    }
    fn input_files(&self, input: &str) -> Vec<String> {
        vec![input.to_string()]
    }
    fn default_split(&self) -> String {
        default_split(&self.csv_dir)
    }
    fn read_sequences(&self, input: &str) -> Box<dyn Iterator<Item = Result<Sequence, Rejection>> + Send + '_> {
        Box::new(std::iter::once(csv::read_sequence(&self.csv_dir.join(input))))
    }
    fn open(&self, overlap_distance: f64, _turn_threshold_deg: f64) -> Result<Box<dyn Dataset>> {
        Ok(Box::new(Av1::open(&self.csv_dir, &self.map_dir, overlap_distance)?))
    }
}

/// The split name: the CSV directory's name, or its parent's when it is the `data/` folder of
/// an Argoverse split (`train/data` → `train`).
pub fn default_split(csv_dir: &Path) -> String {
    let canon = csv_dir.canonicalize().unwrap_or_else(|_| csv_dir.to_path_buf());
    let name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
    match name(&canon) {
        Some(n) if n == "data" => canon.parent().and_then(name).unwrap_or(n),
        Some(n) => n,
        None => "data".to_string(),
    }
}

/// An opened Argoverse 1 split: the CSV directory and the city maps found.
pub struct Av1 {
    csv_dir: PathBuf,
    map_dir: PathBuf,
    /// Every city of [`CITIES`]: its map, or None when the map directory lacks it (its
    /// sequences are rejected).
    maps: BTreeMap<String, Option<Arc<LaneMap>>>,
    map_rejections: Vec<Rejection>,
}

impl Av1 {
    /// Reads the city maps of `map_dir` in parallel. A missing map is noted (its sequences
    /// are rejected); a malformed one is an error; none at all is an error.
    pub fn open(csv_dir: &Path, map_dir: &Path, overlap_distance: f64) -> Result<Av1> {
        if !map_dir.is_dir() {
            return Err(Error::usage(format!("--map-dir {}: not a directory", map_dir.display())));
        }
        let loaded: Vec<(String, Option<Result<LaneMap>>)> = CITIES
            .par_iter()
            .map(|&(city, id)| {
                let map =
                    xml::find_map_file(map_dir, city, id).map(|p| xml::read_city_map(&p, city, overlap_distance).map_err(Error::from));
                (city.to_string(), map)
            })
            .collect();
        let mut maps = BTreeMap::new();
        for (city, m) in loaded {
            maps.insert(city, m.transpose()?.map(Arc::new));
        }
        if maps.values().all(|m| m.is_none()) {
            return Err(Error::usage(format!(
                "--map-dir {}: no vector map found (expected {} or {})",
                map_dir.display(),
                xml::map_file_name("PIT", 10314),
                xml::map_file_name("MIA", 10316)
            )));
        }
        let map_rejections = maps.values().flatten().flat_map(|m| m.rejections.iter().cloned()).collect();
        Ok(Av1 { csv_dir: csv_dir.to_path_buf(), map_dir: map_dir.to_path_buf(), maps, map_rejections })
    }

    /// The map of a city, if the map directory has it.
    pub fn map(&self, city: &str) -> Option<&Arc<LaneMap>> {
        self.maps.get(city).and_then(Option::as_ref)
    }
}

impl Dataset for Av1 {
    fn kind(&self) -> DatasetKind {
        DatasetKind::Argoverse1
    }

    /// `{city: {file, sha256, counts} | null}` for every city.
    fn maps_identity(&self) -> MapsIdentity {
        let city = |m: &Arc<LaneMap>| CityMap {
            counts: m.counts.clone(),
            file: m.path().file_name().map(|n| n.to_string_lossy().into_owned()),
            sha256: m.source_sha256.clone(),
        };
        MapsIdentity::PerCity(self.maps.iter().map(|(name, m)| (name.clone(), m.as_ref().map(city))).collect())
    }

    fn map_rejections(&self) -> &[Rejection] {
        &self.map_rejections
    }

    fn input_path(&self, input: &str) -> PathBuf {
        self.csv_dir.join(input)
    }

    fn read<'a>(&'a self, input: &str) -> Reads<'a> {
        let input = input.to_string();
        one_read(move || self.read_one(&input))
    }
}

impl Av1 {
    /// The one scene of an input.
    fn read_one(&self, input: &str) -> Result<Input, Rejection> {
        let path = self.input_path(input);
        let sequence = csv::read_sequence(&path)?;
        let Some(map) = self.map(&sequence.city) else {
            let id = CITIES.iter().find(|(c, _)| *c == sequence.city).map_or(0, |c| c.1);
            return Err(Rejection::new(
                path.display().to_string(),
                RejectKind::MissingMap,
                format!(
                    "no vector map for {} in {} (expected {})",
                    sequence.city,
                    self.map_dir.display(),
                    xml::map_file_name(&sequence.city, id)
                ),
            ));
        };
        Ok(Input { sequence, map: map.clone(), map_sha256: None, record: None })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_split_is_the_directory_or_its_parent_for_data() {
        let dir = std::env::temp_dir().join(format!("htkit-av1-split-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("train/data")).unwrap();
        assert_eq!(default_split(&dir.join("train/data")), "train");
        assert_eq!(default_split(&dir.join("train")), "train");
        assert!(list_inputs(&dir.join("train")).unwrap_err().to_string().ends_with("no .csv files"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
