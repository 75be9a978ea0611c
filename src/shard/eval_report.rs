//! `report.json` of an eval run as types: what was scored (`config`), on what (`data`), by
//! which models (`models`), and the figures (`results`). A run on scene shards records the
//! same [`ModelsConfig`], [`ScenesData`] and [`ModelRecord`]s in its parts
//! ([`super::eval_part::EvalIdentity`]); a scored file records [`FileConfig`] and
//! [`PredictionsData`] or [`SubmissionData`]. Every object is written with its keys in name
//! order ([`in_key_order`]), as earlier versions wrote them.

use serde::{Deserialize, Serialize};

use crate::dataset::DatasetKind;
use crate::eval::report::RunResult;
use crate::eval::scoring::AgentSelection;
use crate::timebase::TimeBase;
use crate::util::fs::in_key_order;

/// What the models of a run on scene shards were scored with (report.json's `config`, less
/// the thread count, which parts of one job may differ in).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelsConfig {
    pub agents: AgentSelection,
    pub seed: u64,
    pub seeds: u64,
    pub skip_parked: bool,
    /// `clean`, then each noise level's label (`po=0.05`).
    pub levels: Vec<String>,
    pub miss_threshold_m: f64,
    pub top_k: usize,
    pub lane_threshold: f64,
}

/// What a scored file was scored with (report.json's `config`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileConfig {
    /// The `--agents` selection of a submission, `as given` for htkit predictions.
    pub agents: String,
    pub threads: usize,
    pub miss_threshold_m: f64,
    pub top_k: usize,
}

/// What identifies the data of a run on scene shards whatever path named it: the dataset, its
/// time base and the identity hashes of the scene and label manifests.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataKey {
    pub dataset: DatasetKind,
    pub time_base: TimeBase,
    pub scenes_identity_sha256: String,
    pub labels_identity_sha256: Option<String>,
}

/// The data of a run on scene shards (report.json's `data`): its [`DataKey`] and the paths it
/// was named by, with the hashes of the manifest files there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenesData {
    #[serde(flatten)]
    pub key: DataKey,
    pub scenes: String,
    pub scenes_manifest_sha256: Option<String>,
    pub labels: Option<String>,
    pub labels_manifest_sha256: Option<String>,
}

/// The data of a scored file of htkit predictions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictionsData {
    pub predictions: String,
    pub predictions_sha256: Option<String>,
    /// `--scenes`, when the ground truth came from there.
    pub scenes: Option<String>,
    pub scenes_manifest_sha256: Option<String>,
}

/// The data of a scored challenge submission: the file, what it held, and the scene shards it
/// was checked and scored against.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubmissionData {
    pub predictions: String,
    /// The submission's format (`av2_submission`).
    pub predictions_format: String,
    pub predictions_sha256: Option<String>,
    pub scenarios: usize,
    /// Forecast tracks that `--agents` does not select.
    pub tracks_not_scored: usize,
    pub dataset: DatasetKind,
    pub time_base: TimeBase,
    pub scenes: String,
    pub scenes_manifest_sha256: Option<String>,
    pub scenes_identity_sha256: String,
}

/// One scored model, as report.json lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ModelRecord {
    /// An ONNX file: its path, SHA-256 and where it ran.
    Onnx { name: String, file: String, sha256: String, device: String },
    /// A built-in baseline (`cv`, `cyra`).
    Builtin { name: String, builtin: bool },
    /// A file of predictions, named after the file (`format`: a challenge submission's).
    Predictions {
        name: String,
        predictions: bool,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        format: Option<String>,
    },
}

/// A config with the thread count of the run that wrote the report.
#[derive(Debug, Serialize)]
pub struct Threaded<'a, C> {
    #[serde(flatten)]
    pub config: &'a C,
    pub threads: usize,
}

/// `report.json`.
#[derive(Debug, Serialize)]
pub struct ReportFile<'a, C, D> {
    pub htkit_version: &'static str,
    pub config: C,
    pub data: &'a D,
    pub models: &'a [ModelRecord],
    pub results: &'a [RunResult],
}

impl<C: Serialize, D: Serialize> ReportFile<'_, C, D> {
    /// The file's bytes: pretty JSON, every object's keys in name order.
    pub fn to_json(&self) -> crate::error::Result<Vec<u8>> {
        struct Sorted<'b, T>(&'b T);
        impl<T: Serialize> Serialize for Sorted<'_, T> {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                in_key_order(self.0, s)
            }
        }
        crate::util::fs::pretty_json(&Sorted(self))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_records_read_back_as_the_kind_written() {
        let records = [
            ModelRecord::Onnx { name: "m".into(), file: "m.onnx".into(), sha256: "ab".into(), device: "cpu".into() },
            ModelRecord::Builtin { name: "cv".into(), builtin: true },
            ModelRecord::Predictions { name: "p.parquet".into(), predictions: true, format: None },
            ModelRecord::Predictions { name: "s.parquet".into(), predictions: true, format: Some("av2_submission".into()) },
        ];
        for r in &records {
            let v = serde_json::to_value(r).unwrap();
            assert_eq!(&serde_json::from_value::<ModelRecord>(v).unwrap(), r);
        }
        assert_eq!(serde_json::to_string(&records[1]).unwrap(), r#"{"name":"cv","builtin":true}"#);
        assert_eq!(serde_json::to_string(&records[2]).unwrap(), r#"{"name":"p.parquet","predictions":true}"#);
    }

    #[test]
    fn a_report_is_written_with_its_keys_in_name_order() {
        let data = PredictionsData { predictions: "p".into(), predictions_sha256: None, scenes: None, scenes_manifest_sha256: None };
        let config = FileConfig { agents: "as given".into(), threads: 2, miss_threshold_m: 2.0, top_k: 6 };
        let file = ReportFile { htkit_version: "0", config, data: &data, models: &[], results: &[] };
        let text = String::from_utf8(file.to_json().unwrap()).unwrap();
        let keys: Vec<usize> = [
            "\"config\"",
            "\"agents\"",
            "\"miss_threshold_m\"",
            "\"threads\"",
            "\"top_k\"",
            "\"data\"",
            "\"htkit_version\"",
            "\"models\"",
            "\"results\"",
        ]
        .iter()
        .map(|k| text.find(k).unwrap())
        .collect();
        assert!(keys.windows(2).all(|w| w[0] < w[1]), "{text}");
    }
}
