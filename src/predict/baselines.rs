//! Reference predictors (paper §2.1): constant velocity (`cv`) and constant yaw rate and
//! acceleration (`cyra`), scored through the same path as any model.
//!
//! Both read only the contract's inputs. The per-step velocity is the last displacement
//! feature (Δx, Δy at t = 0); steps are taken as one tick apart, like a model would, and the
//! horizon is the inputs' t_fut.
//! Neither makes decisions: the maneuver output is I (ignore) for every agent, and the lane
//! output marks the vectors whose midpoint comes within 2 m of the most probable trajectory.

use super::{ModelInput, Prediction, Predictor};
use crate::error::Result;

/// Speed scales of cv's six modes and their probabilities (mode 0 is plain constant velocity).
pub const CV_SCALES: [f32; 6] = [1.0, 0.9, 1.1, 0.75, 1.25, 0.5];
pub const CV_PROBABILITIES: [f32; 6] = [0.5, 0.1, 0.1, 0.1, 0.1, 0.1];
/// Lane output: vectors whose midpoint is within this of the most probable trajectory.
pub const LANE_RADIUS: f32 = 2.0;
/// cyra's yaw rate is capped at this many radians per frame (about 1 rad/s at 10 Hz).
pub const MAX_YAW_RATE: f64 = 0.1;

pub struct ConstantVelocity;
pub struct ConstantYawRateAcceleration;

/// I for everyone, and lane vectors near mode 0.
fn decisions(input: &ModelInput, trajectories: &[f32], modes: usize, out: &mut Prediction) {
    let (a_n, v_n, horizon) = (input.num_agents, input.lanes.num_vectors, input.future_steps);
    out.maneuver = (0..a_n).flat_map(|_| [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]).collect();
    out.lane = vec![0.0; a_n * v_n];
    let r2 = LANE_RADIUS * LANE_RADIUS;
    for a in 0..a_n {
        let b = a * modes * horizon * 2;
        let points = &trajectories[b..b + 2 * horizon];
        // Only vectors inside the trajectory's box grown by the radius can be near it.
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for p in points.chunks_exact(2) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k] - LANE_RADIUS);
                hi[k] = hi[k].max(p[k] + LANE_RADIUS);
            }
        }
        for (v, l) in input.lanes.lane_positions.chunks_exact(2).enumerate() {
            let (lx, ly) = (l[0], l[1]);
            if lx < lo[0] || lx > hi[0] || ly < lo[1] || ly > hi[1] {
                continue;
            }
            let near = points.chunks_exact(2).any(|p| {
                let (dx, dy) = (p[0] - lx, p[1] - ly);
                dx * dx + dy * dy < r2
            });
            if near {
                out.lane[a * v_n + v] = 1.0;
            }
        }
    }
}

impl Predictor for ConstantVelocity {
    fn name(&self) -> String {
        "cv".into()
    }

    fn predict(&mut self, input: &ModelInput) -> Result<Prediction> {
        let (k_n, horizon, t0) = (CV_SCALES.len(), input.future_steps, input.history_steps - 1);
        let mut traj = Vec::with_capacity(input.num_agents * k_n * horizon * 2);
        for a in 0..input.num_agents {
            let f = input.feature(a, t0);
            let p = input.position(a);
            for s in CV_SCALES {
                for t in 0..horizon {
                    let c = (t + 1) as f32 * s;
                    traj.push(p[0] + c * f[0]);
                    traj.push(p[1] + c * f[1]);
                }
            }
        }
        let mut out = Prediction {
            num_agents: input.num_agents,
            num_modes: k_n,
            num_vectors: input.lanes.num_vectors,
            horizon,
            probabilities: (0..input.num_agents).flat_map(|_| CV_PROBABILITIES).collect(),
            trajectories: Vec::new(),
            maneuver: Vec::new(),
            lane: Vec::new(),
        };
        decisions(input, &traj, k_n, &mut out);
        out.trajectories = traj;
        Ok(out)
    }
}

impl Predictor for ConstantYawRateAcceleration {
    fn name(&self) -> String {
        "cyra".into()
    }

    fn predict(&mut self, input: &ModelInput) -> Result<Prediction> {
        let (horizon, t0) = (input.future_steps, input.history_steps - 1);
        let mut traj = Vec::with_capacity(input.num_agents * horizon * 2);
        // The two five-step windows before t = 0 (AV1: frames 10..14 and 15..19); with fewer
        // than ten history steps, constant velocity.
        let (w1, w2) = if t0 >= 9 { (t0 - 9..t0 - 4, t0 - 4..t0 + 1) } else { (0..0, 0..0) };
        for a in 0..input.num_agents {
            let p = input.position(a);
            // Mean displacement per step over the two windows (all observed), five steps
            // apart: yaw rate and acceleration per step; else constant velocity.
            let mean = |r: std::ops::Range<usize>| -> Option<[f64; 2]> {
                if r.is_empty() {
                    return None;
                }
                let mut s = [0.0, 0.0];
                for t in r.clone() {
                    let f = input.feature(a, t);
                    if f[3] <= 0.0 {
                        return None;
                    }
                    s[0] += f[0] as f64;
                    s[1] += f[1] as f64;
                }
                Some([s[0] / r.len() as f64, s[1] / r.len() as f64])
            };
            let last = input.feature(a, t0);
            let (v1, v2) = match (mean(w1.clone()), mean(w2.clone())) {
                (Some(v1), Some(v2)) => (v1, v2),
                _ => ([last[0] as f64, last[1] as f64], [last[0] as f64, last[1] as f64]),
            };
            let (s1, s2) = (v1[0].hypot(v1[1]), v2[0].hypot(v2[1]));
            let (omega, accel) = if s1 > 0.05 && s2 > 0.05 {
                let w = crate::util::geometry::wrap_angle(v2[1].atan2(v2[0]) - v1[1].atan2(v1[0])) / 5.0;
                (w.clamp(-MAX_YAW_RATE, MAX_YAW_RATE), (s2 - s1) / 5.0)
            } else {
                (0.0, 0.0)
            };
            let h0 = v2[1].atan2(v2[0]);
            let (mut x, mut y) = (p[0] as f64, p[1] as f64);
            for t in 1..=horizon {
                let s = (s2 + accel * t as f64).max(0.0);
                let h = h0 + omega * t as f64;
                x += s * h.cos();
                y += s * h.sin();
                traj.push(x as f32);
                traj.push(y as f32);
            }
        }
        let mut out = Prediction {
            num_agents: input.num_agents,
            num_modes: 1,
            num_vectors: input.lanes.num_vectors,
            horizon,
            probabilities: vec![1.0; input.num_agents],
            trajectories: Vec::new(),
            maneuver: Vec::new(),
            lane: Vec::new(),
        };
        decisions(input, &traj, 1, &mut out);
        out.trajectories = traj;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::LaneInput;

    fn input(deltas: [[f32; 2]; 2]) -> ModelInput<'static> {
        let mut f = vec![0.0; 20 * 4];
        for (i, t) in [18usize, 19].iter().enumerate() {
            f[t * 4] = deltas[i][0];
            f[t * 4 + 1] = deltas[i][1];
            f[t * 4 + 3] = 1.0;
        }
        let lanes = LaneInput {
            num_vectors: 2,
            lane_features: vec![0.0; 12],
            lane_positions: vec![10.0, 1.0, 50.0, 50.0],
            edges: vec![Vec::new(); 16],
        };
        ModelInput {
            num_agents: 1,
            history_steps: 20,
            future_steps: 30,
            agent_features: f,
            agent_positions: vec![0.0, 0.0],
            lanes: Box::leak(Box::new(lanes)),
        }
    }

    #[test]
    fn the_horizon_follows_the_time_base() {
        // 50 history steps and 60 future ones (Argoverse 2): the last displacement is at step 49.
        let mut inp = input([[0.0, 0.0], [0.0, 0.0]]);
        inp.history_steps = 50;
        inp.future_steps = 60;
        inp.agent_features = vec![0.0; 50 * 4];
        inp.agent_features[49 * 4] = 0.5;
        inp.agent_features[49 * 4 + 3] = 1.0;
        for p in [ConstantVelocity.predict(&inp).unwrap(), ConstantYawRateAcceleration.predict(&inp).unwrap()] {
            let m0: Vec<[f32; 2]> = p.trajectory(0, 0).collect();
            assert_eq!((p.horizon, m0.len()), (60, 60));
            assert_eq!(m0[59], [30.0, 0.0], "60 steps of 0.5 m");
        }
    }

    #[test]
    fn constant_velocity_extrapolates_the_last_displacement() {
        let p = ConstantVelocity.predict(&input([[1.0, 0.0], [1.0, 0.0]])).unwrap();
        let m0: Vec<[f32; 2]> = p.trajectory(0, 0).collect();
        assert_eq!(m0[0], [1.0, 0.0]);
        assert_eq!(m0[29], [30.0, 0.0]);
        let m5: Vec<[f32; 2]> = p.trajectory(0, 5).collect();
        assert_eq!(m5[29], [15.0, 0.0]);
        assert_eq!(p.maneuver(0).unwrap(), [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        assert_eq!(p.lane(0).unwrap(), [1.0, 0.0], "(10, 1) is 1 m from the path, (50, 50) far");
    }

    #[test]
    fn cyra_turns_and_accelerates() {
        // Speed 1 + 0.02 f, heading 0.02 f per frame over frames 10..19.
        let mut inp = input([[0.0, 0.0], [0.0, 0.0]]);
        for t in 10..20 {
            let (s, h) = (1.0 + 0.02 * (t - 10) as f32, 0.02 * (t - 10) as f32);
            inp.agent_features[t * 4] = s * h.cos();
            inp.agent_features[t * 4 + 1] = s * h.sin();
            inp.agent_features[t * 4 + 3] = 1.0;
        }
        let p = ConstantYawRateAcceleration.predict(&inp).unwrap();
        let m: Vec<[f32; 2]> = p.trajectory(0, 0).collect();
        // Window means: speed ≈ 1.04 → 1.14, heading ≈ 0.04 → 0.14: per frame +0.02 each.
        // First step: speed ≈ 1.16 at heading ≈ 0.16.
        assert!((m[0][0] - 1.16 * 0.16f32.cos()).abs() < 0.01 && (m[0][1] - 1.16 * 0.16f32.sin()).abs() < 0.01, "{:?}", m[0]);
        assert_eq!(p.num_modes, 1);
        // Without the history frames it falls back to constant velocity.
        let cv = ConstantYawRateAcceleration.predict(&input([[1.0, 0.0], [1.0, 0.0]])).unwrap();
        assert_eq!(cv.trajectory(0, 0).nth(29), Some([30.0, 0.0]));
    }
}
