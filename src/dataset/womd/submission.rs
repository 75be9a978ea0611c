//! The motion-prediction challenge's submission message (`MotionChallengeSubmission` of
//! waymo-open-dataset's `protos/motion_submission.proto`, proto2, package
//! `waymo.open_dataset`), written by hand from its field numbers as htkit's own prost
//! messages, and its plain values ([`MotionSubmission`]) that the layers above read and
//! write (re-exported as `dataset::motion_submission`).
//!
//! One message is one member of a submission archive (docs/reference.md §7.7): the header
//! fields and a list of scenario predictions. For the motion-prediction challenge each
//! scenario holds `single_predictions`: per object to predict (by its object id) up to 6
//! scored trajectories of 16 points (`center_x`, `center_y`, world frame, at the scenario's
//! steps 15, 20, …, 90: every 5th step after the current one, 10) and a confidence. The
//! interaction challenge's `joint_prediction` is recognised, to be refused by name.

use crate::config::SubmissionHeader;

/// `SubmissionType` of `MotionChallengeSubmission`: the motion-prediction challenge.
pub const MOTION_PREDICTION: i32 = 1;
/// `SubmissionType` of the interaction challenge.
pub const INTERACTION_PREDICTION: i32 = 2;

/// The plain values of one submission message.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MotionSubmission {
    /// The header fields (who, which method, what it uses).
    pub header: SubmissionHeader,
    /// The `SubmissionType` as written (None: absent).
    pub submission_type: Option<i32>,
    /// One entry per scenario predicted.
    pub scenarios: Vec<ScenarioPredictions>,
}

/// One scenario's predictions.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScenarioPredictions {
    /// The scenario's id, as its Scenario record spells it.
    pub scenario_id: Option<String>,
    /// Its predictions.
    pub predictions: PredictionSet,
}

/// What a scenario's entry holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum PredictionSet {
    /// Neither kind (the oneof unset).
    #[default]
    Missing,
    /// The motion-prediction challenge's: one entry per object to predict.
    Single(Vec<ObjectForecast>),
    /// The interaction challenge's joint prediction: its number of joint trajectories.
    Joint(usize),
}

/// One object's forecast.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObjectForecast {
    /// The object's id (the track's `id`, not its index).
    pub object_id: Option<i32>,
    /// Its scored trajectories, in the order written.
    pub trajectories: Vec<ScoredPath>,
}

/// One scored trajectory: its points and confidence as written.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScoredPath {
    /// None: absent (proto2's default 0 is what the challenge reads then).
    pub confidence: Option<f32>,
    /// x of each point, world frame, m.
    pub center_x: Vec<f32>,
    /// y of each point.
    pub center_y: Vec<f32>,
}

/// The message's bytes.
pub fn encode(s: &MotionSubmission) -> Vec<u8> {
    prost::Message::encode_to_vec(&proto::MotionChallengeSubmission::from(s))
}

/// A message read from `bytes` (unknown fields skipped), or what is wrong with them.
pub fn decode(bytes: &[u8]) -> Result<MotionSubmission, String> {
    let m = <proto::MotionChallengeSubmission as prost::Message>::decode(bytes)
        .map_err(|e| format!("not a MotionChallengeSubmission protocol buffer: {e}"))?;
    Ok(MotionSubmission::from(m))
}

impl From<&MotionSubmission> for proto::MotionChallengeSubmission {
    fn from(s: &MotionSubmission) -> Self {
        let h = &s.header;
        proto::MotionChallengeSubmission {
            scenario_predictions: s.scenarios.iter().map(proto::ChallengeScenarioPredictions::from).collect(),
            submission_type: s.submission_type,
            account_name: h.account_name.clone(),
            unique_method_name: h.unique_method_name.clone(),
            authors: h.authors.clone(),
            affiliation: h.affiliation.clone(),
            description: h.description.clone(),
            method_link: h.method_link.clone(),
            uses_lidar_data: h.uses_lidar_data,
            uses_camera_data: h.uses_camera_data,
            uses_public_model_pretraining: h.uses_public_model_pretraining,
            num_model_parameters: h.num_model_parameters.clone(),
            public_model_names: h.public_model_names.clone(),
        }
    }
}

impl From<&ScenarioPredictions> for proto::ChallengeScenarioPredictions {
    fn from(s: &ScenarioPredictions) -> Self {
        let prediction_set = match &s.predictions {
            PredictionSet::Missing => None,
            PredictionSet::Single(objects) => Some(proto::PredictionSetKind::SinglePredictions(proto::PredictionSet {
                predictions: objects
                    .iter()
                    .map(|o| proto::SingleObjectPrediction {
                        object_id: o.object_id,
                        trajectories: o
                            .trajectories
                            .iter()
                            .map(|t| proto::ScoredTrajectory {
                                trajectory: Some(proto::Trajectory { center_x: t.center_x.clone(), center_y: t.center_y.clone() }),
                                confidence: t.confidence,
                            })
                            .collect(),
                    })
                    .collect(),
            })),
            PredictionSet::Joint(n) => Some(proto::PredictionSetKind::JointPrediction(proto::JointPrediction {
                joint_trajectories: vec![proto::ScoredJointTrajectory::default(); *n],
            })),
        };
        proto::ChallengeScenarioPredictions { scenario_id: s.scenario_id.clone(), prediction_set }
    }
}

impl From<proto::MotionChallengeSubmission> for MotionSubmission {
    fn from(m: proto::MotionChallengeSubmission) -> Self {
        let header = SubmissionHeader {
            account_name: m.account_name,
            unique_method_name: m.unique_method_name,
            authors: m.authors,
            affiliation: m.affiliation,
            description: m.description,
            method_link: m.method_link,
            uses_lidar_data: m.uses_lidar_data,
            uses_camera_data: m.uses_camera_data,
            uses_public_model_pretraining: m.uses_public_model_pretraining,
            public_model_names: m.public_model_names,
            num_model_parameters: m.num_model_parameters,
        };
        let scenarios = m
            .scenario_predictions
            .into_iter()
            .map(|s| {
                let predictions = match s.prediction_set {
                    None => PredictionSet::Missing,
                    Some(proto::PredictionSetKind::JointPrediction(j)) => PredictionSet::Joint(j.joint_trajectories.len()),
                    Some(proto::PredictionSetKind::SinglePredictions(p)) => PredictionSet::Single(
                        p.predictions
                            .into_iter()
                            .map(|o| ObjectForecast {
                                object_id: o.object_id,
                                trajectories: o
                                    .trajectories
                                    .into_iter()
                                    .map(|t| {
                                        let tr = t.trajectory.unwrap_or_default();
                                        ScoredPath { confidence: t.confidence, center_x: tr.center_x, center_y: tr.center_y }
                                    })
                                    .collect(),
                            })
                            .collect(),
                    ),
                };
                ScenarioPredictions { scenario_id: s.scenario_id, predictions }
            })
            .collect();
        MotionSubmission { header, submission_type: m.submission_type, scenarios }
    }
}

/// The messages, field by field as `motion_submission.proto` declares them.
pub mod proto {
    /// `MotionChallengeSubmission`.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct MotionChallengeSubmission {
        /// Field 1.
        #[prost(message, repeated, tag = "1")]
        pub scenario_predictions: Vec<ChallengeScenarioPredictions>,
        /// `SubmissionType`: 0 unknown, 1 motion prediction, 2 interaction prediction.
        #[prost(int32, optional, tag = "2")]
        pub submission_type: Option<i32>,
        /// Field 3.
        #[prost(string, optional, tag = "3")]
        pub account_name: Option<String>,
        /// Field 4.
        #[prost(string, optional, tag = "4")]
        pub unique_method_name: Option<String>,
        /// Field 5.
        #[prost(string, repeated, tag = "5")]
        pub authors: Vec<String>,
        /// Field 6.
        #[prost(string, optional, tag = "6")]
        pub affiliation: Option<String>,
        /// Field 7.
        #[prost(string, optional, tag = "7")]
        pub description: Option<String>,
        /// Field 8.
        #[prost(string, optional, tag = "8")]
        pub method_link: Option<String>,
        /// Field 9.
        #[prost(bool, optional, tag = "9")]
        pub uses_lidar_data: Option<bool>,
        /// Field 10.
        #[prost(bool, optional, tag = "10")]
        pub uses_camera_data: Option<bool>,
        /// Field 11.
        #[prost(bool, optional, tag = "11")]
        pub uses_public_model_pretraining: Option<bool>,
        /// Field 12.
        #[prost(string, optional, tag = "12")]
        pub num_model_parameters: Option<String>,
        /// Field 13.
        #[prost(string, repeated, tag = "13")]
        pub public_model_names: Vec<String>,
    }

    /// `ChallengeScenarioPredictions`.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ChallengeScenarioPredictions {
        /// Field 1.
        #[prost(string, optional, tag = "1")]
        pub scenario_id: Option<String>,
        /// Fields 2 (single predictions) and 3 (a joint prediction).
        #[prost(oneof = "PredictionSetKind", tags = "2, 3")]
        pub prediction_set: Option<PredictionSetKind>,
    }

    /// The `prediction_set` oneof.
    #[derive(Clone, PartialEq, prost::Oneof)]
    pub enum PredictionSetKind {
        /// Field 2.
        #[prost(message, tag = "2")]
        SinglePredictions(PredictionSet),
        /// Field 3.
        #[prost(message, tag = "3")]
        JointPrediction(JointPrediction),
    }

    /// `PredictionSet`.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct PredictionSet {
        /// Field 1.
        #[prost(message, repeated, tag = "1")]
        pub predictions: Vec<SingleObjectPrediction>,
    }

    /// `SingleObjectPrediction`.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct SingleObjectPrediction {
        /// Field 1.
        #[prost(int32, optional, tag = "1")]
        pub object_id: Option<i32>,
        /// Field 2.
        #[prost(message, repeated, tag = "2")]
        pub trajectories: Vec<ScoredTrajectory>,
    }

    /// `ScoredTrajectory`.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ScoredTrajectory {
        /// Field 1.
        #[prost(message, optional, tag = "1")]
        pub trajectory: Option<Trajectory>,
        /// Field 2.
        #[prost(float, optional, tag = "2")]
        pub confidence: Option<f32>,
    }

    /// `Trajectory` (`center_x`, `center_y` packed).
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Trajectory {
        /// Field 2.
        #[prost(float, repeated, packed = "true", tag = "2")]
        pub center_x: Vec<f32>,
        /// Field 3.
        #[prost(float, repeated, packed = "true", tag = "3")]
        pub center_y: Vec<f32>,
    }

    /// `JointPrediction` (read only so far as to count its joint trajectories).
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct JointPrediction {
        /// Field 1.
        #[prost(message, repeated, tag = "1")]
        pub joint_trajectories: Vec<ScoredJointTrajectory>,
    }

    /// `ScoredJointTrajectory` (its fields are not read).
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ScoredJointTrajectory {
        /// Field 3.
        #[prost(float, optional, tag = "3")]
        pub confidence: Option<f32>,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> MotionSubmission {
        MotionSubmission {
            header: SubmissionHeader {
                account_name: Some("a@b.c".into()),
                unique_method_name: Some("m".into()),
                authors: vec!["A".into(), "B".into()],
                uses_lidar_data: Some(false),
                num_model_parameters: Some("224K".into()),
                ..SubmissionHeader::default()
            },
            submission_type: Some(MOTION_PREDICTION),
            scenarios: vec![
                ScenarioPredictions {
                    scenario_id: Some("s1".into()),
                    predictions: PredictionSet::Single(vec![ObjectForecast {
                        object_id: Some(7),
                        trajectories: vec![ScoredPath { confidence: Some(0.25), center_x: vec![1.0, 2.5], center_y: vec![-3.0, 4.0] }],
                    }]),
                },
                ScenarioPredictions { scenario_id: Some("s2".into()), predictions: PredictionSet::Joint(2) },
                ScenarioPredictions { scenario_id: None, predictions: PredictionSet::Missing },
            ],
        }
    }

    #[test]
    fn a_message_reads_back_as_written() {
        let s = sample();
        assert_eq!(decode(&encode(&s)), Ok(s));
    }

    /// The bytes of a small message, encoded here by hand from the field numbers and wire
    /// types of `motion_submission.proto`: what the challenge's own protobuf library reads.
    #[test]
    fn the_bytes_are_the_protos() {
        let s = MotionSubmission {
            header: SubmissionHeader { account_name: Some("a".into()), uses_camera_data: Some(true), ..SubmissionHeader::default() },
            submission_type: Some(MOTION_PREDICTION),
            scenarios: vec![ScenarioPredictions {
                scenario_id: Some("x".into()),
                predictions: PredictionSet::Single(vec![ObjectForecast {
                    object_id: Some(3),
                    trajectories: vec![ScoredPath { confidence: Some(1.0), center_x: vec![2.0], center_y: vec![0.5] }],
                }]),
            }],
        };
        let f = |v: f32| v.to_le_bytes().to_vec();
        // Trajectory: center_x (2, packed: 0x12 len 4 bytes), center_y (3: 0x1a len 4).
        let traj = [vec![0x12, 4], f(2.0), vec![0x1a, 4], f(0.5)].concat();
        // ScoredTrajectory: trajectory (1: 0x0a), confidence (2, fixed32: 0x15).
        let scored = [vec![0x0a, traj.len() as u8], traj, vec![0x15], f(1.0)].concat();
        // SingleObjectPrediction: object_id (1, varint: 0x08), trajectories (2: 0x12).
        let object = [vec![0x08, 3, 0x12, scored.len() as u8], scored].concat();
        // PredictionSet: predictions (1: 0x0a).
        let set = [vec![0x0a, object.len() as u8], object].concat();
        // ChallengeScenarioPredictions: scenario_id (1: 0x0a), single_predictions (2: 0x12).
        let scenario = [vec![0x0a, 1, b'x', 0x12, set.len() as u8], set].concat();
        // MotionChallengeSubmission: scenario_predictions (1: 0x0a), submission_type (2: 0x10),
        // account_name (3: 0x1a), uses_camera_data (10: 0x50).
        let expected = [vec![0x0a, scenario.len() as u8], scenario, vec![0x10, 1, 0x1a, 1, b'a', 0x50, 1]].concat();
        assert_eq!(encode(&s), expected);
        assert_eq!(decode(&expected), Ok(s));
    }

    #[test]
    fn other_bytes_are_refused_by_what_they_are_not() {
        let err = decode(b"PAR1\x15\x04").unwrap_err();
        assert!(err.starts_with("not a MotionChallengeSubmission protocol buffer"), "{err}");
    }
}
