//! Every threshold of docs/reference.md §3–§5 in one place, with its default. A TOML file given with
//! `--config` overrides any subset (unknown keys are an error); the values used are written
//! into every output's metadata.

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::error::{Error, Result};
use crate::timebase::TimeBase;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[derive(Default)]
pub struct Config {
    pub scene: SceneConfig,
    pub adjacency: AdjacencyConfig,
    pub output: OutputConfig,
    pub label: LabelConfig,
    pub eval: EvalConfig,
    /// `[submission]`: the header of a motion-prediction challenge submission (WOMD).
    pub submission: SubmissionHeader,
}

/// Scene frame, ROI and agent selection (docs/reference.md §3).
/// The thresholds a preprocess run used, as its scene manifest records them (`config`; fields
/// in name order, as written): the `[scene]`, `[adjacency]` and `[output]` sections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PreprocessConfig {
    pub adjacency: AdjacencyConfig,
    pub output: OutputConfig,
    pub scene: SceneConfig,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneConfig {
    /// Half side of the square ROI in the scene frame, metres.
    pub roi_half_size: f64,
    /// The heading is the displacement from the latest earlier position at least this far, m.
    pub heading_min_displacement: f64,
    /// Fallback: heading of the nearest lane vector within this distance, m.
    pub heading_lane_radius: f64,
    /// A dataset's own heading of the AGENT (Argoverse 2) is the x-axis when it is within this
    /// of the displacement heading, degrees (docs/reference.md §6.1).
    pub dataset_heading_max_deviation_deg: f64,
    /// Argoverse 2 lanes in an intersection turn LEFT / RIGHT when their heading changes by
    /// more than this from start to end, degrees (AV2 has no turn direction; §6.1).
    pub derived_turn_threshold_deg: f64,
}

/// Lane-graph relations (docs/reference.md §3, paper Table 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdjacencyConfig {
    /// left / right: the nearest candidate must be nearer than this (midpoint distance), m.
    pub lateral_max_distance: f64,
    /// left / right: heading difference must be under this, degrees.
    pub lateral_max_angle_deg: f64,
    /// overlap: th_o, segments closer than this, m.
    pub overlap_distance: f64,
}

/// Shard layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputConfig {
    /// Sequences per shard (the unit of resumption and partitioning).
    pub scenes_per_shard: usize,
    /// Scenes per Parquet row group.
    pub row_group_size: usize,
    /// ZSTD level of the Parquet pages.
    pub zstd_level: i32,
}

/// Maneuver and lane-decision labelling thresholds (docs/reference.md §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LabelConfig {
    /// Cleaning: a position within this of the previous observed one is a repeat, m ...
    pub repeat_distance: f64,
    /// ... dropped as an artefact when the object moves faster than this around it, m/s.
    pub repeat_moving_speed: f64,
    /// Cleaning: a frame off the line through its neighbours by an implied acceleration
    /// above this, m/s² ...
    pub jump_acceleration: f64,
    /// ... and by at least this, m, is a jump (dropped). Standing objects' jitter is smaller.
    pub jump_min_offset: f64,
    /// Robust speed: a least-squares fit over the steps within ± this of each step, s (0.5: ± 5
    /// steps at 10 Hz, a 1.0 s window). Seconds become steps through the dataset's nominal tick.
    pub robust_half_window_seconds: f64,
    /// U: a cleaned track faster than this between two frames cannot be judged, m/s.
    pub broken_speed: f64,
    /// Lane matching: nearest vector within this distance, m.
    pub lane_match_distance: f64,
    /// Lane matching: heading within this of the motion, degrees.
    pub lane_match_angle_deg: f64,
    /// An agent whose robust speed is below this is still (headings, parked, F and I need
    /// motion), m/s.
    pub still_speed: f64,
    /// U: fewer valid history steps than this makes, s (1.0: 10 steps at 10 Hz).
    pub min_history_seconds: f64,
    /// U: fewer valid future steps than this makes, s (2.0: 20 steps at 10 Hz).
    pub min_future_seconds: f64,
    /// S: speed below this ...
    pub stop_speed: f64,
    /// ... for at least this long in the future, s ...
    pub stop_duration: f64,
    /// ... from a frame to a frame whose own robust speed is below this, m/s (a stop begins and
    /// ends still: the stretch fit alone stretches the end of a slow-down into a stop; 1.5 ×
    /// stop_speed leaves room for the jitter of a standing object's 1 s fit).
    pub stop_edge_speed: f64,
    /// N: a move between consecutive lanes not linked along the lane graph and more than this
    /// apart laterally (or left / right neighbours) is sideways, m ...
    pub lane_change_jump: f64,
    /// ... a lane change when the new lane is held this long, s ...
    pub lane_change_hold: f64,
    /// ... and the lateral shift from the t = 0 lane path reaches this, m.
    pub lane_change_offset: f64,
    /// N: the reference of the lateral shift is the median offset from the t = 0 lane path
    /// over the steps within ± this of t = 0, s (0.2: Argoverse 1 frames 17–21).
    pub lateral_reference_half_window_seconds: f64,
    /// N: where the agent is already moving sideways at t = 0 (its median offset changing
    /// by at least this, m/s), the reference is where that motion began, at most
    /// lateral_reference_lookback_seconds before t = 0 ...
    /// N: a sideways step of at least jump_min_offset between two frames faster than this,
    /// m/s, is a tracker artefact: the offsets after it are shifted back by it.
    pub lateral_jump_speed: f64,
    pub lateral_motion_speed: f64,
    /// ... s.
    pub lateral_reference_lookback_seconds: f64,
    /// N: lateral offset from the t = 0 lane path changes by more than this, m ...
    pub nudge_offset: f64,
    /// ... for at least this long, s ...
    pub nudge_hold: f64,
    /// ... while the heading deviates from the lane by more than this, degrees.
    pub nudge_angle_deg: f64,
    /// D: the future minimum speed is below the t = 0 speed by at least max(this, ...) m/s ...
    pub decel_min_drop: f64,
    /// ... and this share of the t = 0 speed, ...
    pub decel_min_ratio: f64,
    /// ... the speed that far down for at least this long, s (more than one 0.1 s frame: a
    /// one-frame dip of a noisy fit is no slow-down).
    pub decel_min_hold_seconds: f64,
    /// F: a leader ahead on the same lane path within headway × own speed + gap_offset ...
    pub follow_headway: f64,
    pub follow_gap_offset: f64,
    /// ... at most this far, m ...
    pub follow_max_gap: f64,
    /// ... laterally within this, m ...
    pub follow_lateral: f64,
    /// ... for at least this share of the future time. Ahead and sideways are measured along
    /// the agent's heading line, and along the lane path where it bends between the agent and
    /// the other by more than this, degrees.
    pub follow_min_share: f64,
    pub follow_path_bend_deg: f64,
    /// Lane decision: vectors within this of a valid future position, m.
    pub lane_decision_distance: f64,
    /// Lane decision: heading within this of the motion there, degrees.
    pub lane_decision_angle_deg: f64,
    /// Lane decision: a lane counts where the agent is matched to it this long in all, s.
    pub lane_decision_hold: f64,
    /// Track ends: on tracks that carry the dataset's own velocity (Argoverse 2), the steps
    /// within this of a track's first and last observation do not measure speed (its position
    /// steps shrink there, to ~0.5 of normal at the last step): their robust velocity is the
    /// one fitted just inside, s (0.5: 5 steps at 10 Hz; 0 turns the discount off).
    pub track_end_seconds: f64,
    /// Report only: the dataset's velocity column differs from the robust speed by more than
    /// this at a step (a spike, or a lag when pulling away), m/s.
    pub velocity_fault_speed: f64,
}

/// Scoring (docs/reference.md §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// K of minADE / minFDE / MR / brier-minFDE: the most probable this many modes are kept
    /// (Argoverse: 6).
    pub top_k: usize,
    /// A miss: the best mode's final point farther than this from the ground truth, m
    /// (Argoverse: 2.0).
    pub miss_threshold: f64,
    /// Lane decision: a vector is predicted positive when its probability is at least this.
    pub lane_threshold: f64,
}

/// The header fields of a motion-prediction challenge submission (WOMD's
/// `MotionChallengeSubmission`, docs/reference.md §7.7), under the proto's own names. Every
/// one is optional here; which a submission needs is checked where one is written or read.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SubmissionHeader {
    /// The e-mail registered at waymo.com/open.
    pub account_name: Option<String>,
    /// Short, unique: only the latest result of a method name shows on the leaderboard.
    pub unique_method_name: Option<String>,
    pub authors: Vec<String>,
    pub affiliation: Option<String>,
    pub description: Option<String>,
    /// A paper or page that describes the method.
    pub method_link: Option<String>,
    pub uses_lidar_data: Option<bool>,
    pub uses_camera_data: Option<bool>,
    /// Whether open-source LLMs / VLMs were used for pre-training (then name them).
    pub uses_public_model_pretraining: Option<bool>,
    pub public_model_names: Vec<String>,
    /// An integer and a multiplier suffix, e.g. "224K" or "65M".
    pub num_model_parameters: Option<String>,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig { top_k: 6, miss_threshold: 2.0, lane_threshold: 0.5 }
    }
}

impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig {
            roi_half_size: 100.0,
            heading_min_displacement: 1.0,
            heading_lane_radius: 3.0,
            dataset_heading_max_deviation_deg: 30.0,
            derived_turn_threshold_deg: 30.0,
        }
    }
}

impl Default for AdjacencyConfig {
    fn default() -> Self {
        AdjacencyConfig { lateral_max_distance: 6.0, lateral_max_angle_deg: 45.0, overlap_distance: 1.0 }
    }
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig { scenes_per_shard: 500, row_group_size: 100, zstd_level: 1 }
    }
}

impl Default for LabelConfig {
    fn default() -> Self {
        LabelConfig {
            repeat_distance: 0.01,
            repeat_moving_speed: 1.0,
            jump_acceleration: 10.0,
            jump_min_offset: 1.0,
            robust_half_window_seconds: 0.5,
            broken_speed: 50.0,
            lane_match_distance: 2.0,
            lane_match_angle_deg: 45.0,
            still_speed: 0.5,
            min_history_seconds: 1.0,
            min_future_seconds: 2.0,
            stop_speed: 0.5,
            stop_duration: 1.0,
            stop_edge_speed: 0.75,
            lane_change_jump: 2.0,
            lane_change_hold: 1.0,
            lane_change_offset: 1.5,
            lateral_reference_half_window_seconds: 0.2,
            lateral_motion_speed: 0.2,
            lateral_jump_speed: 5.0,
            lateral_reference_lookback_seconds: 2.0,
            nudge_offset: 1.0,
            nudge_hold: 0.5,
            nudge_angle_deg: 10.0,
            decel_min_drop: 1.5,
            decel_min_ratio: 0.2,
            decel_min_hold_seconds: 0.15,
            follow_headway: 3.0,
            follow_gap_offset: 5.0,
            follow_max_gap: 40.0,
            follow_lateral: 1.5,
            follow_min_share: 0.5,
            follow_path_bend_deg: 10.0,
            lane_decision_distance: 2.0,
            lane_decision_angle_deg: 45.0,
            lane_decision_hold: 0.5,
            track_end_seconds: 0.5,
            velocity_fault_speed: 2.0,
        }
    }
}

/// The largest `eval.top_k` accepted.
pub const MAX_TOP_K: usize = 100;

impl LabelConfig {
    /// The robust fit's half window in steps of `time_base` (at least 1).
    pub fn robust_half_window_steps(&self, time_base: &TimeBase) -> usize {
        time_base.steps(self.robust_half_window_seconds).max(1)
    }

    /// Refuses thresholds that no agent of data with this time base can meet: more history or
    /// future than the data has would make every agent U without a word.
    pub fn check_time_base(&self, time_base: &TimeBase) -> Result<()> {
        let checks = [
            ("label.min_history_seconds", self.min_history_seconds, time_base.history_steps, "history"),
            ("label.min_future_seconds", self.min_future_seconds, time_base.future_steps, "future"),
        ];
        for (key, seconds, have, what) in checks {
            let want = time_base.steps(seconds);
            if want > have {
                return Err(Error::usage(format!(
                    "config: {key} = {seconds} s is {want} steps, but the scenes have {have} {what} steps ({}): every agent would be U",
                    time_base.describe()
                )));
            }
        }
        Ok(())
    }

    /// The lateral-shift reference's half window in steps of `time_base`.
    pub fn lateral_reference_steps(&self, time_base: &TimeBase) -> usize {
        time_base.steps(self.lateral_reference_half_window_seconds)
    }
}

impl Config {
    /// Defaults, overridden by the TOML file when one is given.
    pub fn load(path: Option<&Path>) -> Result<Config> {
        let cfg = match path {
            None => Config::default(),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|e| Error::usage(format!("config {}: cannot read: {e}", p.display())))?;
                toml::from_str(&text).map_err(|e| Error::usage(format!("config {}: {e}", p.display())))?
            }
        };
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn validate(&self) -> Result<()> {
        let (sc, ad, l) = (&self.scene, &self.adjacency, &self.label);
        // Every threshold: finite and in its range (a NaN compares false with everything and
        // would silently switch a rule off).
        let positive = [
            ("scene.roi_half_size", sc.roi_half_size),
            ("scene.heading_min_displacement", sc.heading_min_displacement),
            ("scene.heading_lane_radius", sc.heading_lane_radius),
            ("adjacency.lateral_max_distance", ad.lateral_max_distance),
            ("adjacency.overlap_distance", ad.overlap_distance),
            ("label.repeat_distance", l.repeat_distance),
            ("label.repeat_moving_speed", l.repeat_moving_speed),
            ("label.jump_acceleration", l.jump_acceleration),
            ("label.jump_min_offset", l.jump_min_offset),
            ("label.broken_speed", l.broken_speed),
            ("label.lane_match_distance", l.lane_match_distance),
            ("label.still_speed", l.still_speed),
            ("label.robust_half_window_seconds", l.robust_half_window_seconds),
            ("label.min_history_seconds", l.min_history_seconds),
            ("label.min_future_seconds", l.min_future_seconds),
            ("label.stop_speed", l.stop_speed),
            ("label.stop_duration", l.stop_duration),
            ("label.lateral_jump_speed", l.lateral_jump_speed),
            ("label.lateral_motion_speed", l.lateral_motion_speed),
            ("label.lateral_reference_lookback_seconds", l.lateral_reference_lookback_seconds),
            ("label.decel_min_hold_seconds", l.decel_min_hold_seconds),
            ("label.stop_edge_speed", l.stop_edge_speed),
            ("label.lane_change_jump", l.lane_change_jump),
            ("label.lane_change_hold", l.lane_change_hold),
            ("label.lane_change_offset", l.lane_change_offset),
            ("label.nudge_offset", l.nudge_offset),
            ("label.nudge_hold", l.nudge_hold),
            ("label.decel_min_drop", l.decel_min_drop),
            ("label.follow_headway", l.follow_headway),
            ("label.follow_max_gap", l.follow_max_gap),
            ("label.follow_lateral", l.follow_lateral),
            ("label.lane_decision_distance", l.lane_decision_distance),
            ("label.lane_decision_hold", l.lane_decision_hold),
            ("label.velocity_fault_speed", l.velocity_fault_speed),
            ("eval.miss_threshold", self.eval.miss_threshold),
        ];
        for (k, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Error::usage(format!("config: {k} = {v}, expected a positive number")));
            }
        }
        if !(l.track_end_seconds >= 0.0 && l.track_end_seconds.is_finite()) {
            return Err(Error::usage(format!("config: label.track_end_seconds = {}, expected a number >= 0", l.track_end_seconds)));
        }
        if !(l.follow_gap_offset >= 0.0 && l.follow_gap_offset.is_finite()) {
            return Err(Error::usage(format!("config: label.follow_gap_offset = {}, expected a number >= 0", l.follow_gap_offset)));
        }
        let angles = [
            ("scene.dataset_heading_max_deviation_deg", sc.dataset_heading_max_deviation_deg),
            ("scene.derived_turn_threshold_deg", sc.derived_turn_threshold_deg),
            ("adjacency.lateral_max_angle_deg", ad.lateral_max_angle_deg),
            ("label.lane_match_angle_deg", l.lane_match_angle_deg),
            ("label.nudge_angle_deg", l.nudge_angle_deg),
            ("label.lane_decision_angle_deg", l.lane_decision_angle_deg),
            ("label.follow_path_bend_deg", l.follow_path_bend_deg),
        ];
        for (k, v) in angles {
            if !(v > 0.0 && v <= 180.0) {
                return Err(Error::usage(format!("config: {k} = {v}, expected an angle in (0, 180] degrees")));
            }
        }
        for (k, v) in [("label.decel_min_ratio", l.decel_min_ratio), ("label.follow_min_share", l.follow_min_share)] {
            if !(v > 0.0 && v <= 1.0) {
                return Err(Error::usage(format!("config: {k} = {v}, expected a share in (0, 1]")));
            }
        }
        if !(l.lateral_reference_half_window_seconds >= 0.0 && l.lateral_reference_half_window_seconds.is_finite()) {
            return Err(Error::usage(format!(
                "config: label.lateral_reference_half_window_seconds = {}, expected a number >= 0",
                l.lateral_reference_half_window_seconds
            )));
        }
        if self.output.scenes_per_shard == 0 || self.output.row_group_size == 0 {
            return Err(Error::usage("config: output.scenes_per_shard and output.row_group_size must be at least 1"));
        }
        if !(1..=22).contains(&self.output.zstd_level) {
            return Err(Error::usage(format!("config: output.zstd_level = {}, expected 1..=22", self.output.zstd_level)));
        }
        // K is a number of modes a model predicts (Argoverse: 6); a K of millions is a typo that
        // the report would print as if it meant something.
        if !(1..=MAX_TOP_K).contains(&self.eval.top_k) {
            return Err(Error::usage(format!("config: eval.top_k = {}, expected 1..={MAX_TOP_K}", self.eval.top_k)));
        }
        if !(self.eval.lane_threshold > 0.0 && self.eval.lane_threshold <= 1.0) {
            return Err(Error::usage(format!("config: eval.lane_threshold = {}, expected 0 < t <= 1", self.eval.lane_threshold)));
        }
        Ok(())
    }

    /// The preprocess-relevant part, as canonical JSON (what the manifest records and compares).
    pub fn preprocess_config(&self) -> PreprocessConfig {
        PreprocessConfig { adjacency: self.adjacency.clone(), output: self.output.clone(), scene: self.scene.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_example_config_lists_the_defaults() {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/htkit.example.toml")).unwrap();
        let c: Config = toml::from_str(&text).unwrap();
        assert_eq!(c, Config::default());
    }

    #[test]
    fn thresholds_longer_than_the_data_are_refused() {
        let av1 = TimeBase::new(20, 30, crate::timebase::Tick::ByRank { nominal_seconds: 0.1 });
        let mut l = LabelConfig::default();
        assert!(l.check_time_base(&av1).is_ok());
        l.min_future_seconds = 3.0;
        assert!(l.check_time_base(&av1).is_ok(), "3 s is the whole AV1 future: allowed");
        l.min_future_seconds = 100.0;
        let err = l.check_time_base(&av1).unwrap_err().to_string();
        assert!(err.contains("label.min_future_seconds = 100 s is 1000 steps, but the scenes have 30 future steps"), "{err}");
        l.min_future_seconds = 2.0;
        l.min_history_seconds = 2.1;
        assert!(l.check_time_base(&av1).unwrap_err().to_string().contains("min_history_seconds = 2.1 s is 21 steps"));
    }

    #[test]
    fn toml_overrides_a_subset_and_rejects_unknown_keys() {
        let c: Config = toml::from_str("[adjacency]\noverlap_distance = 0.5\n").unwrap();
        assert_eq!(c.adjacency.overlap_distance, 0.5);
        assert_eq!(c.adjacency.lateral_max_distance, 6.0);
        assert_eq!(c.scene.roi_half_size, 100.0);
        assert!(toml::from_str::<Config>("[adjacency]\noverlap = 0.5\n").is_err());
        let mut bad = Config::default();
        bad.scene.roi_half_size = -1.0;
        assert!(bad.validate().unwrap_err().to_string().contains("roi_half_size"));
        let mut bad = Config::default();
        bad.eval.lane_threshold = 1.5;
        assert!(bad.validate().unwrap_err().to_string().contains("eval.lane_threshold = 1.5"));
        bad.eval = EvalConfig { top_k: 0, ..EvalConfig::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("eval.top_k"));
        bad.eval = EvalConfig { top_k: 1_000_000, ..EvalConfig::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("eval.top_k = 1000000, expected 1..=100"));
        let mut bad = Config::default();
        bad.label.stop_speed = f64::NAN;
        assert!(bad.validate().unwrap_err().to_string().contains("label.stop_speed = NaN, expected a positive number"));
        let mut bad = Config::default();
        bad.label.follow_min_share = 1.5;
        assert!(bad.validate().unwrap_err().to_string().contains("label.follow_min_share = 1.5"));
        let mut bad = Config::default();
        bad.label.nudge_angle_deg = f64::INFINITY;
        assert!(bad.validate().unwrap_err().to_string().contains("label.nudge_angle_deg = inf"));
        Config::default().validate().expect("the defaults are valid");
    }
}
