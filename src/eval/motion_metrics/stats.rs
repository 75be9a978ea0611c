//! Per-scenario partial results and their merging (reference: `Accumulator`,
//! `MetricsStats`, `BucketedMetricsStats`, `ComputeMetricsStats`, `ComputeAllMetrics` and
//! `ComputeMotionMetrics` in `src/waymo_open_dataset/metrics/motion_metrics.{h,cc}`).
//!
//! [`scenario_stats`] turns one scenario into a [`BucketedStats`]: per object type and
//! measurement step, the measurements of every prediction group (minADE, minFDE, miss,
//! overlap) and the mAP samples. [`BucketedStats::merge`] joins two of them; it is associative
//! and commutative in what it keeps (multisets of measurements and samples, counts), and
//! [`BucketedStats::metrics`] computes the figures from that alone: means sum the measurements
//! in a fixed order (sorted), and the precision / recall curves sort their samples with ties
//! broken on the sample itself. The figures of a run therefore depend neither on how its
//! scenarios are split into batches, partitions or shards, nor on the order they are merged
//! in, down to the last bit.
//!
//! A group's object type is the type of highest priority among the objects it predicts
//! (cyclist > pedestrian > vehicle > other > unset; for single-object predictions, the
//! object's type).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::average_precision::{MapStats, add_group_samples, average_precision, group_bucket, mean_average_precision};
use super::config::MetricsConfig;
use super::displacement::{Displacement, min_displacement};
use super::input::{ObjectKind, ScenarioInput, validate};
use super::miss::is_miss;
use super::overlap::overlaps;
use crate::error::Result;
use crate::trajectory_type::TrajectoryType;

/// Measurements of one metric: their mean is the metric. Kept as values, so that the sum does
/// not depend on the order the measurements arrived in.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Accumulator {
    pub values: Vec<f64>,
}

impl Accumulator {
    pub fn add(&mut self, value: f64) {
        self.values.push(value);
    }

    pub fn merge(&mut self, other: &Accumulator) {
        self.values.extend_from_slice(&other.values);
    }

    pub fn count(&self) -> usize {
        self.values.len()
    }

    /// The mean (0 without measurements, as the reference), summed in ascending order.
    pub fn mean(&self) -> f64 {
        if self.values.is_empty() {
            return 0.0;
        }
        let mut v = self.values.clone();
        v.sort_by(f64::total_cmp);
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// A rate: how many of the measured groups were positive (a miss, an overlap).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rate {
    pub positive: u64,
    pub measured: u64,
}

impl Rate {
    pub fn add(&mut self, positive: bool) {
        self.positive += positive as u64;
        self.measured += 1;
    }

    pub fn merge(&mut self, other: &Rate) {
        self.positive += other.positive;
        self.measured += other.measured;
    }

    /// positive / measured (0 without measurements, as the reference).
    pub fn mean(&self) -> f64 {
        if self.measured == 0 { 0.0 } else { self.positive as f64 / self.measured as f64 }
    }
}

/// The partial results of one (object type, measurement step).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricsStats {
    pub min_ade: Accumulator,
    pub min_fde: Accumulator,
    pub miss_rate: Rate,
    pub overlap_rate: Rate,
    pub map: MapStats,
    pub soft_map: MapStats,
}

impl MetricsStats {
    pub fn merge(&mut self, other: &MetricsStats) {
        self.min_ade.merge(&other.min_ade);
        self.min_fde.merge(&other.min_fde);
        self.miss_rate.merge(&other.miss_rate);
        self.overlap_rate.merge(&other.overlap_rate);
        self.map.merge(&other.map);
        self.soft_map.merge(&other.soft_map);
    }
}

/// Partial results by object type, then measurement step (a scenario's, or a merged run's).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BucketedStats {
    pub stats: BTreeMap<ObjectKind, BTreeMap<usize, MetricsStats>>,
}

impl BucketedStats {
    pub fn merge(&mut self, other: &BucketedStats) {
        for (kind, steps) in &other.stats {
            let mine = self.stats.entry(*kind).or_default();
            for (step, s) in steps {
                mine.entry(*step).or_default().merge(s);
            }
        }
    }

    pub fn get(&self, kind: ObjectKind, step: usize) -> Option<&MetricsStats> {
        self.stats.get(&kind)?.get(&step)
    }

    /// The partial results of every type together, by measurement step.
    pub fn across_types(&self) -> BTreeMap<usize, MetricsStats> {
        let mut out: BTreeMap<usize, MetricsStats> = BTreeMap::new();
        for steps in self.stats.values() {
            for (step, s) in steps {
                out.entry(*step).or_default().merge(s);
            }
        }
        out
    }

    /// The figures of every (type, step) present, types in code order, steps ascending.
    pub fn metrics(&self, config: &MetricsConfig) -> Vec<MetricsBundle> {
        let mut out = Vec::new();
        for (kind, steps) in &self.stats {
            for (step, s) in steps {
                out.push(MetricsBundle::from_stats(config, Some(*kind), *step, s));
            }
        }
        out
    }
}

/// The figures of one (object type, measurement step), as the reference's
/// `MotionMetricsBundle` (in double precision; the reference stores single).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsBundle {
    /// `None`: all types together.
    pub object_kind: Option<ObjectKind>,
    pub measurement_step: usize,
    /// Seconds after the current time.
    pub seconds: f64,
    pub min_ade: f64,
    pub min_fde: f64,
    pub miss_rate: f64,
    pub overlap_rate: f64,
    pub map: f64,
    pub soft_map: f64,
    /// Prediction groups measured for minADE, minFDE, miss rate and overlap rate.
    pub ade_count: usize,
    pub fde_count: usize,
    pub miss_count: u64,
    pub overlap_count: u64,
    /// The trajectory-type buckets that hold objects (measured at this step), in code order:
    /// what mAP averages.
    #[serde(default)]
    pub buckets: Vec<BucketFigures>,
}

/// One trajectory-type bucket of a bundle: its objects (prediction groups measured) and its
/// average precision, plain and soft.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BucketFigures {
    pub trajectory_type: TrajectoryType,
    pub objects: u64,
    pub ap: f64,
    pub soft_ap: f64,
}

/// The buckets of `map` / `soft_map` that hold objects.
fn bucket_figures(map: &MapStats, soft_map: &MapStats) -> Vec<BucketFigures> {
    TrajectoryType::ALL
        .into_iter()
        .filter(|&t| map.bucket(t).num_trajectories > 0)
        .map(|t| BucketFigures {
            trajectory_type: t,
            objects: map.bucket(t).num_trajectories,
            ap: average_precision(&mut map.bucket(t).clone()),
            soft_ap: average_precision(&mut soft_map.bucket(t).clone()),
        })
        .collect()
}

impl MetricsBundle {
    pub fn from_stats(config: &MetricsConfig, object_kind: Option<ObjectKind>, step: usize, s: &MetricsStats) -> MetricsBundle {
        let (mut map, mut soft_map) = (s.map.clone(), s.soft_map.clone());
        let buckets = bucket_figures(&s.map, &s.soft_map);
        MetricsBundle {
            object_kind,
            measurement_step: step,
            seconds: config.seconds(step),
            min_ade: s.min_ade.mean(),
            min_fde: s.min_fde.mean(),
            miss_rate: s.miss_rate.mean(),
            overlap_rate: s.overlap_rate.mean(),
            map: mean_average_precision(&mut map),
            soft_map: mean_average_precision(&mut soft_map),
            ade_count: s.min_ade.count(),
            fde_count: s.min_fde.count(),
            miss_count: s.miss_rate.measured,
            overlap_count: s.overlap_rate.measured,
            buckets,
        }
    }
}

/// One scenario's partial results. Refuses a configuration or a scenario the metrics cannot
/// use ([`MetricsConfig::validate`], [`super::input::validate`]).
pub fn scenario_stats(config: &MetricsConfig, input: &ScenarioInput) -> Result<BucketedStats> {
    config.validate()?;
    let tracks = validate(config, input)?;
    let mut out = BucketedStats::default();
    for group in input.predictions {
        let Some(first) = group.alternatives.first() else { continue };
        let kind = first
            .trajectories
            .iter()
            .filter_map(|t| tracks.get(&t.object_id).map(|track| track.kind))
            .fold(ObjectKind::Unset, |best, k| if k.priority() > best.priority() { k } else { best });
        let bucket = group_bucket(config, group, &tracks);
        let by_step = out.stats.entry(kind).or_default();
        for step in &config.step_configurations {
            let s = by_step.entry(step.measurement_step).or_default();
            let m = step.measurement_step;
            if let Some(v) = min_displacement(config, group, &tracks, m, Displacement::Average) {
                s.min_ade.add(v);
            }
            if let Some(v) = min_displacement(config, group, &tracks, m, Displacement::Final) {
                s.min_fde.add(v);
            }
            if let Some(miss) = is_miss(config, group, &tracks, step) {
                s.miss_rate.add(miss);
            }
            s.overlap_rate.add(overlaps(config, group, &tracks, input.tracks, m));
            add_group_samples(config, step, group, &tracks, bucket, false, &mut s.map);
            add_group_samples(config, step, group, &tracks, bucket, true, &mut s.soft_map);
        }
    }
    Ok(out)
}

/// The leaderboard's row: each figure averaged with equal weight over the (object type,
/// measurement step) bundles of vehicles, pedestrians and cyclists at the configured steps (3,
/// 5, 8 s for the challenge) that the run has.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Headline {
    pub soft_map: f64,
    pub map: f64,
    pub min_ade: f64,
    pub min_fde: f64,
    pub miss_rate: f64,
    pub overlap_rate: f64,
    /// How many bundles were averaged (9 when every type is present).
    pub bundles: usize,
}

impl Headline {
    /// The headline of a set of bundles; `None` when none is of a reported type at a
    /// configured step.
    pub fn from_bundles(config: &MetricsConfig, bundles: &[MetricsBundle]) -> Option<Headline> {
        let steps: Vec<usize> = config.step_configurations.iter().map(|s| s.measurement_step).collect();
        let chosen: Vec<&MetricsBundle> = bundles
            .iter()
            .filter(|b| b.object_kind.is_some_and(|k| ObjectKind::REPORTED.contains(&k)) && steps.contains(&b.measurement_step))
            .collect();
        if chosen.is_empty() {
            return None;
        }
        let mean = |f: fn(&MetricsBundle) -> f64| chosen.iter().map(|b| f(b)).sum::<f64>() / chosen.len() as f64;
        Some(Headline {
            soft_map: mean(|b| b.soft_map),
            map: mean(|b| b.map),
            min_ade: mean(|b| b.min_ade),
            min_fde: mean(|b| b.min_fde),
            miss_rate: mean(|b| b.miss_rate),
            overlap_rate: mean(|b| b.overlap_rate),
            bundles: chosen.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accumulators_are_order_independent() {
        let values = [0.1, 1e16, 0.2, -1e16, 0.3];
        let mut a = Accumulator::default();
        values.iter().for_each(|v| a.add(*v));
        let mut b = Accumulator::default();
        values.iter().rev().for_each(|v| b.add(*v));
        assert_eq!(a.mean().to_bits(), b.mean().to_bits());
        assert_eq!(Accumulator::default().mean(), 0.0);
        let mut r = Rate::default();
        [true, false, false, true].iter().for_each(|p| r.add(*p));
        assert_eq!((r.mean(), Rate::default().mean()), (0.5, 0.0));
    }

    #[test]
    fn a_bundle_lists_its_buckets_and_map_is_their_mean_ap() {
        use super::super::average_precision::PredictionSample;
        let sample = |confidence, true_positive| PredictionSample { confidence, true_positive };
        let mut s = MetricsStats::default();
        // Straight: 2 objects, one hit at the top confidence: AP 0.5 (precision 1 at recall 0.5).
        let straight = &mut s.map.buckets[TrajectoryType::Straight.code() as usize];
        straight.samples = vec![sample(0.9, true), sample(0.1, false)];
        straight.num_trajectories = 2;
        // Left turn: 1 object, hit by its only prediction: AP 1.
        let left = &mut s.map.buckets[TrajectoryType::LeftTurn.code() as usize];
        left.samples = vec![sample(0.5, true)];
        left.num_trajectories = 1;
        s.soft_map = s.map.clone();
        let b = MetricsBundle::from_stats(&MetricsConfig::challenge(), Some(ObjectKind::Vehicle), 15, &s);
        let got: Vec<(TrajectoryType, u64, f64)> = b.buckets.iter().map(|x| (x.trajectory_type, x.objects, x.ap)).collect();
        assert_eq!(got, [(TrajectoryType::Straight, 2, 0.5), (TrajectoryType::LeftTurn, 1, 1.0)]);
        assert_eq!(b.map, 0.75);
        assert_eq!(b.buckets.iter().map(|x| x.soft_ap).collect::<Vec<_>>(), [0.5, 1.0]);
    }

    #[test]
    fn the_headline_weighs_every_bundle_alike() {
        let config = MetricsConfig::challenge();
        let bundle = |kind, step, v: f64| MetricsBundle {
            object_kind: Some(kind),
            measurement_step: step,
            seconds: config.seconds(step),
            min_ade: v,
            min_fde: 2.0 * v,
            miss_rate: v / 10.0,
            overlap_rate: 0.0,
            map: v / 4.0,
            soft_map: v / 2.0,
            ade_count: 1,
            fde_count: 1,
            miss_count: 1,
            overlap_count: 1,
            buckets: Vec::new(),
        };
        let bundles = vec![
            bundle(ObjectKind::Vehicle, 5, 1.0),
            bundle(ObjectKind::Pedestrian, 9, 2.0),
            bundle(ObjectKind::Cyclist, 15, 3.0),
            // Not reported: other objects, a step outside the configuration.
            bundle(ObjectKind::Other, 5, 100.0),
            bundle(ObjectKind::Vehicle, 3, 100.0),
        ];
        let h = Headline::from_bundles(&config, &bundles).unwrap_or_else(|| panic!("a headline"));
        assert_eq!(h.bundles, 3);
        assert_eq!((h.min_ade, h.min_fde, h.soft_map, h.map), (2.0, 4.0, 1.0, 0.5));
        assert!((h.miss_rate - 0.2).abs() < 1e-15);
        assert_eq!(Headline::from_bundles(&config, &bundles[3..]), None);
    }
}
