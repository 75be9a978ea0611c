//! Following, the measurement behind F: the share of the future in which another agent is
//! ahead of the agent on its lane path — on its straight heading line, or along the lanes it
//! drives round a bend or through a junction — and the leader it follows most.

use std::collections::{BTreeSet, HashMap};

use super::kinematics;
use super::lanes::SceneLanes;
use super::{AgentMotion, Motions, downstream_of};
use crate::config::LabelConfig;
use crate::util::geometry::heading_difference;
use crate::util::hash::IdHashing;

/// The lanes the agent drives — those of its lane decision (`lane_positive`), each held
/// lane_decision_hold (a lane the nearest match only flickers to, at a junction, is not
/// driven) — and everything downstream of the last of them in its lane `sequence`: where a
/// leader along the path may be ([`leader_along_path`]; a car taking the other branch of a fork
/// is on the t = 0 lane's downstream, not on the agent's path).
pub(super) fn driven_lanes(
    lanes: &SceneLanes,
    downstream: &mut HashMap<i64, BTreeSet<i64>, IdHashing>,
    lane_positive: &[u32],
    sequence: &[(usize, u32)],
) -> BTreeSet<i64> {
    let mut driven: BTreeSet<i64> = lane_positive.iter().map(|&v| lanes.lane_of(v)).collect();
    if let Some(&(_, last)) = sequence.iter().rev().find(|&&(_, v)| driven.contains(&lanes.lane_of(v))) {
        driven.extend(downstream_of(downstream, lanes, lanes.lane_of(last)).iter().copied());
    }
    driven
}

/// What [`follow`] measured: the share of the future time with a leader, the share with one
/// found only along the lane path ([`leader_along_path`]), and the leader.
pub(super) struct Following {
    pub(super) share: f64,
    pub(super) along_path_share: f64,
    pub(super) leader: Option<(usize, f64)>,
}

/// F: the share of the future time in which the agent is moving and another agent is ahead
/// of it on its lane path — any of its candidate lanes at that frame (not only the nearest)
/// and everything downstream of them — within `follow_headway` × speed + `follow_gap_offset`
/// (at most `follow_max_gap`) and `follow_lateral` sideways; the other agent counts when any of
/// its own candidate lanes lies on that path. Ahead and sideways are measured along the
/// agent's straight heading, or, where that fails (a queue round a bend or through a
/// junction), along the lanes the agent drives ([`leader_along_path`]). Any leader counts, not one: the
/// leader may change. The leader reported: the agent ahead in most frames (the lower index on
/// ties) with its mean gap.
pub(super) fn follow(
    i: usize,
    motions: &Motions,
    lanes: &SceneLanes,
    downstream: &mut HashMap<i64, BTreeSet<i64>, IdHashing>,
    driven: &BTreeSet<i64>,
    n: usize,
    cfg: &LabelConfig,
) -> Following {
    let me = &motions.agents[i];
    let t = &me.traj;
    let (mut lead_time, mut path_time) = (0.0, 0.0);
    let mut leaders: HashMap<usize, (usize, f64), IdHashing> = HashMap::default();
    // Every lane path the agent may need, computed (or found cached) before the frame loop, so
    // the loop only reads them.
    cache_lane_paths(me, lanes, downstream);
    let search = LeaderSearch { i, motions, lanes, driven, cfg };
    let downstream = &*downstream;
    let mut paths: Vec<&BTreeSet<i64>> = Vec::new();
    let t0 = t.t0();
    for f in t.future().take_while(|&f| f < n) {
        let (Some(h), Some(s)) = (me.heading[f], me.speed(f)) else { continue };
        if s < cfg.still_speed || me.near[f - t0].is_empty() {
            continue;
        }
        lane_paths(&mut paths, &me.near[f - t0], lanes, downstream);
        let reach = (cfg.follow_headway * s + cfg.follow_gap_offset).min(cfg.follow_max_gap);
        if let Some((j, gap, along_path)) = search.nearest_at(f, h, reach, &paths) {
            let span = kinematics::frame_span(&t.time, n, f);
            lead_time += span;
            if along_path {
                path_time += span;
            }
            let e = leaders.entry(j).or_insert((0, 0.0));
            e.0 += 1;
            e.1 += gap;
        }
    }
    // Shares of time, not of frames: on irregular ticks a frame stands for its own span.
    let future_time: f64 = t.future().take_while(|&f| f < n).filter(|&f| t.valid[f]).map(|f| kinematics::frame_span(&t.time, n, f)).sum();
    let share = |x: f64| if future_time > 0.0 { x / future_time } else { 0.0 };
    let leader = leaders.iter().max_by(|a, b| a.1.0.cmp(&b.1.0).then(b.0.cmp(a.0))).map(|(&j, &(k, g))| (j, g / k as f64));
    Following { share: share(lead_time), along_path_share: share(path_time), leader }
}

/// Fills `downstream` with the lane path of every lane the agent has a candidate vector on at
/// some frame (what [`lane_paths`] reads).
fn cache_lane_paths(me: &AgentMotion, lanes: &SceneLanes, downstream: &mut HashMap<i64, BTreeSet<i64>, IdHashing>) {
    for near in &me.near {
        for &(v, _) in near {
            let l = lanes.lane_of(v);
            downstream_of(downstream, lanes, l);
        }
    }
}

/// The agent's lane paths at one frame, into `paths`: everything downstream of the lane of
/// each of its candidate vectors `near` (a run of vectors on one lane counts it once).
fn lane_paths<'d>(
    paths: &mut Vec<&'d BTreeSet<i64>>,
    near: &[(u32, f64)],
    lanes: &SceneLanes,
    downstream: &'d HashMap<i64, BTreeSet<i64>, IdHashing>,
) {
    paths.clear();
    let mut last = None;
    for &(v, _) in near {
        let l = lanes.lane_of(v);
        if last != Some(l) {
            paths.extend(downstream.get(&l));
            last = Some(l);
        }
    }
}

/// Who looks for a leader in [`follow`]: agent `i` of `motions`, among the scene's lanes, on
/// the lanes it drives ([`driven_lanes`]).
struct LeaderSearch<'a> {
    i: usize,
    motions: &'a Motions<'a>,
    lanes: &'a SceneLanes<'a>,
    driven: &'a BTreeSet<i64>,
    cfg: &'a LabelConfig,
}

impl LeaderSearch<'_> {
    /// The leader at future step `f`, where the agent moves with heading `h` and looks `reach`
    /// ahead on its lane `paths` ([`lane_paths`]): the nearest other agent ahead on the
    /// straight heading line with a candidate lane on those paths, or, off that line, along
    /// the lanes it drives ([`leader_along_path`]). (agent, gap, found only along the path).
    fn nearest_at(&self, f: usize, h: f64, reach: f64, paths: &[&BTreeSet<i64>]) -> Option<(usize, f64, bool)> {
        let (i, lanes, cfg) = (self.i, self.lanes, self.cfg);
        let me = &self.motions.agents[i];
        let t = &me.traj;
        let on_driven = |lane: i64| self.driven.contains(&lane);
        let on_path = |lane: i64| paths.iter().any(|d| d.contains(&lane));
        let (c, sn) = (h.cos(), h.sin());
        // (agent, gap, found only along the path)
        let mut best: Option<(usize, f64, bool)> = None;
        // The nearest, the lowest index among equals: whatever order the candidates come in.
        let nearer = |best: Option<(usize, f64, bool)>, j: usize, gap: f64| best.is_none_or(|b| gap < b.1 || (gap == b.1 && j < b.0));
        for j in self.motions.candidates(f, t.pos[f], reach).filter(|&j| j != i) {
            // The cheap geometric tests first; the lane-path lookups only for agents that pass them.
            let Some(other) = self.motions.within(j, f, t.pos[f], reach) else { continue };
            let d = [other.traj.pos[f][0] - t.pos[f][0], other.traj.pos[f][1] - t.pos[f][1]];
            let lon = c * d[0] + sn * d[1];
            let lat = -sn * d[0] + c * d[1];
            let in_line = lon > 0.0 && lon <= reach && lat.abs() <= cfg.follow_lateral;
            let near = other.near_at(f, lanes, cfg);
            if near.is_empty() {
                // Matched to no lane: the straight test alone, moving the agent's way.
                if in_line && nearer(best, j, lon) && turning_ahead(other, f, h, cfg) {
                    best = Some((j, lon, false));
                }
                continue;
            }
            if in_line {
                if nearer(best, j, lon) && near.iter().any(|&(v, _)| on_path(lanes.lane_of(v))) {
                    best = Some((j, lon, false));
                }
            } else if let Some(w) = super::lanes::nearest(near)
                && let Some(gap) = leader_along_path(lanes, t.pos[f], me.lane[f], other.traj.pos[f], w, &on_driven, reach, cfg)
                && nearer(best, j, gap)
            {
                best = Some((j, gap, true));
            }
        }
        best
    }
}

/// An agent in line ahead matched to no lane at frame `f` (its heading leaves every lane near it
/// by more than lane_match_angle_deg: mid-turn, a leader leading along a turn path) still leads
/// where it moves the way the agent does: its heading within lane_match_angle_deg of the agent's
/// `h` (the angle within which motion counts as along a lane), and moving. A car crossing in
/// front is at an angle and does not.
fn turning_ahead(other: &AgentMotion, f: usize, h: f64, cfg: &LabelConfig) -> bool {
    let moving = other.speed(f).is_some_and(|s| s >= cfg.still_speed);
    moving && other.heading[f].is_some_and(|g| heading_difference(g, h) <= cfg.lane_match_angle_deg.to_radians())
}

/// A leader along the lane path (F through curves and junctions): the other agent, at `q`
/// nearest to lane vector `w` (its own lane there, not any lane within lane_match_distance: off
/// the heading line, only the lane graph says the two are in one queue, and a sibling turn lane
/// within 2 m of the agent's is another path — gold fresh/val_15365 045132, a left turn beside
/// the AV turning on the inner lane, read as F), is on a lane of the agent's path (`on_path`: the
/// lanes it drives and those downstream of them), ahead
/// of the agent (at `p`, matched to lane vector `own`) along the lane graph by at most `reach` —
/// further along the same lane, or on a lane downstream of it — where the path bends between
/// them (their lane vectors' headings differ by more than follow_path_bend_deg), and sideways within
/// follow_lateral of the agent's own place across its lane: their signed offsets from their
/// lanes' centre lines differ by at most that. Returns the distance along the path, m: the gap. Straight-line
/// "ahead" and "sideways" fail for a queue round a bend, where the car 20 m ahead is metres
/// off the agent's heading line.
#[allow(clippy::too_many_arguments)]
fn leader_along_path(
    lanes: &SceneLanes,
    p: [f64; 2],
    own: Option<u32>,
    q: [f64; 2],
    w: u32,
    on_path: &dyn Fn(i64) -> bool,
    reach: f64,
    cfg: &LabelConfig,
) -> Option<f64> {
    let lb = lanes.lane_of(w);
    let v = own?;
    if !on_path(lb) {
        return None;
    }
    let (to, across) = (lanes.station(q, w), lanes.signed_offset(q, w));
    // Only where the path bends between the two: along a straight path (a straight crossing of a
    // junction too) the heading line is the path, and its test stands.
    let bend = heading_difference(lanes.heading(v), lanes.heading(w)) > cfg.follow_path_bend_deg.to_radians();
    if !bend || (lanes.signed_offset(p, v) - across).abs() > cfg.follow_lateral {
        return None;
    }
    lanes.path_distance(lanes.lane_of(v), lanes.station(p, v), lb, to, reach).filter(|&g| g > 0.0)
}
