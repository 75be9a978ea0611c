//! Maneuver decisions (S N D F I U) and lane-decision ground truth (SPEC §4, paper Table 2).
//! [`label_scene`] is a pure function of a scene and the label thresholds.

pub mod kinematics;
pub mod lanes;

use std::borrow::Cow;
use std::collections::{BTreeSet, HashMap};

use crate::config::LabelConfig;
use crate::util::geometry::heading_difference;
use crate::scene::Scene;
use crate::sequence::{FRAMES, HIST, T0};
use kinematics::{Trajectory, headings, longest_stop, speed, velocities};
use lanes::SceneLanes;

pub use crate::maneuver::Maneuver;

/// The quantities behind a label (what `--explain` prints and the label shard stores).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Measurements {
    pub valid_history: usize,
    pub valid_future: usize,
    /// Smoothed speed at t = 0, m/s (NaN when undefined).
    pub speed_t0: f64,
    /// Minimum smoothed speed over the future, m/s.
    pub min_future_speed: f64,
    /// Longest stop in the future (speed below stop_speed), s.
    pub stop_duration: f64,
    /// Lane ids the agent is matched to, t = 0 then the future, repeats collapsed.
    pub lane_sequence: Vec<i64>,
    /// A move to a lane not linked by predecessor / successor but sideways.
    pub lane_change: bool,
    /// Largest |change| of lateral offset from the t = 0 lane path while the heading deviated
    /// from the lane by more than nudge_angle, m.
    pub nudge_offset: f64,
    /// Share of the observed future frames with a leader.
    pub follow_share: f64,
    /// Most frequent leader (track id) and its mean gap, m.
    pub leader: Option<(String, f64)>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct AgentLabel {
    pub agent_index: usize,
    pub track_id: String,
    pub maneuver: Maneuver,
    pub measured: Measurements,
    /// Lane-decision ground truth: positive vector indices, ascending.
    pub lane_positive: Vec<u32>,
}

struct AgentMotion {
    traj: Trajectory,
    vel: [Option<[f64; 2]>; FRAMES],
    heading: [Option<f64>; FRAMES],
    /// The matched lane vector at t = 0 and in the future (history frames are not matched).
    lane: [Option<u32>; FRAMES],
    /// Vectors within lane_match_distance aligned with the motion, frames T0.. (with distances).
    near: Vec<Vec<(u32, f64)>>,
}

/// Labels every agent of a scene.
pub fn label_scene(scene: &Scene, cfg: &LabelConfig) -> Vec<AgentLabel> {
    let lanes = SceneLanes::new(scene);
    let match_angle = cfg.lane_match_angle_deg.to_radians();
    let motions: Vec<AgentMotion> = scene
        .agents
        .iter()
        .map(|a| {
            let traj = Trajectory::of(a, scene);
            let vel = velocities(&traj, cfg.smoothing_half_window);
            let heading = headings(&vel, &traj.valid, cfg.still_speed);
            let mut lane = [None; FRAMES];
            let mut near = vec![Vec::new(); FRAMES - T0];
            for f in T0..FRAMES {
                if traj.valid[f] {
                    near[f - T0] = lanes.near(traj.pos[f], heading[f], cfg.lane_match_distance, match_angle);
                    lane[f] = lanes::nearest(&near[f - T0]);
                }
            }
            AgentMotion { traj, vel, heading, lane, near }
        })
        .collect();
    let mut downstream: HashMap<i64, BTreeSet<i64>> = HashMap::new();
    (0..scene.agents.len())
        .map(|i| label_agent(i, scene, &lanes, &motions, &mut downstream, cfg))
        .collect()
}

fn label_agent(
    i: usize,
    scene: &Scene,
    lanes: &SceneLanes,
    motions: &[AgentMotion],
    downstream: &mut HashMap<i64, BTreeSet<i64>>,
    cfg: &LabelConfig,
) -> AgentLabel {
    let me = &motions[i];
    let t = &me.traj;
    let n = scene.timestamps.len().min(FRAMES);
    let mut m = Measurements {
        valid_history: t.valid_in(0..HIST),
        valid_future: t.valid_in(HIST..FRAMES),
        ..Measurements::default()
    };
    // Where the decision rule equals the matching rule, the per-frame candidates are reused.
    let same_rule = cfg.lane_decision_distance == cfg.lane_match_distance && cfg.lane_decision_angle_deg == cfg.lane_match_angle_deg;
    let angle = cfg.lane_decision_angle_deg.to_radians();
    let lane_positive = lane_decision(t, &me.vel, cfg, |f| {
        if same_rule {
            Cow::Borrowed(me.near[f - T0].as_slice())
        } else {
            Cow::Owned(lanes.near(t.pos[f], me.heading[f], cfg.lane_decision_distance, angle))
        }
    });

    m.speed_t0 = speed(me.vel[T0]).unwrap_or(f64::NAN);
    m.min_future_speed = (HIST..n).filter_map(|f| speed(me.vel[f])).fold(f64::NAN, f64::min);
    m.stop_duration = longest_stop(t, &me.vel, cfg.stop_speed);

    let (sequence, lane_change) = lane_sequence(me, lanes, n, cfg);
    m.lane_sequence = sequence;
    m.lane_change = lane_change;
    // Too short to judge (U): the costlier measurements below are skipped.
    let unknown = m.valid_history < cfg.min_history_frames || m.valid_future < cfg.min_future_frames;
    if !unknown {
        m.nudge_offset = nudge_offset(me, lanes, downstream, n, cfg);
        let (share, leader) = follow(i, motions, lanes, downstream, n, cfg);
        m.follow_share = share;
        m.leader = leader.map(|(j, gap)| (scene.agents[j].track_id.clone(), gap));
    }

    let maneuver = classify(&m, cfg);
    AgentLabel { agent_index: i, track_id: scene.agents[i].track_id.clone(), maneuver, measured: m, lane_positive }
}

/// N, first part: the lanes the agent is matched to at t = 0 and over its future, in order
/// (repeats dropped), and whether it changes lane: two consecutive lanes that are not linked
/// along the lane graph and either lie side by side or are more than `lane_change_jump` apart
/// laterally.
fn lane_sequence(me: &AgentMotion, lanes: &SceneLanes, n: usize, cfg: &LabelConfig) -> (Vec<i64>, bool) {
    let mut seq: Vec<(usize, u32)> = Vec::new();
    for f in std::iter::once(T0).chain(HIST..n) {
        if let Some(v) = me.lane[f] {
            if seq.last().is_none_or(|&(_, w)| lanes.lane_of(w) != lanes.lane_of(v)) {
                seq.push((f, v));
            }
        }
    }
    let mut change = false;
    for w in seq.windows(2) {
        let (a, b) = (lanes.lane_of(w[0].1), lanes.lane_of(w[1].1));
        if lanes.linked(a, b) {
            continue;
        }
        if lanes.sideways(a, b) || lanes.lateral_gap(w[1].1, a) > cfg.lane_change_jump {
            change = true;
        }
    }
    (seq.iter().map(|&(_, v)| lanes.lane_of(v)).collect(), change)
}

/// N, second part: the largest lateral drift off the t = 0 lane path (its lanes and
/// everything downstream of them) over the future frames where the heading deviates from the
/// lane by more than `nudge_angle_deg`. Where lanes overlap at t = 0 (junctions), the path
/// starts from every lane the agent could be on: each lane with a vector within
/// lane_match_distance aligned with its motion. 0 without a lane at t = 0.
fn nudge_offset(me: &AgentMotion, lanes: &SceneLanes, downstream: &mut HashMap<i64, BTreeSet<i64>>, n: usize, cfg: &LabelConfig) -> f64 {
    let t = &me.traj;
    let mut offset: f64 = 0.0;
    if me.lane[T0].is_none() {
        return offset;
    }
    let mut path = BTreeSet::new();
    for &(v, _) in &me.near[0] {
        let l = lanes.lane_of(v);
        path.extend(downstream.entry(l).or_insert_with(|| lanes.downstream(l)).iter().copied());
    }
    let mask = lanes.lane_mask(&path);
    let Some((o0, _)) = lanes.offset_from_lanes(t.pos[T0], &mask) else { return offset };
    for f in HIST..n {
        let (Some(h), true) = (me.heading[f], t.valid[f]) else { continue };
        if let Some((o, lh)) = lanes.offset_from_lanes(t.pos[f], &mask) {
            if heading_difference(h, lh) > cfg.nudge_angle_deg.to_radians() {
                offset = offset.max((o - o0).abs());
            }
        }
    }
    offset
}

/// F: the share of the future frames in which another agent is ahead of agent `i` on its lane
/// path (its lane and everything downstream), within `follow_headway` × speed +
/// `follow_gap_offset` (at most `follow_max_gap`) and `follow_lateral` sideways; and the leader:
/// the agent ahead in most frames (the lower index on ties) with its mean gap.
fn follow(
    i: usize,
    motions: &[AgentMotion],
    lanes: &SceneLanes,
    downstream: &mut HashMap<i64, BTreeSet<i64>>,
    n: usize,
    cfg: &LabelConfig,
) -> (f64, Option<(usize, f64)>) {
    let me = &motions[i];
    let t = &me.traj;
    let mut lead_frames = 0usize;
    let mut leaders: HashMap<usize, (usize, f64)> = HashMap::new();
    for f in HIST..n {
        let (Some(h), Some(v), Some(s)) = (me.heading[f], me.lane[f], speed(me.vel[f])) else { continue };
        let path = downstream.entry(lanes.lane_of(v)).or_insert_with(|| lanes.downstream(lanes.lane_of(v)));
        let reach = (cfg.follow_headway * s + cfg.follow_gap_offset).min(cfg.follow_max_gap);
        let (c, sn) = (h.cos(), h.sin());
        let mut best: Option<(usize, f64)> = None;
        for (j, other) in motions.iter().enumerate() {
            if j == i || !other.traj.valid[f] {
                continue;
            }
            // The cheap geometric test first; the lane-path lookup only for agents that pass it.
            let d = [other.traj.pos[f][0] - t.pos[f][0], other.traj.pos[f][1] - t.pos[f][1]];
            let lon = c * d[0] + sn * d[1];
            let lat = -sn * d[0] + c * d[1];
            if !(lon > 0.0 && lon <= reach && lat.abs() <= cfg.follow_lateral && best.is_none_or(|b| lon < b.1)) {
                continue;
            }
            let Some(ov) = other.lane[f] else { continue };
            if path.contains(&lanes.lane_of(ov)) {
                best = Some((j, lon));
            }
        }
        if let Some((j, gap)) = best {
            lead_frames += 1;
            let e = leaders.entry(j).or_insert((0, 0.0));
            e.0 += 1;
            e.1 += gap;
        }
    }
    let valid_future = t.valid_in(HIST..FRAMES);
    let share = if valid_future > 0 { lead_frames as f64 / valid_future as f64 } else { 0.0 };
    let leader = leaders.iter().max_by(|a, b| a.1.0.cmp(&b.1.0).then(b.0.cmp(a.0))).map(|(&j, &(k, g))| (j, g / k as f64));
    (share, leader)
}

/// The priority rule S > N > D > F > I, with U for tracks too short to judge.
pub fn classify(m: &Measurements, cfg: &LabelConfig) -> Maneuver {
    if m.valid_history < cfg.min_history_frames || m.valid_future < cfg.min_future_frames {
        return Maneuver::Unknown;
    }
    if m.stop_duration >= cfg.stop_duration {
        return Maneuver::Stop;
    }
    if m.lane_change || m.nudge_offset > cfg.nudge_offset {
        return Maneuver::Nudge;
    }
    if m.speed_t0.is_finite()
        && m.min_future_speed.is_finite()
        && m.speed_t0 - m.min_future_speed >= cfg.decel_min_drop.max(cfg.decel_min_ratio * m.speed_t0)
    {
        return Maneuver::Decelerate;
    }
    if m.follow_share >= cfg.follow_min_share {
        return Maneuver::Follow;
    }
    Maneuver::Ignore
}

/// Lane vectors within `lane_decision_distance` of an observed future position whose heading is
/// within `lane_decision_angle` of the motion there (`candidates(f)`: those vectors with their
/// distances); where the agent is still (slower than still_speed), only the vector it stands on:
/// the nearest candidate (lowest index on ties), aligned with its last heading when it has one.
pub fn lane_decision<'a>(
    t: &Trajectory,
    vel: &[Option<[f64; 2]>; FRAMES],
    cfg: &LabelConfig,
    candidates: impl Fn(usize) -> Cow<'a, [(u32, f64)]>,
) -> Vec<u32> {
    let mut out = BTreeSet::new();
    for f in HIST..FRAMES {
        if !t.valid[f] {
            continue;
        }
        let near = candidates(f);
        if speed(vel[f]).is_some_and(|s| s >= cfg.still_speed) {
            out.extend(near.iter().map(|x| x.0));
        } else {
            out.extend(lanes::nearest(&near));
        }
    }
    out.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn judged() -> Measurements {
        Measurements { valid_history: 20, valid_future: 30, speed_t0: 10.0, min_future_speed: 9.5, ..Measurements::default() }
    }

    #[test]
    fn classify_follows_the_priority_s_n_d_f_i() {
        let cfg = LabelConfig::default();
        let m = judged();
        assert_eq!(classify(&m, &cfg), Maneuver::Ignore);
        assert_eq!(classify(&Measurements { follow_share: 0.5, ..m.clone() }, &cfg), Maneuver::Follow);
        // D: a drop of at least max(1.5 m/s, 20 % of v0); 10 → 8 is 2.0 = 20 %.
        assert_eq!(classify(&Measurements { min_future_speed: 8.0, follow_share: 1.0, ..m.clone() }, &cfg), Maneuver::Decelerate);
        assert_eq!(classify(&Measurements { min_future_speed: 8.1, ..m.clone() }, &cfg), Maneuver::Ignore);
        // A slow agent: 3 → 1.6 is only 1.4 m/s.
        assert_eq!(classify(&Measurements { speed_t0: 3.0, min_future_speed: 1.6, ..m.clone() }, &cfg), Maneuver::Ignore);
        assert_eq!(classify(&Measurements { nudge_offset: 1.1, min_future_speed: 0.0, ..m.clone() }, &cfg), Maneuver::Nudge);
        assert_eq!(classify(&Measurements { lane_change: true, ..m.clone() }, &cfg), Maneuver::Nudge);
        assert_eq!(classify(&Measurements { stop_duration: 1.0, lane_change: true, ..m.clone() }, &cfg), Maneuver::Stop);
        assert_eq!(classify(&Measurements { valid_future: 19, stop_duration: 5.0, ..m.clone() }, &cfg), Maneuver::Unknown);
        assert_eq!(classify(&Measurements { valid_history: 9, ..m }, &cfg), Maneuver::Unknown);
    }
}
