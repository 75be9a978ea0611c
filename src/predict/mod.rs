//! Predictors: the model contract's inputs built from a scene, and what a model returns.
//! Built-in baselines (`cv`, `cyra`) and ONNX models go through the same [`Predictor`] trait,
//! so every report can carry a baseline row computed exactly like the model's.

pub mod baselines;
pub mod contract;
pub mod onnx;

use std::path::Path;
use std::sync::Arc;

use crate::dataset::{DatasetKind, MAX_SCENE_COORDINATE_M};
use crate::error::Result;
use crate::scene::{Agent, Scene};
use crate::timebase::TimeBase;
use baselines::{ConstantVelocity, ConstantYawRateAcceleration};
pub use onnx::Device;
use onnx::OnnxModel;

/// The lane half of the contract's inputs, as flat row-major buffers: the same whatever noise
/// is applied to the agents, so it is built once per scene (straight from a shard in eval).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LaneInput {
    pub num_vectors: usize,
    /// [V, 6]
    pub lane_features: Vec<f32>,
    /// [V, 2]
    pub lane_positions: Vec<f32>,
    /// 16 edge lists [E, 2], in RELATION_NAMES order.
    pub edges: Vec<Vec<i64>>,
}

impl LaneInput {
    pub fn new(scene: &Scene) -> LaneInput {
        LaneInput {
            num_vectors: scene.vectors.len(),
            lane_features: scene.vectors.iter().flat_map(|v| v.features()).collect(),
            lane_positions: scene.vectors.iter().flat_map(|v| v.position).collect(),
            edges: scene.relations.edges.iter().map(|list| list.iter().flat_map(|e| [e[0] as i64, e[1] as i64]).collect()).collect(),
        }
    }
}

/// The contract's inputs of one scene: the agents' part (possibly noisy) and the lanes'.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInput<'a> {
    pub num_agents: usize,
    /// t_hst: history steps of the time base.
    pub history_steps: usize,
    /// t_fut: the steps a model predicts.
    pub future_steps: usize,
    /// [A, t_hst, 4]
    pub agent_features: Vec<f32>,
    /// [A, 2]
    pub agent_positions: Vec<f32>,
    pub lanes: &'a LaneInput,
}

impl<'a> ModelInput<'a> {
    /// The inputs of a scene's lanes with `agents` (the scene's own, or altered by noise), in
    /// the scene's time base.
    pub fn new(agents: &[Agent], lanes: &'a LaneInput, time_base: &TimeBase) -> ModelInput<'a> {
        ModelInput {
            num_agents: agents.len(),
            history_steps: time_base.history_steps,
            future_steps: time_base.future_steps,
            agent_features: agents.iter().flat_map(|a| a.features.iter().flatten().copied()).collect(),
            agent_positions: agents.iter().flat_map(|a| a.position).collect(),
            lanes,
        }
    }

    /// a_t of agent `a` at history step `t`.
    pub fn feature(&self, a: usize, t: usize) -> [f32; 4] {
        let b = (a * self.history_steps + t) * 4;
        [self.agent_features[b], self.agent_features[b + 1], self.agent_features[b + 2], self.agent_features[b + 3]]
    }

    pub fn position(&self, a: usize) -> [f32; 2] {
        [self.agent_positions[2 * a], self.agent_positions[2 * a + 1]]
    }
}

/// A model's outputs for one scene, as flat row-major buffers.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    pub num_agents: usize,
    pub num_modes: usize,
    pub num_vectors: usize,
    /// t_fut: points per trajectory.
    pub horizon: usize,
    /// [A, K, t_fut, 2]
    pub trajectories: Vec<f32>,
    /// [A, K]
    pub probabilities: Vec<f32>,
    /// [A, 6] (S N D F I U); empty when the predictor makes no decisions.
    pub maneuver: Vec<f32>,
    /// [A, V]; empty when the predictor makes no lane decisions.
    pub lane: Vec<f32>,
}

impl Prediction {
    /// Mode `k` of agent `a`: t_fut points.
    pub fn trajectory(&self, a: usize, k: usize) -> impl Iterator<Item = [f32; 2]> + '_ {
        let b = (a * self.num_modes + k) * self.horizon * 2;
        (0..self.horizon).map(move |t| [self.trajectories[b + 2 * t], self.trajectories[b + 2 * t + 1]])
    }

    pub fn probabilities(&self, a: usize) -> &[f32] {
        &self.probabilities[a * self.num_modes..(a + 1) * self.num_modes]
    }

    pub fn maneuver(&self, a: usize) -> Option<&[f32]> {
        (!self.maneuver.is_empty()).then(|| &self.maneuver[a * 6..(a + 1) * 6])
    }

    pub fn lane(&self, a: usize) -> Option<&[f32]> {
        (!self.lane.is_empty()).then(|| &self.lane[a * self.num_vectors..(a + 1) * self.num_vectors])
    }

    /// The first output value htkit refuses to score (see [`first_unscorable`]), e.g.
    /// `trajectories[3, 0, 29, 1] = NaN`; `None` when every value can be scored.
    pub fn first_unscorable(&self) -> Option<String> {
        let (a, k, v) = (self.num_agents, self.num_modes, self.num_vectors);
        first_unscorable("trajectories", &self.trajectories, &[a, k, self.horizon, 2], Range::Position)
            .or_else(|| first_unscorable("probabilities", &self.probabilities, &[a, k], Range::NonNegative))
            .or_else(|| first_unscorable("maneuver_probabilities", &self.maneuver, &[a, 6], Range::Probability))
            .or_else(|| first_unscorable("lane_probabilities", &self.lane, &[a, v], Range::Probability))
    }
}

/// What a number must be, besides finite, to be scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Range {
    /// A position in the scene frame, m: finite and within ±[`MAX_SCENE_COORDINATE_M`] (a
    /// trajectory 1e30 m away is no prediction; scored, it would publish a minFDE of 1e30).
    Position,
    /// Finite and >= 0 (mode probabilities: htkit renormalises them, so scale is free).
    NonNegative,
    /// Finite and in [0, 1].
    Probability,
}

/// The one rule for numbers from outside (model outputs, predictions files): a NaN, an
/// infinity or a value out of its range is never scored, whatever it is (a NaN trajectory
/// would otherwise count as no miss, a NaN probability would win the K=1 pick). Returns the
/// first such value as `name[i, j, ...] = value` over the row-major `dims`.
pub fn first_unscorable(name: &str, values: &[f32], dims: &[usize], range: Range) -> Option<String> {
    let bad = |x: f32| {
        !x.is_finite()
            || match range {
                Range::Position => x.abs() > MAX_SCENE_COORDINATE_M as f32,
                Range::NonNegative => x < 0.0,
                Range::Probability => !(0.0..=1.0).contains(&x),
            }
    };
    let i = values.iter().position(|&x| bad(x))?;
    let mut index = Vec::with_capacity(dims.len());
    let mut rest = i;
    for (d, _) in dims.iter().enumerate() {
        let stride: usize = dims[d + 1..].iter().product::<usize>().max(1);
        index.push((rest / stride).to_string());
        rest %= stride;
    }
    let want = match range {
        Range::Position => format!("a finite position within ±{} m", crate::util::num::show(MAX_SCENE_COORDINATE_M)),
        Range::NonNegative => "a finite number >= 0".into(),
        Range::Probability => "a finite number in [0, 1]".into(),
    };
    Some(format!("{name}[{}] = {} (expected {want})", index.join(", "), crate::util::num::show(values[i])))
}

/// Anything that turns a scene's inputs into a prediction.
pub trait Predictor: Send {
    fn name(&self) -> String;
    fn predict(&mut self, input: &ModelInput) -> Result<Prediction>;
}

/// A model to score.
#[derive(Clone)]
pub enum ModelSpec {
    Cv,
    Cyra,
    Onnx(Arc<OnnxModel>),
}

impl ModelSpec {
    /// `cv`, `cyra` or an ONNX file, checked against the contract in the shards' `time_base`.
    pub fn parse(s: &str, time_base: &TimeBase) -> Result<ModelSpec> {
        Self::parse_for(s, time_base, None, Device::Cpu)
    }

    /// [`Self::parse`] for shards of `dataset`: an ONNX model whose metadata names another
    /// dataset is refused by name (the built-in baselines follow any time base).
    /// An ONNX model runs on `device`; the built-in baselines run on the CPU whatever it is.
    pub fn parse_for(s: &str, time_base: &TimeBase, dataset: Option<DatasetKind>, device: Device) -> Result<ModelSpec> {
        match s {
            "cv" => Ok(ModelSpec::Cv),
            "cyra" => Ok(ModelSpec::Cyra),
            path => Ok(ModelSpec::Onnx(Arc::new(OnnxModel::open(Path::new(path), time_base, dataset)?.on_device(device)?))),
        }
    }

    pub fn name(&self) -> String {
        match self {
            ModelSpec::Cv => "cv".into(),
            ModelSpec::Cyra => "cyra".into(),
            ModelSpec::Onnx(m) => m.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        }
    }

    /// A new predictor of this model (one per worker thread).
    pub fn predictor(&self) -> Result<Box<dyn Predictor>> {
        Ok(match self {
            ModelSpec::Cv => Box::new(ConstantVelocity),
            ModelSpec::Cyra => Box::new(ConstantYawRateAcceleration),
            ModelSpec::Onnx(m) => Box::new(m.predictor()?),
        })
    }
}

#[cfg(test)]
mod unscorable_tests {
    use super::*;

    #[test]
    fn the_first_bad_value_is_named_with_its_index() {
        let mut v = vec![0.0f32; 2 * 3 * 2];
        assert_eq!(first_unscorable("t", &v, &[2, 3, 2], Range::Position), None);
        v[7] = f32::NAN; // [1, 0, 1]
        v[9] = f32::INFINITY;
        assert_eq!(
            first_unscorable("t", &v, &[2, 3, 2], Range::Position).unwrap(),
            "t[1, 0, 1] = NaN (expected a finite position within ±3e7 m)"
        );
        let p = [0.5f32, -0.1, 2.0];
        assert_eq!(first_unscorable("p", &p, &[3], Range::NonNegative).unwrap(), "p[1] = -0.1 (expected a finite number >= 0)");
        assert_eq!(first_unscorable("p", &p[2..], &[1], Range::NonNegative), None, "scale is free for mode probabilities");
        assert_eq!(first_unscorable("m", &p[2..], &[1], Range::Probability).unwrap(), "m[0] = 2 (expected a finite number in [0, 1])");
        assert_eq!(
            first_unscorable("m", &[f32::NEG_INFINITY], &[1], Range::Probability).unwrap(),
            "m[0] = -inf (expected a finite number in [0, 1])"
        );
        // Finite but no position: refused, the number printed as a number.
        assert_eq!(
            first_unscorable("t", &[0.0, 1e30], &[2], Range::Position).unwrap(),
            "t[1] = 1e30 (expected a finite position within ±3e7 m)"
        );
        assert_eq!(first_unscorable("t", &[-3e7, 3e7], &[2], Range::Position), None, "the bound itself is a position");
    }

    #[test]
    fn a_prediction_is_checked_output_by_output() {
        let mut p = Prediction {
            num_agents: 1,
            num_modes: 1,
            num_vectors: 2,
            horizon: 30,
            trajectories: vec![1.0; 30 * 2],
            probabilities: vec![1.0],
            maneuver: vec![],
            lane: vec![0.2, 0.9],
        };
        assert_eq!(p.first_unscorable(), None, "no maneuver output is fine");
        p.lane[1] = 1.5;
        assert!(p.first_unscorable().unwrap().starts_with("lane_probabilities[0, 1] = 1.5"));
        p.trajectories[59] = f32::NAN;
        assert!(p.first_unscorable().unwrap().starts_with("trajectories[0, 0, 29, 1] = NaN"), "trajectories first");
    }
}
