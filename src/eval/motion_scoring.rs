//! The motion-prediction challenge's metrics ([`super::motion_metrics`], the port of
//! `motion_metrics.cc`) on htkit's scenes and predictions (docs/reference.md §7.6).
//!
//! They apply to scenes whose future is the challenge's: 80 steps of 0.1 s
//! ([`config_for`]); every other time base (Argoverse 1 and 2) gets none of this.
//!
//! - **Ground truth**: every agent of the scene is an object (for the overlap test), its
//!   states the scene's history and future steps, in the world (city) frame: positions
//!   `R(theta)·p + origin`, the dataset's heading + theta, its velocity rotated by theta, the
//!   box sizes per step (`Agent::box_size`; 0 where the scene has none), valid where observed.
//!   Objects are keyed by agent index.
//! - **Objects to predict**: the agents the run selects (`--agents`) that have at least one
//!   observed future step.
//! - **Predictions**: the model's modes in descending order of probability (stable: the first
//!   on ties), the first K (6) kept, each sampled every 5th step (16 points at 0.5 … 8 s: future
//!   steps 4, 9, …, 79) and carried to the world frame; each mode's confidence is the model's
//!   probability as given (the port ranks confidences, it does not normalise them).
//! - **Accumulation**: per scene, the port's partial results ([`BucketedStats`]); they merge
//!   exactly in any order, so partitions and shards give the same figures.

use serde::{Deserialize, Serialize};

use super::motion_metrics::{
    BucketedStats, Headline, JointTrajectories, MetricsBundle, MetricsConfig, MetricsStats, ObjectKind, ObjectState, PredictionGroup,
    ScenarioInput, Track, Trajectory, scenario_stats,
};
use crate::error::Result;
use crate::predict::Prediction;
use crate::scene::Scene;
use crate::sequence::ObjectType;
use crate::timebase::TimeBase;

/// The metrics configuration for scenes of `time_base`: the challenge's
/// ([`MetricsConfig::challenge`]) where the future is its 80 steps of 0.1 s, with as many
/// history states as the scenes have; None for any other time base.
pub fn config_for(time_base: &TimeBase) -> Option<MetricsConfig> {
    let c = MetricsConfig::challenge();
    let tick = 1.0 / c.track_steps_per_second as f64;
    let same =
        time_base.future_steps == c.track_future_samples && time_base.history_steps >= 1 && (time_base.nominal_tick() - tick).abs() < 1e-9;
    same.then(|| MetricsConfig { track_history_samples: time_base.history_steps - 1, ..c })
}

/// The challenge's object type of an htkit object type: vehicles, pedestrians and cyclists
/// as themselves, anything else other.
pub fn object_kind(t: ObjectType) -> ObjectKind {
    match t {
        ObjectType::Vehicle => ObjectKind::Vehicle,
        ObjectType::Pedestrian => ObjectKind::Pedestrian,
        ObjectType::Cyclist => ObjectKind::Cyclist,
        _ => ObjectKind::Other,
    }
}

/// Every agent of `scene` as a ground-truth track in the world frame (ids = agent indices).
pub fn scene_tracks(scene: &Scene) -> Vec<Track> {
    let (h, f) = (scene.time_base.history_steps, scene.time_base.future_steps);
    let (cos, sin) = (scene.frame.theta.cos(), scene.frame.theta.sin());
    scene
        .agents
        .iter()
        .enumerate()
        .map(|(a, agent)| {
            let states = (0..h + f)
                .map(|t| {
                    let (p, valid) = if t < h {
                        (agent.history.get(t), agent.history_valid.get(t))
                    } else {
                        (agent.future.get(t - h), agent.future_valid.get(t - h))
                    };
                    let valid = valid.copied().unwrap_or(false);
                    let p = p.copied().unwrap_or([0.0; 2]);
                    let [x, y] = scene.frame.to_city([p[0] as f64, p[1] as f64]);
                    let heading = agent.heading.as_ref().and_then(|v| v.get(t)).copied().unwrap_or(0.0) as f64 + scene.frame.theta;
                    let [vx, vy] = agent.velocity.as_ref().and_then(|v| v.get(t)).copied().unwrap_or([0.0; 2]);
                    let (vx, vy) = (vx as f64, vy as f64);
                    let [length, width] = agent.box_size.as_ref().and_then(|v| v.get(t)).copied().unwrap_or([0.0; 2]);
                    ObjectState {
                        x,
                        y,
                        length,
                        width,
                        heading: crate::util::geometry::wrap_angle(heading) as f32,
                        vx: (cos * vx - sin * vy) as f32,
                        vy: (sin * vx + cos * vy) as f32,
                        valid,
                    }
                })
                .collect();
            Track { id: a as i64, kind: object_kind(agent.object_type), states }
        })
        .collect()
}

/// The prediction group of agent `a`: its most probable K modes (stable descending order),
/// sampled at the prediction steps and carried to the world frame.
pub fn agent_group(config: &MetricsConfig, scene: &Scene, pred: &Prediction, a: usize) -> PredictionGroup {
    let modes: Vec<Vec<[f32; 2]>> = (0..pred.num_modes).map(|k| pred.trajectory(a, k).collect()).collect();
    modes_group(config, scene, &modes, pred.probabilities(a), a)
}

/// The prediction group of agent `a` from its modes (scene frame, one point per future step)
/// and their probabilities: the most probable K ([`rank_by_probability`]), each sampled at the
/// prediction steps (a missing step reads as NaN, which the metrics refuse) and carried to the
/// world frame.
pub fn modes_group(config: &MetricsConfig, scene: &Scene, modes: &[Vec<[f32; 2]>], probs: &[f32], a: usize) -> PredictionGroup {
    let ratio = config.ratio();
    let alternatives = rank_by_probability(config, &probs[..modes.len().min(probs.len())])
        .into_iter()
        .map(|k| {
            let points = (0..config.prediction_steps())
                .map(|i| {
                    let p = modes[k].get((i + 1) * ratio - 1).copied().unwrap_or([f32::NAN; 2]);
                    let [x, y] = scene.frame.to_city([p[0] as f64, p[1] as f64]);
                    [x as f32, y as f32]
                })
                .collect();
            JointTrajectories { confidence: probs[k], trajectories: vec![Trajectory { object_id: a as i64, points }] }
        })
        .collect();
    PredictionGroup { alternatives }
}

/// The modes of agent `a` that [`agent_group`] makes its alternatives, in its order.
/// Alternative `n` is mode `ranked[n]`.
pub fn ranked_modes(config: &MetricsConfig, pred: &Prediction, a: usize) -> Vec<usize> {
    rank_by_probability(config, pred.probabilities(a))
}

/// The indices of the K most probable of `probs`, descending (stable: the first on ties).
fn rank_by_probability(config: &MetricsConfig, probs: &[f32]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..probs.len()).collect();
    order.sort_by(|&i, &j| probs[j].total_cmp(&probs[i]));
    order.truncate(config.max_predictions);
    order
}

/// One scene's partial results: the agents `targets` (indices) predicted by `pred`, against
/// every agent of the scene. Refused as the port refuses (a non-finite point, …).
pub fn scene_stats(config: &MetricsConfig, scene: &Scene, pred: &Prediction, targets: &[usize]) -> Result<BucketedStats> {
    let predictions: Vec<PredictionGroup> = targets.iter().map(|&a| agent_group(config, scene, pred, a)).collect();
    groups_stats(config, scene, targets, &predictions)
}

/// One scene's partial results for prediction groups already made (a submission's):
/// `predictions[i]` is the group of agent `targets[i]`, its trajectories' object ids agent
/// indices and its points in the world frame.
pub fn groups_stats(config: &MetricsConfig, scene: &Scene, targets: &[usize], predictions: &[PredictionGroup]) -> Result<BucketedStats> {
    let tracks = scene_tracks(scene);
    scenario_stats(config, &ScenarioInput { tracks: &tracks, targets, predictions })
}

/// The challenge metrics' partial results of a run (of a scene, a shard, all), with the
/// configuration they were measured with. Serialised as a list of (type, step, stats), so that
/// an eval part can carry it in JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "ChallengeAccFile", from = "ChallengeAccFile")]
pub struct ChallengeAcc {
    pub config: MetricsConfig,
    pub stats: BucketedStats,
}

#[derive(Serialize, Deserialize)]
struct ChallengeAccFile {
    config: MetricsConfig,
    stats: Vec<(ObjectKind, usize, MetricsStats)>,
}

impl From<ChallengeAcc> for ChallengeAccFile {
    fn from(a: ChallengeAcc) -> Self {
        let stats = a.stats.stats.into_iter().flat_map(|(k, steps)| steps.into_iter().map(move |(m, s)| (k, m, s))).collect();
        ChallengeAccFile { config: a.config, stats }
    }
}

impl From<ChallengeAccFile> for ChallengeAcc {
    fn from(f: ChallengeAccFile) -> Self {
        let mut stats = BucketedStats::default();
        for (k, m, s) in f.stats {
            stats.stats.entry(k).or_default().entry(m).or_default().merge(&s);
        }
        ChallengeAcc { config: f.config, stats }
    }
}

impl ChallengeAcc {
    pub fn merge(&mut self, other: &ChallengeAcc) {
        self.stats.merge(&other.stats);
    }

    /// The figures: the table of the reported types at the configured steps, and the headline.
    pub fn table(&self) -> ChallengeTable {
        let steps: Vec<usize> = self.config.step_configurations.iter().map(|s| s.measurement_step).collect();
        let bundles: Vec<MetricsBundle> = self
            .stats
            .metrics(&self.config)
            .into_iter()
            .filter(|b| b.object_kind.is_some_and(|k| ObjectKind::REPORTED.contains(&k)) && steps.contains(&b.measurement_step))
            .collect();
        let headline = Headline::from_bundles(&self.config, &bundles);
        ChallengeTable { bundles, headline }
    }
}

/// The challenge table of a run: a bundle per (object type, measurement step) present among
/// vehicles, pedestrians and cyclists at 3, 5 and 8 s, and the leaderboard's headline
/// (the mean of those bundles with equal weight).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChallengeTable {
    pub bundles: Vec<MetricsBundle>,
    pub headline: Option<Headline>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timebase::Tick;

    #[test]
    fn only_an_80_step_future_at_10_hz_is_the_challenges() {
        let tb = |h, f, s| TimeBase::new(h, f, Tick::Regular { seconds: s });
        let c = config_for(&tb(11, 80, 0.1)).unwrap_or_else(|| panic!("the challenge's time base"));
        assert_eq!((c.track_steps(), c.current_track_step(), c.prediction_steps()), (91, 10, 16));
        assert_eq!(c, MetricsConfig::challenge());
        assert!(config_for(&tb(50, 60, 0.1)).is_none());
        assert!(config_for(&tb(11, 80, 0.2)).is_none());
        assert!(config_for(&TimeBase::new(20, 30, Tick::ByRank { nominal_seconds: 0.1 })).is_none());
    }

    #[test]
    fn partial_results_survive_the_json_of_a_part() {
        let mut stats = BucketedStats::default();
        let mut s = MetricsStats::default();
        s.min_ade.add(0.1 + 0.2);
        s.miss_rate.add(true);
        stats.stats.entry(ObjectKind::Cyclist).or_default().insert(9, s.clone());
        stats.stats.entry(ObjectKind::Vehicle).or_default().insert(5, s);
        let acc = ChallengeAcc { config: MetricsConfig::challenge(), stats };
        let json = serde_json::to_string(&acc).unwrap_or_default();
        let back: ChallengeAcc = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}: {json}"));
        assert_eq!(back, acc);
        assert_eq!(back.stats.get(ObjectKind::Cyclist, 9).map(|s| s.min_ade.values[0].to_bits()), Some((0.1f64 + 0.2).to_bits()));
    }
}
