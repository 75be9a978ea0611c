//! The port of the motion-prediction challenge's `motion_metrics.cc` (SPEC §7, "Evaluation on WOMD"), as pure
//! functions over plain inputs: minADE, minFDE, miss rate, overlap rate, mAP and soft mAP,
//! broken down by object type (vehicle, pedestrian, cyclist) and measurement step (3, 5, 8 s),
//! with the leaderboard's headline averages.
//!
//! Reference: waymo-open-dataset (github.com/waymo-research/waymo-open-dataset, commit
//! 99a4cb3, 2025), `src/waymo_open_dataset/metrics/motion_metrics.cc`,
//! `motion_metrics_utils.cc`, `math/polygon2d.cc`, `math/box2d.cc` and
//! `protos/motion_metrics.proto`. The code here is written from their behaviour, not copied;
//! every case of their tests `motion_metrics_test.cc` and `motion_metrics_utils_test.cc` is
//! ported, with its expected values, in `tests/womd_metrics.rs`.
//!
//! | file | what |
//! | --- | --- |
//! | [`config`] | time bases, measurement steps, thresholds, K; the challenge's configuration |
//! | [`input`] | tracks, prediction groups, a scenario; what is refused; the submission forms |
//! | [`displacement`] | minADE, minFDE |
//! | [`miss`] | the speed-scaled lateral / longitudinal match test; the miss rate |
//! | [`polygon`], [`overlap`] | boxes, their intersection; the overlap rate |
//! | [`average_precision`] | trajectory-type buckets, samples, precision / recall, AP, mAP, soft mAP |
//! | [`stats`] | per-scenario partial results, merging, the figures, the headline |
//!
//! The trajectory-type buckets themselves are [`crate::trajectory_type`] (a low layer, for the
//! labeller too).
//!
//! Use: [`scenario_stats`] per scenario (in any process, in any order), [`BucketedStats::merge`]
//! the partial results, [`BucketedStats::metrics`] for the bundles and
//! [`Headline::from_bundles`] for the leaderboard's row. [`evaluate`] does all of it for a
//! slice of scenarios.
//!
//! # Choices where the reference is surprising or silent
//!
//! - **Which frame, which speed.** The miss (and true-positive) test measures the error in the
//!   object's frame at the **measurement step** (the true heading there), with thresholds
//!   scaled by its speed at the **current step**: the reference does so. (SPEC §7 says "in the
//!   object's frame at the current step"; the reference's frame is the later one, and this
//!   port follows the reference.)
//! - **Batching (waymo-open-dataset issue #545).** The reference pools the mAP samples of all
//!   the objects it is given in one call into one precision / recall curve per bucket; users
//!   who call it per batch and average the batches get a figure that depends on the batch size
//!   (AP over few objects is higher), and its TensorFlow op groups a batch by scenario id
//!   (objects of batch items sharing an id are mixed into one scenario). Here the samples of
//!   every scenario of the run are pooled, as the challenge server scores a whole submission,
//!   and the partial results merge exactly (see [`stats`]): the same figures for any batching
//!   or partitioning, to the bit.
//! - **Means.** minADE and minFDE are summed in a fixed order (ascending) rather than in
//!   arrival order, for that exactness; the reference's arrival-order sum differs from it by
//!   rounding only. Figures are double precision (the reference stores single).
//! - **Confidences.** mAP ranks the confidences as given (not normalised), across all objects
//!   of a bucket, as the reference; the overlap test alone normalises them (to pick the most
//!   confident alternative: normalising by a negative sum reverses the order, as in the
//!   reference).
//! - **Which K.** minADE, minFDE, the miss rate and mAP use the first K alternatives in the
//!   order given (mAP then ranks those K); the overlap picks the most confident among the first
//!   K.
//! - **Overlap.** The predicted box takes its size from the object's true box at the same
//!   future step, valid or not (the reference does; an invalid state's size is whatever the
//!   data holds there). Boxes that only touch do not overlap. Every prediction group is
//!   measured, even one whose own truth is invalid at every step.
//! - **Buckets.** The type of an object comes from its whole future (last valid state), not
//!   from the measurement horizon; right-U-turns are merged into right-turns (the reference),
//!   so 7 buckets can fill; mAP is the mean over those with samples.
//! - **No measurement.** A mean or rate with nothing measured is 0 (the reference); the counts
//!   in each [`MetricsBundle`] tell it apart from a true 0.
//! - **Headline.** The leaderboard averages the 9 bundles (3 types × 3 steps) with equal
//!   weight; when a run lacks a type the average is over the bundles present, and
//!   [`Headline::bundles`] says how many (the reference's op reports -1 for an absent type).
//! - **Refusals.** Stricter than the reference where it would read out of bounds, stop
//!   scoring a scenario half-way or compare NaN: see [`config`] and [`input`].

pub mod average_precision;
pub mod config;
pub mod displacement;
pub mod input;
pub mod miss;
pub mod overlap;
pub mod polygon;
pub mod stats;

pub use average_precision::{MapStats, PrSample, PredictionSample, PredictionStats, mean_average_precision, pr_curve};
pub use config::{MeasurementStep, MetricsConfig};
pub use input::{
    JointTrajectories, ObjectKind, ObjectPrediction, ObjectState, PredictionGroup, ScenarioInput, ScoredTrajectory, SubmissionKind, Track,
    Trajectory,
};
pub use stats::{Accumulator, BucketFigures, BucketedStats, Headline, MetricsBundle, MetricsStats, Rate, scenario_stats};

use crate::error::Result;

/// Scores a set of scenarios: the bundles of every (type, step) present and the headline.
pub fn evaluate(config: &MetricsConfig, scenarios: &[ScenarioInput]) -> Result<(Vec<MetricsBundle>, Option<Headline>)> {
    let mut total = BucketedStats::default();
    for s in scenarios {
        total.merge(&scenario_stats(config, s)?);
    }
    let bundles = total.metrics(config);
    let headline = Headline::from_bundles(config, &bundles);
    Ok((bundles, headline))
}
