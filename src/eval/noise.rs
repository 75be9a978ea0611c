//! Input noise of paper §4.5, applied to the agents' history inputs before inference: each
//! observed history frame of each agent independently with probability p, from a seeded
//! generator keyed by (seed, scene id, agent), so results do not depend on thread count.
//! - `po` (perceptual loss): the frame's Δx, Δy are replaced by zero.
//! - `pn` (perceptual noise): Gaussian noise of variance v/100 m² (v: the agent's speed at that
//!   frame, m/s, from the displacement and the real time since the previous observed frame)
//!   is added to the frame's position, and the Δ features are recomputed.

use serde::{Deserialize, Serialize};

use crate::scene::agents::recompute_deltas;
use crate::scene::{Agent, Scene};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum NoiseKind {
    Po,
    Pn,
}

impl NoiseKind {
    pub fn name(self) -> &'static str {
        match self {
            NoiseKind::Po => "po",
            NoiseKind::Pn => "pn",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Noise {
    pub kind: NoiseKind,
    pub p: f64,
}

impl Noise {
    /// `po=0.05` or `pn=0.03`.
    pub fn parse(s: &str) -> Result<Noise, String> {
        let levels = parse_sweep(s)?;
        match levels.as_slice() {
            [one] => Ok(*one),
            _ => Err(format!("--noise `{s}`: expected one level, e.g. po=0.05")),
        }
    }

    pub fn label(&self) -> String {
        format!("{}={}", self.kind.name(), self.p)
    }
}

/// `po=0.01,0.03,0.05` → three levels.
pub fn parse_sweep(s: &str) -> Result<Vec<Noise>, String> {
    let (k, v) = s.split_once('=').ok_or_else(|| format!("`{s}`: expected po=<p>[,<p>...] or pn=<p>[,<p>...]"))?;
    let kind = match k.trim() {
        "po" => NoiseKind::Po,
        "pn" => NoiseKind::Pn,
        other => return Err(format!("`{s}`: unknown noise `{other}` (po: perceptual loss, pn: perceptual noise)")),
    };
    v.split(',')
        .map(|x| {
            let p: f64 = x.trim().parse().map_err(|_| format!("`{s}`: `{x}` is not a probability"))?;
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("`{s}`: p = {p} is outside [0, 1]"));
            }
            Ok(Noise { kind, p })
        })
        .collect()
}

/// SplitMix64: small, seedable, and the same on every platform.
pub(crate) struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box–Muller).
    pub(crate) fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// FNV-1a of a string, to key the generator by scene.
fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// The scene's agents with noise applied, and (corrupted, observed) history-frame counts.
pub fn apply(scene: &Scene, noise: Noise, seed: u64) -> (Vec<Agent>, u64, u64) {
    let mut agents = scene.agents.clone();
    let (mut corrupted, mut observed) = (0u64, 0u64);
    if noise.p <= 0.0 {
        let observed = agents.iter().map(|a| a.history_valid.iter().filter(|&&v| v).count() as u64).sum();
        return (agents, 0, observed);
    }
    for (i, agent) in agents.iter_mut().enumerate() {
        let mut rng = Rng::new(seed ^ fnv(&scene.scene_id).rotate_left(17) ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let original = agent.history.clone();
        let mut previous: Option<usize> = None;
        for f in 0..agent.history.len() {
            if !agent.history_valid[f] {
                continue;
            }
            observed += 1;
            let hit = rng.uniform() < noise.p;
            match noise.kind {
                NoiseKind::Po => {
                    let _ = rng.normal(); // keep the stream aligned across kinds
                    if hit {
                        agent.features[f][0] = 0.0;
                        agent.features[f][1] = 0.0;
                        corrupted += 1;
                    }
                }
                NoiseKind::Pn => {
                    let (nx, ny) = (rng.normal(), rng.normal());
                    if hit {
                        let v = previous.map_or(0.0, |q| {
                            let d = ((original[f][0] - original[q][0]) as f64).hypot((original[f][1] - original[q][1]) as f64);
                            let dt = scene.timestamps[f] - scene.timestamps[q];
                            if dt > 0.0 { d / dt } else { 0.0 }
                        });
                        let sigma = (v / 100.0).sqrt();
                        agent.history[f][0] += (sigma * nx) as f32;
                        agent.history[f][1] += (sigma * ny) as f32;
                        corrupted += 1;
                    }
                }
            }
            previous = Some(f);
        }
        if noise.kind == NoiseKind::Pn {
            recompute_deltas(agent);
            agent.position = agent.history[agent.history.len() - 1];
        }
    }
    (agents, corrupted, observed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_levels() {
        assert_eq!(Noise::parse("po=0.05").unwrap(), Noise { kind: NoiseKind::Po, p: 0.05 });
        assert_eq!(parse_sweep("pn=0.01,0.03").unwrap().len(), 2);
        assert!(Noise::parse("px=0.1").is_err());
        assert!(Noise::parse("po=2").is_err());
        assert!(Noise::parse("po=0.1,0.2").is_err());
    }

    #[test]
    fn generator_is_uniform_and_normal_enough() {
        let mut r = Rng::new(7);
        let u: Vec<f64> = (0..100_000).map(|_| r.uniform()).collect();
        let mean = u.iter().sum::<f64>() / u.len() as f64;
        assert!((mean - 0.5).abs() < 0.01);
        let n: Vec<f64> = (0..100_000).map(|_| r.normal()).collect();
        let m = n.iter().sum::<f64>() / n.len() as f64;
        let v = n.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n.len() as f64;
        assert!(m.abs() < 0.02 && (v - 1.0).abs() < 0.02, "{m} {v}");
    }
}
