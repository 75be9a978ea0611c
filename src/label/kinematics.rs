//! Speeds and motion headings from positions and the real timestamps (SPEC §4).

use crate::scene::{Agent, Scene};
use crate::sequence::{FRAMES, HIST};

/// One agent's 50 frames in the scene frame, with the scene's real timestamps.
#[derive(Debug, Clone)]
pub struct Trajectory {
    pub pos: [[f64; 2]; FRAMES],
    pub valid: [bool; FRAMES],
    /// Seconds relative to t = 0; frames the sequence lacks (test split) are invalid.
    pub time: [f64; FRAMES],
}

impl Trajectory {
    pub fn of(agent: &Agent, scene: &Scene) -> Trajectory {
        let mut t = Trajectory { pos: [[0.0; 2]; FRAMES], valid: [false; FRAMES], time: [f64::NAN; FRAMES] };
        for f in 0..FRAMES.min(scene.timestamps.len()) {
            t.time[f] = scene.timestamps[f];
        }
        for f in 0..HIST {
            t.pos[f] = [agent.history[f][0] as f64, agent.history[f][1] as f64];
            t.valid[f] = agent.history_valid[f];
        }
        for k in 0..FRAMES - HIST {
            let f = HIST + k;
            t.pos[f] = [agent.future[k][0] as f64, agent.future[k][1] as f64];
            t.valid[f] = agent.future_valid[k] && f < scene.timestamps.len();
        }
        t
    }

    pub fn valid_in(&self, frames: std::ops::Range<usize>) -> usize {
        frames.filter(|&f| self.valid[f]).count()
    }
}

/// Smoothed velocity at each observed frame: the displacement between the first and last
/// observed frames within ±`half` frames, over their real time difference. None where the frame
/// is not observed or the window holds a single observation.
pub fn velocities(t: &Trajectory, half: usize) -> [Option<[f64; 2]>; FRAMES] {
    let mut out = [None; FRAMES];
    for f in 0..FRAMES {
        if !t.valid[f] {
            continue;
        }
        let lo = f.saturating_sub(half);
        let hi = (f + half).min(FRAMES - 1);
        let a = (lo..=hi).find(|&k| t.valid[k]);
        let b = (lo..=hi).rev().find(|&k| t.valid[k]);
        if let (Some(a), Some(b)) = (a, b) {
            let dt = t.time[b] - t.time[a];
            if b > a && dt > 0.0 {
                out[f] = Some([(t.pos[b][0] - t.pos[a][0]) / dt, (t.pos[b][1] - t.pos[a][1]) / dt]);
            }
        }
    }
    out
}

pub fn speed(v: Option<[f64; 2]>) -> Option<f64> {
    v.map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt())
}

/// Motion heading at each observed frame: the velocity's direction while moving at least
/// `still_speed`; while nearly still, the last heading it had while moving (or, before it first
/// moves, the first one). None when the agent never moves.
pub fn headings(vel: &[Option<[f64; 2]>; FRAMES], valid: &[bool; FRAMES], still_speed: f64) -> [Option<f64>; FRAMES] {
    let moving = |f: usize| vel[f].filter(|v| (v[0] * v[0] + v[1] * v[1]).sqrt() >= still_speed).map(|v| v[1].atan2(v[0]));
    let first = (0..FRAMES).find_map(moving);
    let mut out = [None; FRAMES];
    let mut last = first;
    for f in 0..FRAMES {
        if let Some(h) = moving(f) {
            last = Some(h);
        }
        if valid[f] {
            out[f] = last;
        }
    }
    out
}

/// Duration of the longest run of consecutive observed future frames slower than `below`,
/// each frame standing for half the interval to each neighbour (10 frames at 0.1 s = 1.0 s).
pub fn longest_stop(t: &Trajectory, vel: &[Option<[f64; 2]>; FRAMES], below: f64) -> f64 {
    let n = t.time.iter().take_while(|x| !x.is_nan()).count();
    let span = |f: usize| {
        let back = if f > 0 { (t.time[f] - t.time[f - 1]) / 2.0 } else { 0.0 };
        let fwd = if f + 1 < n { (t.time[f + 1] - t.time[f]) / 2.0 } else { back };
        let back = if f > 0 { back } else { fwd };
        back + fwd
    };
    let (mut best, mut run) = (0.0f64, 0.0f64);
    for f in HIST..n {
        match speed(vel[f]) {
            Some(s) if s < below => {
                run += span(f);
                best = best.max(run);
            }
            _ => run = 0.0,
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj(times: &[f64], x: impl Fn(usize) -> f64) -> Trajectory {
        let mut t = Trajectory { pos: [[0.0; 2]; FRAMES], valid: [true; FRAMES], time: [0.0; FRAMES] };
        for f in 0..FRAMES {
            t.time[f] = times[f];
            t.pos[f] = [x(f), 0.0];
        }
        t
    }

    #[test]
    fn speeds_use_real_timestamps() {
        // Irregular ticks: 0.1 s except a 0.5 s gap between frames 29 and 30; 1 m per frame.
        let mut times = [0.0; FRAMES];
        for f in 1..FRAMES {
            times[f] = times[f - 1] + if f == 30 { 0.5 } else { 0.1 };
        }
        let t = traj(&times, |f| f as f64);
        let v = velocities(&t, 2);
        assert!((speed(v[10]).unwrap() - 10.0).abs() < 1e-9, "4 m in 0.4 s");
        // Around the gap: frames 28..32 span 0.1+0.1+0.5+0.1 = 0.8 s for 4 m.
        assert!((speed(v[30]).unwrap() - 5.0).abs() < 1e-9);
        // Window clipped at the ends: frames 0..2 → 2 m in 0.2 s.
        assert!((speed(v[0]).unwrap() - 10.0).abs() < 1e-9);
    }

    #[test]
    fn stop_duration_counts_consecutive_slow_frames() {
        let times: Vec<f64> = (0..FRAMES).map(|f| f as f64 * 0.1).collect();
        // Moves 1 m per frame until frame 30, then stands still: frames 32.. are slow.
        let t = traj(&times, |f| f.min(30) as f64);
        let v = velocities(&t, 2);
        assert!(speed(v[31]).unwrap() > 0.5 && speed(v[32]).unwrap() == 0.0);
        let d = longest_stop(&t, &v, 0.5);
        assert!((d - 1.8).abs() < 1e-9, "frames 32..49: 18 frames × 0.1 s, got {d}");
        let h = headings(&v, &t.valid, 0.5);
        assert_eq!(h[45], Some(0.0), "still: keeps its last moving heading");
    }
}
