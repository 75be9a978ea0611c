//! The miss rate and the true-positive test that mAP shares with it (reference:
//! `GetDisplacementAtStep`, `SpeedScaleFactor`, `IsMatch` and `ComputeMissRate` in
//! `src/waymo_open_dataset/metrics/motion_metrics.cc`).
//!
//! An alternative **matches** at measurement step s when, for every object it predicts, the
//! error at s (prediction − truth), rotated into the object's frame at that future step
//! (x along the true heading at s: longitudinal, y: lateral), lies within the step's lateral
//! and longitudinal thresholds scaled by the object's speed at the **current** step: ×
//! `speed_scale_lower` below `speed_lower_bound`, × `speed_scale_upper` above
//! `speed_upper_bound`, linear in between (the reference divides the error by the scale, which
//! is the same test). An alternative with an object whose truth is invalid at s cannot be
//! judged. A group is a **miss** when none of its first K alternatives (in the order given)
//! matches and at least one could be judged; it is not measured when none could be.

use std::collections::BTreeMap;

use super::config::{MeasurementStep, MetricsConfig};
use super::input::{JointTrajectories, PredictionGroup, Track, Trajectory};

/// Error of a trajectory at prediction step `step` in the frame of the true state there:
/// (lateral, longitudinal), m; `None` when that state is invalid.
pub fn displacement_in_object_frame(config: &MetricsConfig, trajectory: &Trajectory, track: &Track, step: usize) -> Option<(f64, f64)> {
    let state = track.states.get(config.prediction_to_track_step(step)).filter(|s| s.valid)?;
    let p = trajectory.points.get(step)?;
    let dx = p[0] as f64 - state.x;
    let dy = p[1] as f64 - state.y;
    let (sin, cos) = (-state.heading as f64).sin_cos();
    let longitudinal = dx * cos - dy * sin;
    let lateral = dx * sin + dy * cos;
    Some((lateral, longitudinal))
}

/// The factor of the miss thresholds for a track: from its speed at the current step.
pub fn speed_scale_factor(config: &MetricsConfig, track: &Track) -> f64 {
    let Some(state) = track.states.get(config.current_track_step()) else { return config.speed_scale_upper as f64 };
    let speed = state.vx.hypot(state.vy) as f64;
    let (lower, upper) = (config.speed_lower_bound as f64, config.speed_upper_bound as f64);
    let (scale_lower, scale_upper) = (config.speed_scale_lower as f64, config.speed_scale_upper as f64);
    if speed < lower {
        return scale_lower;
    }
    if speed > upper {
        return scale_upper;
    }
    let fraction = (speed - lower) / (upper - lower);
    scale_lower + (scale_upper - scale_lower) * fraction
}

/// The miss thresholds of a track at `step` as distances: (lateral, longitudinal), m, the
/// step's thresholds × [`speed_scale_factor`]. An error is within them where [`is_match`]
/// finds it so (up to rounding on the boundary: that test divides the error by the scale).
pub fn scaled_thresholds(config: &MetricsConfig, track: &Track, step: &MeasurementStep) -> (f64, f64) {
    let scale = speed_scale_factor(config, track);
    (step.lateral_miss_threshold as f64 * scale, step.longitudinal_miss_threshold as f64 * scale)
}

/// Whether an alternative matches at `step` (every object within its scaled thresholds);
/// `None` when some object's truth is invalid at the measurement step.
pub fn is_match(
    config: &MetricsConfig,
    alternative: &JointTrajectories,
    tracks: &BTreeMap<i64, &Track>,
    step: &MeasurementStep,
) -> Option<bool> {
    let mut matched = true;
    for t in &alternative.trajectories {
        let track = tracks.get(&t.object_id)?;
        let (lateral, longitudinal) = displacement_in_object_frame(config, t, track, step.measurement_step)?;
        let scale = speed_scale_factor(config, track);
        if (lateral / scale).abs() > step.lateral_miss_threshold as f64
            || (longitudinal / scale).abs() > step.longitudinal_miss_threshold as f64
        {
            matched = false;
        }
    }
    Some(matched)
}

/// Whether a group misses at `step` (no match among its first K alternatives), `None` when
/// none of them can be judged.
pub fn is_miss(config: &MetricsConfig, group: &PredictionGroup, tracks: &BTreeMap<i64, &Track>, step: &MeasurementStep) -> Option<bool> {
    let mut judged = false;
    for alt in group.alternatives.iter().take(config.max_predictions) {
        match is_match(config, alt, tracks, step) {
            Some(true) => return Some(false),
            Some(false) => judged = true,
            None => {}
        }
    }
    judged.then_some(true)
}

#[cfg(test)]
mod tests {
    use super::super::input::{ObjectKind, ObjectPrediction, ObjectState, ScoredTrajectory};
    use super::*;

    /// One future state at 1 Hz: the object at (10, 0) heading +y (π/2), moving at `speed`.
    fn setup(speed: f32) -> (MetricsConfig, Track, MeasurementStep) {
        let config = MetricsConfig {
            track_steps_per_second: 1,
            prediction_steps_per_second: 1,
            track_history_samples: 0,
            track_future_samples: 1,
            ..MetricsConfig::challenge()
        };
        let heading = std::f32::consts::FRAC_PI_2;
        let now = ObjectState { x: 10.0, y: -speed as f64, heading, vy: speed, valid: true, ..Default::default() };
        let then = ObjectState { x: 10.0, y: 0.0, heading, vy: speed, valid: true, ..Default::default() };
        let step = MeasurementStep { measurement_step: 0, lateral_miss_threshold: 1.0, longitudinal_miss_threshold: 2.0 };
        (config, Track { id: 3, kind: ObjectKind::Vehicle, states: vec![now, then] }, step)
    }

    fn group(points: &[[f32; 2]]) -> PredictionGroup {
        let trajectories = points.iter().map(|p| ScoredTrajectory { confidence: 0.5, points: vec![*p] }).collect();
        PredictionGroup::single(&ObjectPrediction { object_id: 3, trajectories })
    }

    #[test]
    fn thresholds_are_in_the_object_frame_and_scaled_by_speed() {
        let (config, track, step) = setup(20.0);
        let tracks = BTreeMap::from([(3, &track)]);
        // Heading +y: a world x error is lateral (to the right: negative), a y error longitudinal.
        let (lat, lon) =
            displacement_in_object_frame(&config, &group(&[[10.9, 1.9]]).alternatives[0].trajectories[0], &track, 0).unwrap_or_default();
        assert!((lat + 0.9).abs() < 1e-6 && (lon - 1.9).abs() < 1e-6, "{lat} {lon}");
        assert_eq!(is_miss(&config, &group(&[[10.9, 1.9]]), &tracks, &step), Some(false));
        assert_eq!(is_miss(&config, &group(&[[11.1, 0.0]]), &tracks, &step), Some(true));
        assert_eq!(is_miss(&config, &group(&[[10.0, -2.1]]), &tracks, &step), Some(true));
        // One matching alternative among misses: no miss; beyond K it does not count.
        let g = group(&[[13.0, 0.0], [12.0, 0.0], [10.0, 0.5]]);
        assert_eq!(is_miss(&config, &g, &tracks, &step), Some(false));
        assert_eq!(is_miss(&MetricsConfig { max_predictions: 2, ..config.clone() }, &g, &tracks, &step), Some(true));
        // Slow (1 m/s < 1.4): thresholds halved, 0.6 m lateral misses; at 6.2 m/s the scale is
        // 0.5 + 0.5 × (6.2 − 1.4) / 9.6 = 0.75.
        let (_, slow, _) = setup(1.0);
        assert_eq!(speed_scale_factor(&config, &slow), 0.5);
        assert_eq!(is_miss(&config, &group(&[[10.6, 0.0]]), &BTreeMap::from([(3, &slow)]), &step), Some(true));
        let (_, mid, _) = setup(6.2);
        assert!((speed_scale_factor(&config, &mid) - 0.75).abs() < 1e-6);
        assert_eq!(speed_scale_factor(&config, &track), 1.0);
        let (lat, lon) = scaled_thresholds(&config, &mid, &step);
        assert!((lat - 0.75).abs() < 1e-6 && (lon - 1.5).abs() < 1e-6, "{lat} {lon}");
    }

    #[test]
    fn an_invalid_truth_is_not_measured() {
        let (config, mut track, step) = setup(20.0);
        track.states[1].valid = false;
        assert_eq!(is_miss(&config, &group(&[[10.0, 0.0]]), &BTreeMap::from([(3, &track)]), &step), None);
    }
}
