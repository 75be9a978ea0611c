//! The datasets htkit reads, as a type: the one place where a dataset's name is spelled and
//! where what differs between datasets above the readers is decided (its time base, its
//! challenge's submission format and horizon, whether its maps have drawables besides their
//! lanes). Manifests, shard and model metadata name a dataset by [`DatasetKind::name`] (serde:
//! `argoverse1`, `argoverse2`, `womd`); every layer above reads the kind, never a string.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

use crate::map::MapDrawables;
use crate::rejection::Rejection;
use crate::timebase::TimeBase;

/// A dataset htkit reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum DatasetKind {
    /// Argoverse 1 motion forecasting ([`super::av1`]).
    #[serde(rename = "argoverse1")]
    Argoverse1,
    /// Argoverse 2 motion forecasting ([`super::av2`]).
    #[serde(rename = "argoverse2")]
    Argoverse2,
    /// Waymo Open Motion Dataset, Scenario TFRecords ([`super::womd`]).
    #[serde(rename = "womd")]
    Womd,
}

/// A challenge's submission file: its format and how many future steps a forecast holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Challenge {
    pub format: ChallengeFormat,
    /// Future steps of every forecast trajectory.
    pub horizon: usize,
}

/// The file formats of the challenges' submissions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChallengeFormat {
    /// Argoverse 2: one Parquet, a row per (scenario, track, mode) (docs/reference.md §6.3).
    Av2Parquet,
    /// WOMD's motion-prediction challenge: a `.tar.gz` of `MotionChallengeSubmission`
    /// protocol buffers (docs/reference.md §7.7; [`super::motion_submission`]).
    MotionProto,
}

impl DatasetKind {
    /// Every dataset, in the order they are listed to a user.
    pub const ALL: [DatasetKind; 3] = [DatasetKind::Argoverse1, DatasetKind::Argoverse2, DatasetKind::Womd];

    /// The name in manifests, shard metadata and model metadata.
    pub fn name(self) -> &'static str {
        match self {
            DatasetKind::Argoverse1 => super::av1::NAME,
            DatasetKind::Argoverse2 => super::av2::NAME,
            DatasetKind::Womd => super::womd::NAME,
        }
    }

    /// The kind named `name` ([`Self::name`]), if any.
    pub fn from_name(name: &str) -> Option<DatasetKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Steps of history and future and the tick of every sequence of the dataset.
    /// Whether the dataset's scenes carry the detail columns (`shard::schema::SCENE_DETAIL_COLUMNS`:
    /// challenge roles, boxes, lane details): WOMD's do.
    pub fn has_scene_details(self) -> bool {
        matches!(self, DatasetKind::Womd)
    }

    pub fn time_base(self) -> TimeBase {
        match self {
            DatasetKind::Argoverse1 => super::av1::TIME_BASE,
            DatasetKind::Argoverse2 => super::av2::TIME_BASE,
            DatasetKind::Womd => super::womd::TIME_BASE,
        }
    }

    /// The dataset's challenge submission, where htkit writes one (Argoverse 2, WOMD); None
    /// where it does not (Argoverse 1: its leaderboard is retired).
    pub fn challenge(self) -> Option<Challenge> {
        match self {
            DatasetKind::Argoverse1 => None,
            DatasetKind::Argoverse2 => Some(Challenge { format: ChallengeFormat::Av2Parquet, horizon: super::av2::TIME_BASE.future_steps }),
            DatasetKind::Womd => Some(Challenge { format: ChallengeFormat::MotionProto, horizon: super::womd::TIME_BASE.future_steps }),
        }
    }

    /// Whether the dataset's maps have drawables besides their lanes ([`Self::map_drawables`]):
    /// Argoverse 2's do (crossings, drivable areas), WOMD's do (crosswalks, road lines and
    /// edges, stop signs, speed bumps, driveways, the lanes' road classes and signals, the
    /// tracks to predict); Argoverse 1's do not.
    pub fn has_map_drawables(self) -> bool {
        match self {
            DatasetKind::Argoverse1 => false,
            DatasetKind::Argoverse2 | DatasetKind::Womd => true,
        }
    }

    /// Whether one input file holds many scenes (WOMD: a TFRecord file of ~500 scenarios), so
    /// that a scene's drawables are looked for in the input files of its shard
    /// ([`Self::map_drawables`]'s `files`) rather than found by its sequence id alone.
    pub fn scenes_share_input_files(self) -> bool {
        matches!(self, DatasetKind::Womd)
    }

    /// What the map of scene `sequence_id` has besides its lanes (city frame), for pictures:
    /// read again from the input directory the manifest records, as the dataset lays it out.
    /// `files`: the input files the manifest lists for the scene's shard where the dataset's
    /// files hold many scenes ([`Self::scenes_share_input_files`]; empty: every input file of
    /// the directory is searched); ignored otherwise. Ok(None) where the dataset's maps have
    /// none; an error naming the file when it is not there any more or cannot be read.
    pub fn map_drawables(self, input_dir: &Path, sequence_id: &str, files: &[String]) -> Result<Option<MapDrawables>, Rejection> {
        match self {
            DatasetKind::Argoverse1 => Ok(None),
            DatasetKind::Argoverse2 => super::av2::map_drawables(input_dir, sequence_id).map(Some),
            DatasetKind::Womd => super::womd::drawables::find(input_dir, files, sequence_id).map(Some),
        }
    }
}

impl ChallengeFormat {
    /// The dataset whose challenge takes submissions in this format, with that challenge.
    pub fn dataset(self) -> (DatasetKind, Challenge) {
        let kind = match self {
            ChallengeFormat::Av2Parquet => DatasetKind::Argoverse2,
            ChallengeFormat::MotionProto => DatasetKind::Womd,
        };
        (kind, kind.challenge().expect("a challenge format is a dataset's challenge"))
    }

    /// The fields a forecast is keyed by: the scenario and track ids under the names of the
    /// dataset's own files (AV2: the Parquet columns; WOMD: the submission message's fields).
    pub const fn id_columns(self) -> [&'static str; 2] {
        match self {
            ChallengeFormat::Av2Parquet => [super::av2::scenario::REQUIRED[0], super::av2::scenario::REQUIRED[2]],
            ChallengeFormat::MotionProto => ["scenario_id", "object_id"],
        }
    }

    /// How a user names the format: "the AV2 challenge's Parquet", ….
    pub fn describe(self) -> &'static str {
        match self {
            ChallengeFormat::Av2Parquet => "the AV2 challenge's Parquet",
            ChallengeFormat::MotionProto => "the WOMD motion-prediction challenge's .tar.gz",
        }
    }

    /// The file name a submission is written as when a folder is given: `submission.parquet`,
    /// `submission.tar.gz`.
    pub fn file_name(self) -> &'static str {
        match self {
            ChallengeFormat::Av2Parquet => "submission.parquet",
            ChallengeFormat::MotionProto => "submission.tar.gz",
        }
    }

    /// Whether shards of `kind` with `future_steps` steps of future can be written in this
    /// format: the dataset's challenge takes it, at its horizon.
    pub fn takes(self, kind: DatasetKind, future_steps: usize) -> bool {
        kind.challenge().is_some_and(|c| c.format == self && c.horizon == future_steps)
    }
}

impl fmt::Display for DatasetKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kind_reads_back_from_its_name_in_json_and_text() {
        for k in DatasetKind::ALL {
            assert_eq!(DatasetKind::from_name(k.name()), Some(k));
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{}\"", k.name()));
            assert_eq!(serde_json::from_str::<DatasetKind>(&format!("\"{k}\"")).unwrap(), k);
        }
        assert_eq!(DatasetKind::Argoverse2.name(), "argoverse2");
        assert_eq!(DatasetKind::Womd.name(), "womd");
        assert_eq!(serde_json::to_string(&DatasetKind::Womd).unwrap(), "\"womd\"");
        assert_eq!(DatasetKind::from_name("waymo"), None);
        assert!(serde_json::from_str::<DatasetKind>("\"waymo\"").is_err());
    }

    #[test]
    fn what_differs_by_dataset_is_a_method_of_the_kind() {
        assert_eq!(DatasetKind::Argoverse1.time_base().future_steps, 30);
        assert_eq!(DatasetKind::Argoverse2.time_base().history_steps, 50);
        assert_eq!(DatasetKind::Argoverse1.challenge(), None);
        assert_eq!(DatasetKind::Argoverse2.challenge(), Some(Challenge { format: ChallengeFormat::Av2Parquet, horizon: 60 }));
        assert_eq!(ChallengeFormat::Av2Parquet.dataset().0, DatasetKind::Argoverse2);
        assert!(ChallengeFormat::Av2Parquet.takes(DatasetKind::Argoverse2, 60));
        assert!(!ChallengeFormat::Av2Parquet.takes(DatasetKind::Argoverse2, 30));
        assert!(!ChallengeFormat::Av2Parquet.takes(DatasetKind::Argoverse1, 60));
        assert!(DatasetKind::Argoverse2.has_map_drawables() && !DatasetKind::Argoverse1.has_map_drawables());
        assert!(DatasetKind::Argoverse1.map_drawables(Path::new("/nowhere"), "x", &[]).unwrap().is_none());
        assert!(DatasetKind::Womd.has_map_drawables() && DatasetKind::Womd.scenes_share_input_files());
        assert!(!DatasetKind::Argoverse2.scenes_share_input_files());
        assert!(DatasetKind::Womd.map_drawables(Path::new("/nowhere"), "x", &[]).is_err(), "no directory: said, not drawn");
        let womd = DatasetKind::Womd.time_base();
        assert_eq!((womd.history_steps, womd.future_steps, womd.t0(), womd.nominal_tick()), (11, 80, 10, 0.1));
        assert_eq!(DatasetKind::Womd.challenge(), Some(Challenge { format: ChallengeFormat::MotionProto, horizon: 80 }));
        assert_eq!(ChallengeFormat::MotionProto.dataset().0, DatasetKind::Womd);
        assert!(
            ChallengeFormat::MotionProto.takes(DatasetKind::Womd, 80) && !ChallengeFormat::MotionProto.takes(DatasetKind::Argoverse2, 60)
        );
    }
}
