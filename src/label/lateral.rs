//! Lateral motion, the measurements behind N: the agent's sequence of matched lanes and how
//! long it holds a lane reached sideways (a lane change), and its lateral shift from the t = 0
//! lane path against a reference taken before the manoeuvre (a lane change's shift, a nudge),
//! with the tracker's sideways steps removed (docs/reference.md §4.4).

use std::collections::{BTreeSet, HashMap};

use super::kinematics::{self, Trajectory};
use super::lanes::SceneLanes;
use super::{AgentMotion, LateralUnmeasured, downstream_of};
use crate::config::LabelConfig;
use crate::map::TurnDirection;
use crate::timebase::TimeBase;
use crate::util::geometry::heading_difference;
use crate::util::hash::IdHashing;

/// The agent's matched lane vector at each change of lane, from its `matches`
/// ([`lane_matches`]): a match kept where its lane differs from the previous one.
pub(super) fn lane_sequence(matches: &[(usize, u32)], lanes: &SceneLanes) -> Vec<(usize, u32)> {
    let mut seq: Vec<(usize, u32)> = Vec::new();
    for &(f, v) in matches {
        if seq.last().is_none_or(|&(_, w)| lanes.lane_of(w) != lanes.lane_of(v)) {
            seq.push((f, v));
        }
    }
    seq
}

/// The agent's matched lane vector at each step that has one, t = 0 then the future before `n`:
/// (step, vector), what [`lane_sequence`] collapses and `Measurements::lane_matches` keeps.
pub(super) fn lane_matches(me: &AgentMotion, n: usize) -> Vec<(usize, u32)> {
    let t = &me.traj;
    std::iter::once(t.t0()).chain(t.history_steps..n).filter_map(|f| me.lane[f].map(|v| (f, v))).collect()
}

/// What [`sideways_hold`] measured.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct SidewaysHold {
    /// The longest stay on a lane reached sideways, s.
    pub(super) longest: f64,
    /// The agent is still on such a lane at the end of its observed future (the window cuts
    /// the stay short).
    pub(super) to_the_end: bool,
}

impl SidewaysHold {
    /// A lane reached sideways is held: for lane_change_hold, or to the window's end.
    pub(super) fn holds(&self, cfg: &LabelConfig) -> bool {
        self.longest >= cfg.lane_change_hold || self.to_the_end
    }
}

/// A lane change straddling t = 0: the agent crossed onto its t = 0 lane from a lane beside
/// within lateral_reference_lookback_seconds before t = 0 and holds it (`entered`, measured
/// with that move, holds), no move in the future does (`future`), and it is still moving over
/// from t = 0 on: its signed offset from the lanes it drives changes by at least nudge_offset
/// after t = 0 (`driven`). The paper's decision is what the agent does from now: a change under
/// way at t = 0 that completes in the future is a lane change (its shift then counted from where
/// it began, [`lateral_reference`]); one completed before t = 0, the agent settled in its new
/// lane, is not (gold: 11/3, "straight in its lane after a history lane change", is F). A move
/// begun on a junction's lane is not considered (`label_agent`): it is the turn.
pub(super) fn straddles_t0(future: &SidewaysHold, entered: &SidewaysHold, driven: &LateralShift, cfg: &LabelConfig) -> bool {
    !future.holds(cfg) && entered.holds(cfg) && driven.from_t0 >= cfg.nudge_offset
}

/// A lane change whose shift the end of the observed future cuts short: the lane reached
/// sideways is held for lane_change_hold and still at the end (`hold`), the agent has moved
/// over at least nudge_offset from the lanes it drives (`driven`, [`PathOffset::DrivenSigned`])
/// and is still moving over when the window ends: its shift grows by at least
/// lateral_motion_speed over the last lane_change_hold ([`LateralShift::growth_at_end`],
/// returned). lane_change_offset guards against the nearest lane changing under an agent that
/// drives straight between lanes; one still moving sideways is not driving straight, and the
/// window's end, not the agent, stops its shift short (a slow drift across a highway lane cut
/// off at 1.4 m: gold av2 0a7f1a34 60849). The hold is not relaxed: a follower drifting onto the
/// boundary for 0.8 s is no lane change (gold fresh/val_16 055742).
pub(super) fn cut_short(hold: &SidewaysHold, driven: &LateralShift, time: &[f64], n: usize, cfg: &LabelConfig) -> (bool, f64) {
    let rate = driven.growth_at_end(time, n, cfg.lane_change_hold);
    let held = hold.longest >= cfg.lane_change_hold - 1e-9 && hold.to_the_end;
    (held && driven.largest >= cfg.nudge_offset && rate >= cfg.lateral_motion_speed, rate)
}

/// N, lane change, first half: the longest time the agent stays on a lane it moved onto
/// sideways — a move between consecutive lanes of its sequence that are not linked along the
/// lane graph, and are left / right neighbours or more than `lane_change_jump` apart. Frames
/// where it is matched to no lane do not end the stay, nor does driving on along the lane
/// reached into its successors (a change made just before the new lane ends: gold fresh/val_5
/// and val_14 were held 0.3-0.5 s and missed); a frame on another lane does (so an A → B → A
/// flip of the nearest lane counts only B's short stay).
///
/// With `before` (the lane vector the agent was on lateral_reference_lookback_seconds before
/// t = 0, `AgentMotion::lane_before_t0`), the move from it onto the t = 0 lane counts too, its
/// stay from t = 0 on: a change under way at t = 0 whose boundary was crossed before it
/// ([`straddles_t0`] says whether it is one).
pub(super) fn sideways_hold(
    me: &AgentMotion,
    seq: &[(usize, u32)],
    before: Option<u32>,
    lanes: &SceneLanes,
    n: usize,
    cfg: &LabelConfig,
) -> SidewaysHold {
    let mut out = SidewaysHold::default();
    let t0 = me.traj.t0();
    let entry = match (before, seq.first()) {
        (Some(v), Some(&(f, _))) if f == t0 => Some((t0.saturating_sub(1), v)),
        _ => None,
    };
    let moves: Vec<(usize, u32)> = entry.into_iter().chain(seq.iter().copied()).collect();
    for (k, w) in moves.windows(2).enumerate() {
        let (a, b) = (lanes.lane_of(w[0].1), lanes.lane_of(w[1].1));
        // Neighbours whose centres lie less than lane_change_jump apart where the agent moves
        // over are lanes fanning out or merging (a lane widening into two), not a lane beside.
        let gap = lanes.lateral_gap(w[1].1, a);
        if lanes.linked(a, b) || gap <= cfg.lane_change_jump {
            continue;
        }
        let start = w[1].0;
        let (mut end, mut left, mut on) = (start, false, b);
        for f in start..n {
            match me.lane[f].map(|v| lanes.lane_of(v)) {
                Some(l) if l == on => end = f,
                // Driving on along the lane reached (into its successor) is holding it.
                Some(l) if lanes.linked(on, l) && !lanes.linked(a, l) => (on, end) = (l, f),
                Some(_) => {
                    left = true;
                    break;
                }
                None => {}
            }
        }
        let held = kinematics::stretch_duration(&me.traj.time, n, start, end);
        out.longest = out.longest.max(held);
        // Cut short by the window's end, on a lane it had not been on (not the last swing of
        // a flicker between two lanes), for a quarter of lane_change_hold at least (not a
        // last-frame jump).
        out.to_the_end |= !left && held >= cfg.lane_change_hold / 4.0 - 1e-9 && !moves[..=k].iter().any(|&(_, v)| lanes.lane_of(v) == b);
    }
    out
}

/// How [`LateralShift::measure`] measures the offset from the agent's lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum PathOffset {
    DrivenSigned,
    PathUnsigned,
}

/// The agent's lateral offset from its t = 0 lane path over the future (N).
pub(super) struct LateralShift {
    /// |offset − reference| per frame, None where unmeasured (missing, no path lane near, or in
    /// a junction).
    shift: Vec<Option<f64>>,
    /// The same before the nudge's heading test clears it (what a picture shows).
    pub(super) measured: Vec<Option<f64>>,
    pub(super) largest: f64,
    /// Largest heading deviation from the path lane while moving (outside junctions), radians.
    pub(super) largest_angle: f64,
    /// The largest change of the offset over the future from its median around t = 0 (outside
    /// junctions): how far the agent moves over from now ([`straddles_t0`]).
    pub(super) from_t0: f64,
    /// Why no frame is measured (None where one is): for the pictures, not the rules.
    pub(super) unmeasured: Option<LateralUnmeasured>,
}

impl LateralShift {
    /// The agent's offset from its lanes at each frame, and the shift its change from the
    /// reference ([`lateral_reference`]), in one of two ways ([`PathOffset`]):
    /// - `DrivenSigned` (the lane change's shift): the signed distance to the nearest vector of
    ///   the lane the agent is matched to at t = 0 and the lanes it drives on from there
    ///   ([`driven_chain`]). One lane at a time, so the sign means one side: a drift from 1 m
    ///   right of the lane centre to 1.5 m left of it is a 2.5 m shift.
    /// - `PathUnsigned` (the nudge's): the distance to the nearest vector of the t = 0 lane
    ///   path — every lane with a vector within lane_match_distance aligned with the motion at
    ///   t = 0 and everything downstream — unsigned: where two parallel lanes are both on the
    ///   path (lanes fanning out after a junction) the nearest flips under a car driving
    ///   between them, and a signed offset would jump from one side to the other.
    ///
    /// Frames whose nearest vector lies in an intersection are not measured: turning at a
    /// junction, along a lane or cutting a corner, is not a sideways move. Nothing is measured
    /// without a lane at t = 0.
    pub(super) fn measure(
        me: &AgentMotion,
        lanes: &SceneLanes,
        downstream: &mut HashMap<i64, BTreeSet<i64>, IdHashing>,
        how: PathOffset,
        n: usize,
        cfg: &LabelConfig,
        time_base: &TimeBase,
    ) -> LateralShift {
        let t = &me.traj;
        let mut out = LateralShift {
            shift: vec![None; t.len()],
            measured: vec![None; t.len()],
            largest: 0.0,
            largest_angle: 0.0,
            from_t0: 0.0,
            unmeasured: None,
        };
        let path = offset_lanes(me, lanes, downstream, how, n, cfg.lateral_reference_steps(time_base), cfg);
        if path.is_empty() {
            out.unmeasured = Some(if t.valid[t.t0()] { LateralUnmeasured::NoLaneAtT0 } else { LateralUnmeasured::NoPositionAtT0 });
            return out;
        }
        let (offsets, window) = path_offsets(me, lanes, &path, how, n, cfg, time_base);
        if let Some(o_t0) = median_offset_around(&offsets, t.t0(), &window) {
            out.from_t0 = (t.history_steps..n)
                .filter_map(|f| offsets[f].filter(|o| !o.junction))
                .map(|o| (o.offset - o_t0).abs())
                .fold(0.0, f64::max);
        }
        let Some((o_ref, from)) = lateral_reference(&offsets, &t.time, &window) else {
            out.unmeasured = Some(no_reference(&offsets, &window));
            return out;
        };
        out.record_shifts(me, &offsets, o_ref, from, n, window.half, cfg);
        if out.shift.iter().all(Option::is_none) {
            out.unmeasured = Some(LateralUnmeasured::FutureInJunction);
        }
        out.measured = out.shift.clone();
        // The nudge's heading test: only a shift made at an angle counts.
        if out.largest_angle <= cfg.nudge_angle_deg.to_radians() {
            out.shift.fill(None);
        }
        out
    }

    /// The shift |offset − `o_ref`| at each observed future frame before `n` outside junctions
    /// (into `shift`, the largest into `largest`), and the largest heading deviation from the
    /// path lane while moving (`largest_angle`). Past a junction the agent drives into in the
    /// future, the shift is measured from a reference taken after it ([`after_a_junction`]):
    /// the lanes driven before and after a junction are measured each against its own.
    #[allow(clippy::too_many_arguments)]
    fn record_shifts(
        &mut self,
        me: &AgentMotion,
        offsets: &[Option<PathOffsetAt>],
        o_ref: f64,
        from: usize,
        n: usize,
        half: usize,
        cfg: &LabelConfig,
    ) {
        let t = &me.traj;
        let start = t.history_steps.max(from);
        let refs = stretch_references(offsets, o_ref, start, n, half);
        for f in (start..n).filter(|&f| t.valid[f]) {
            let (Some(PathOffsetAt { offset: o, lane_heading, .. }), Some(o_ref)) = (offsets[f], refs[f]) else { continue };
            let d = (o - o_ref).abs();
            self.shift[f] = Some(d);
            self.largest = self.largest.max(d);
            if let (Some(h), true) = (me.heading[f], me.speed(f).is_some_and(|s| s >= cfg.still_speed)) {
                self.largest_angle = self.largest_angle.max(heading_difference(h, lane_heading));
            }
        }
    }

    /// The nudge's shift counts only where the agent has also left the lanes it drives: at
    /// each frame the smaller of this shift and `driven`'s (measured as
    /// [`PathOffset::DrivenSigned`]; a frame it leaves unmeasured keeps this shift). Its t = 0
    /// lane path holds every branch and lane near the agent at t = 0; a bend of the road it
    /// follows, or a lane beside that the nearest path vector switches to, moves the offset
    /// from the path while the agent stays on its lanes — no sideways move (docs/reference.md
    /// §4.4).
    pub(super) fn off_the_driven_lanes(&mut self, driven: &LateralShift) {
        for (s, d) in self.shift.iter_mut().zip(&driven.measured) {
            if let (Some(s), Some(d)) = (s.as_mut(), d) {
                *s = s.min(*d);
            }
        }
    }

    /// How fast the shift still grows at the end of the observed future: the least-squares
    /// slope of the measured shift (before the nudge's heading test) over the measured frames
    /// within `span` seconds of the last one before `n`, m/s; 0 with fewer than three.
    pub(super) fn growth_at_end(&self, time: &[f64], n: usize, span: f64) -> f64 {
        let Some(last) = (0..n.min(self.measured.len())).rev().find(|&f| self.measured[f].is_some()) else { return 0.0 };
        let points: Vec<(f64, f64)> = (0..=last)
            .rev()
            .take_while(|&f| time[last] - time[f] <= span + 1e-9)
            .filter_map(|f| self.measured[f].map(|d| (time[f], d)))
            .collect();
        if points.len() < 3 {
            return 0.0;
        }
        let k = points.len() as f64;
        let (mt, md) = (points.iter().map(|p| p.0).sum::<f64>() / k, points.iter().map(|p| p.1).sum::<f64>() / k);
        let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(a, b), &(t, d)| (a + (t - mt) * (d - md), b + (t - mt) * (t - mt)));
        if sxx > 0.0 { sxy / sxx } else { 0.0 }
    }

    /// The largest shift held for `hold` seconds: the maximum over frames f of the smallest
    /// shift over the measured frames from f to f + hold (a missing frame does not break the
    /// hold; an unmeasured one in a junction does not either). 0 when no stretch lasts `hold`.
    /// `future_start` is the first future step.
    pub(super) fn held(&self, time: &[f64], future_start: usize, n: usize, hold: f64) -> f64 {
        let mut best: f64 = 0.0;
        for f in future_start..n {
            let Some(first) = self.shift[f] else { continue };
            let mut low = first;
            for g in f..n {
                if let Some(d) = self.shift[g] {
                    low = low.min(d);
                }
                if time[g] - time[f] >= hold - 1e-9 {
                    best = best.max(low);
                    break;
                }
            }
        }
        best
    }
}

/// The step whose lane match stands for t = 0's: t = 0, or where cleaning dropped t = 0 (a
/// tracker jump, a repeated position) or the dataset did not observe it, the first step after
/// it within the reference's `half` window that is matched to a lane. The lanes the agent is on
/// do not change because one position was bad (gold 92/32: t = 0 dropped as a jump, its 1.8 m
/// drift into the next lane was not measured). None where no step of the window has a lane.
pub(super) fn lane_frame_at_t0(me: &AgentMotion, n: usize, half: usize) -> Option<usize> {
    let t0 = me.traj.t0();
    if me.traj.valid[t0] {
        return me.lane[t0].map(|_| t0);
    }
    (t0 + 1..n.min(t0 + half + 1)).find(|&f| me.traj.valid[f] && me.lane[f].is_some())
}

/// The lanes [`LateralShift::measure`] measures the agent's offset from ([`PathOffset`]): for
/// `DrivenSigned` the lanes it drives from its t = 0 lane on ([`driven_chain`]), for
/// `PathUnsigned` its t = 0 lane path; the lane at t = 0 is [`lane_frame_at_t0`]'s. Empty
/// without one.
fn offset_lanes(
    me: &AgentMotion,
    lanes: &SceneLanes,
    downstream: &mut HashMap<i64, BTreeSet<i64>, IdHashing>,
    how: PathOffset,
    n: usize,
    half: usize,
    cfg: &LabelConfig,
) -> BTreeSet<i64> {
    let t = &me.traj;
    let (t0, hist) = (t.t0(), t.history_steps);
    let Some(f0) = lane_frame_at_t0(me, n, half) else { return BTreeSet::new() };
    match how {
        PathOffset::DrivenSigned => {
            let Some(v0) = me.lane[f0] else { return BTreeSet::new() };
            driven_chain(lanes, lanes.lane_of(v0), t, hist..n, 2.0 * cfg.lane_match_distance)
        }
        PathOffset::PathUnsigned => {
            let mut path = BTreeSet::new();
            for &(v, _) in &me.near[f0 - t0] {
                let l = lanes.lane_of(v);
                path.extend(downstream_of(downstream, lanes, l).iter().copied());
            }
            path
        }
    }
}

/// The agent's offset from the lanes `path` at each frame ([`PathOffsetAt`], unsigned for
/// `PathUnsigned`; None where unmeasured), over t = 0's reference window and the future before
/// `n`, and over the history back to the lookback where the agent moves sideways at t = 0; the
/// tracker's sideways steps removed ([`remove_sideways_steps`]). With where
/// [`lateral_reference`] looks.
fn path_offsets(
    me: &AgentMotion,
    lanes: &SceneLanes,
    path: &BTreeSet<i64>,
    how: PathOffset,
    n: usize,
    cfg: &LabelConfig,
    time_base: &TimeBase,
) -> (Vec<Option<PathOffsetAt>>, ReferenceWindow) {
    let t = &me.traj;
    let t0 = t.t0();
    let mask = lanes.lane_mask(path);
    let aligned_max = cfg.nudge_angle_deg.to_radians();
    let half = cfg.lateral_reference_steps(time_base);
    let lookback = t0.saturating_sub(time_base.steps(cfg.lateral_reference_lookback_seconds));
    let offset_at = |f: usize| {
        (f < n && t.valid[f]).then(|| lanes.offset_from_lanes(t.pos[f], &mask)).flatten().map(|(o, h, v)| {
            let aligned = me.heading[f].is_none_or(|a| heading_difference(a, h) <= aligned_max);
            let vector = &lanes.scene.vectors[v as usize];
            PathOffsetAt {
                offset: if how == PathOffset::PathUnsigned { o.abs() } else { o },
                lane_heading: h,
                junction: vector.intersection,
                turning: vector.intersection && (vector.turn != TurnDirection::None || !aligned),
                aligned,
            }
        })
    };
    // The history before t = 0's window is measured only where the agent moves sideways
    // into it (the reference may lie there): most agents never need it.
    let near_start = t0.saturating_sub(half + 1).max(lookback);
    let mut offsets: Vec<Option<PathOffsetAt>> = (0..t.len()).map(|f| if f >= near_start { offset_at(f) } else { None }).collect();
    let window = ReferenceWindow { t0, n, half, lookback, motion_speed: cfg.lateral_motion_speed };
    if near_start > lookback && sideways_at_t0(&offsets, &t.time, &window) {
        for (f, o) in offsets.iter_mut().enumerate().take(near_start).skip(lookback) {
            *o = offset_at(f);
        }
    }
    remove_sideways_steps(&mut offsets, &t.time, cfg.jump_min_offset, cfg.lateral_jump_speed);
    (offsets, window)
}

/// The lanes an agent drives from `first` on: `first`, then, while the agent's positions at
/// `frames` come within `reach` of one, the successor of the last lane nearest to them on
/// average (at a fork, or where lanes fan out, the branch it takes: both branches start where
/// it is, only the later positions tell them apart; a successor it never comes near ends the
/// chain).
fn driven_chain(lanes: &SceneLanes, first: i64, t: &Trajectory, frames: std::ops::Range<usize>, reach: f64) -> BTreeSet<i64> {
    let mut chain = vec![first];
    while chain.len() < 32 {
        let last = chain[chain.len() - 1];
        let nearest = lanes
            .successors(last)
            .filter(|l| !chain.contains(l))
            .filter_map(|l| {
                let vs: Vec<u32> = lanes.vectors_of_lane(l).collect();
                let d: Vec<f64> = frames.clone().filter(|&f| t.valid[f]).filter_map(|f| lanes.distance_to(t.pos[f], &vs)).collect();
                let closest = d.iter().copied().reduce(f64::min)?;
                Some((d.iter().sum::<f64>() / d.len() as f64, closest, l))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.2.cmp(&b.2)));
        match nearest {
            Some((_, closest, l)) if closest <= reach => chain.push(l),
            _ => break,
        }
    }
    chain.into_iter().collect()
}

/// The agent's offset from its lanes at one frame ([`LateralShift::measure`]).
#[derive(Debug, Clone, Copy)]
struct PathOffsetAt {
    offset: f64,
    /// The heading of the nearest lane vector, radians ...
    lane_heading: f64,
    /// ... which lies in an intersection: no shift is measured there.
    junction: bool,
    /// ... on a lane that turns there, or one the agent's heading leaves by more than
    /// nudge_angle_deg (it turns off it): the agent turns, and the offsets past the junction
    /// get a reference of their own. A junction's straight lane driven along is no turn: the
    /// reference taken before it holds after it, and one around t = 0 may be taken on it (gold
    /// fresh/val_16 056118, leaving a junction straight into a lane change, had its reference
    /// taken after the junction, mid-change: 1.15 m of its 1.6 m).
    turning: bool,
    /// The agent's heading is within nudge_angle_deg of that lane's.
    aligned: bool,
}

/// A sideways step of at least `min_step` m between two consecutive measured frames, faster
/// than `max_speed` m/s sideways, is a tracker artefact (a box refitted or re-associated), not
/// motion: no car moves 1.85 m sideways in 0.1 s. The offsets from that frame on are shifted
/// back by the step, so neither a one-frame spike nor a step that stays reads as a nudge.
fn remove_sideways_steps(offsets: &mut [Option<PathOffsetAt>], time: &[f64], min_step: f64, max_speed: f64) {
    let mut correction = 0.0;
    let mut prev: Option<(f64, f64)> = None; // (time, raw offset)
    for (f, o) in offsets.iter_mut().enumerate() {
        let Some(o) = o else { continue };
        let raw = o.offset;
        if let Some((tp, op)) = prev {
            let (step, dt) = (raw - op, time[f] - tp);
            if step.abs() >= min_step && dt > 0.0 && step.abs() / dt > max_speed {
                correction += step;
            }
        }
        prev = Some((time[f], raw));
        o.offset = raw - correction;
    }
}

/// Where [`lateral_reference`] looks: t = 0, the frames that exist (`n`), the half window,
/// the earliest frame it may go back to and the sideways speed that counts as moving.
struct ReferenceWindow {
    t0: usize,
    n: usize,
    half: usize,
    lookback: usize,
    motion_speed: f64,
}

/// The lateral reference (docs/reference.md §4.4): the median offset over the frames within
/// `half` steps of t = 0, with two exceptions that keep it from being taken mid-manoeuvre:
/// - where one of those frames lies in an intersection (t = 0 mid-turn): over the first
///   `2·half + 1` frames after the junction once the agent drives along its lane again
///   (heading within nudge_angle_deg) — an offset taken mid-turn would make the turn's end a
///   "shift", and the first frames after a junction may still be the turn; the frames before
///   that window are the turn and are not measured ([`after_the_turn`]); None where the agent
///   never drives along a lane after it;
/// - where the agent is already moving sideways at t = 0 (the median offset changing by at
///   least `motion_speed`): where that motion began, going back frame by frame while the
///   median keeps moving the same way, at most to `lookback` ([`sideways_motion_start`]).
///
/// With the first frame the shift is measured at (0: every frame).
fn lateral_reference(offsets: &[Option<PathOffsetAt>], time: &[f64], w: &ReferenceWindow) -> Option<(f64, usize)> {
    let (t0, n, half) = (w.t0, w.n, w.half);
    if offsets_around(offsets, t0, w).any(|o| o.turning) {
        let from = after_the_turn(offsets, t0, n)?;
        let mut after: Vec<f64> =
            (from..n).filter_map(|f| offsets[f]).take(2 * half + 1).filter(|o| !o.junction).map(|o| o.offset).collect();
        return median(&mut after).map(|r| (r, from));
    }
    sideways_motion_start(offsets, time, w).map(|r| (r, 0))
}

/// Why [`lateral_reference`] found none (for the pictures): a frame around t = 0 in a
/// junction (and no lane driven along after it), else no offset measured there.
fn no_reference(offsets: &[Option<PathOffsetAt>], w: &ReferenceWindow) -> LateralUnmeasured {
    if offsets_around(offsets, w.t0, w).any(|o| o.turning) {
        LateralUnmeasured::ReferenceInJunction
    } else {
        LateralUnmeasured::NoReference
    }
}

/// Where t = 0 lies in a junction, the first frame from `t0` on where the agent drives along
/// its lane again outside the junction (heading within nudge_angle_deg): the reference window
/// starts there, and the frames before it are not measured — after the junction's last vector
/// the agent may still be turning into its exit lane, heading across it, and the offset it
/// closes then is the turn's, not a sideways move (turning at a junction is not N). None where
/// it never does.
fn after_the_turn(offsets: &[Option<PathOffsetAt>], t0: usize, n: usize) -> Option<usize> {
    (t0..n).find(|&f| offsets[f].is_some_and(|o| !o.junction && o.aligned))
}

/// The reference each frame from `start` to `n` is measured against (None: not measured): `o_ref`
/// up to the first junction frame, then, past each junction the agent drives through, the
/// reference taken after it ([`after_a_junction`]); junction frames and the turn's frames after
/// one are not measured.
fn stretch_references(offsets: &[Option<PathOffsetAt>], o_ref: f64, start: usize, n: usize, half: usize) -> Vec<Option<f64>> {
    let mut refs = vec![None; offsets.len()];
    let (mut current, mut passed) = (o_ref, false);
    for f in start..n.min(offsets.len()) {
        let Some(o) = offsets[f] else { continue };
        if o.turning {
            passed = true;
            continue;
        }
        if o.junction {
            continue;
        }
        if passed {
            let Some(r) = after_a_junction(offsets, f, n, half) else { continue };
            (current, passed) = (r, false);
        }
        refs[f] = Some(current);
    }
    refs
}

/// The reference past a junction the agent has driven through, at frame `f` after it: None
/// while it is still turning into its lane there (heading off the lane by more than
/// nudge_angle_deg: not measured, as [`after_the_turn`]), else the median offset of the first
/// `2·half + 1` frames from `f` outside junctions.
fn after_a_junction(offsets: &[Option<PathOffsetAt>], f: usize, n: usize, half: usize) -> Option<f64> {
    offsets[f].filter(|o| o.aligned)?;
    let mut after: Vec<f64> = (f..n).filter_map(|g| offsets[g]).filter(|o| !o.junction).take(2 * half + 1).map(|o| o.offset).collect();
    median(&mut after)
}

fn median(x: &mut [f64]) -> Option<f64> {
    x.sort_by(f64::total_cmp);
    x.get(x.len() / 2).copied()
}

/// The median offset over the measured frames within ±`half` of `f`, outside junctions.
fn median_offset_around(offsets: &[Option<PathOffsetAt>], f: usize, w: &ReferenceWindow) -> Option<f64> {
    let mut x: Vec<f64> = offsets_around(offsets, f, w).filter(|o| !o.turning).map(|o| o.offset).collect();
    median(&mut x)
}

/// The measured offsets within ±`half` frames of `f` (before `n`).
fn offsets_around<'a>(offsets: &'a [Option<PathOffsetAt>], f: usize, w: &ReferenceWindow) -> impl Iterator<Item = PathOffsetAt> + 'a {
    let n = w.n;
    (f.saturating_sub(w.half)..=f + w.half).filter(move |&g| g < n).filter_map(|g| offsets[g])
}

/// The agent moves sideways at t = 0: the median offset changes by at least `motion_speed`
/// from the frame before (the first step of [`sideways_motion_start`]'s walk).
fn sideways_at_t0(offsets: &[Option<PathOffsetAt>], time: &[f64], w: &ReferenceWindow) -> bool {
    if w.t0 == 0 {
        return false;
    }
    let (Some(r), Some(rp)) = (median_offset_around(offsets, w.t0, w), median_offset_around(offsets, w.t0 - 1, w)) else { return false };
    moves_sideways(r - rp, time[w.t0] - time[w.t0 - 1], w.motion_speed)
}

/// A change `step` of the median offset over `dt` seconds is sideways motion: at least `speed`.
fn moves_sideways(step: f64, dt: f64, speed: f64) -> bool {
    dt > 0.0 && step.abs() >= speed * dt
}

/// The median offset around t = 0, or, where the agent is moving sideways there, around the
/// frame where that motion began (see [`lateral_reference`]).
fn sideways_motion_start(offsets: &[Option<PathOffsetAt>], time: &[f64], w: &ReferenceWindow) -> Option<f64> {
    let around = |f: usize| median_offset_around(offsets, f, w);
    let (mut f, mut r) = (w.t0, around(w.t0)?);
    let mut direction = 0.0;
    while f > w.lookback {
        let g = f - 1;
        let Some(rg) = around(g) else { break };
        let dt = time[f] - time[g];
        let step = r - rg;
        if !moves_sideways(step, dt, w.motion_speed) || (direction != 0.0 && step.signum() != direction) {
            break;
        }
        direction = step.signum();
        (f, r) = (g, rg);
    }
    Some(if f < w.t0 && turning_into_the_lane(offsets, f) { around(w.t0)? } else { r })
}

/// Where the walk of [`sideways_motion_start`] ended (frame `f`), the agent's heading leaves
/// its lane by more than nudge_angle_deg: the sideways motion it walked back through did not
/// begin along the road (a lane change starts by driving along the lane, its heading leaving
/// the lane only as it moves over) but in a turn — the end of a turn settling into the lane,
/// whose start lies in a junction or across lanes at another angle. Turning is not N
/// (docs/reference.md §4.4): the reference stays t = 0's.
fn turning_into_the_lane(offsets: &[Option<PathOffsetAt>], f: usize) -> bool {
    offsets[f].is_some_and(|o| !o.aligned)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(offset: f64) -> Option<PathOffsetAt> {
        Some(PathOffsetAt { offset, lane_heading: 0.0, junction: false, turning: false, aligned: true })
    }

    #[test]
    fn past_a_junction_the_shift_is_measured_from_a_reference_taken_after_it() {
        // Frames 0..2 on the approach at 0.3 m from the path (the reference), 3..4 in the
        // junction, 5 still turning (heading off the lane), 6..9 along the exit lane 2.0 m from
        // the t = 0 path's continuation: that 1.7 m is the exit lane's place, not a sideways
        // move. The reference after the junction is the median of frames 6, 7, 8 (half = 1).
        let junction = Some(PathOffsetAt { offset: 5.0, lane_heading: 0.0, junction: true, turning: true, aligned: false });
        let turning = Some(PathOffsetAt { offset: 3.0, lane_heading: 0.0, junction: false, turning: false, aligned: false });
        let offsets = [at(0.3), at(0.3), at(0.5), junction, junction, turning, at(2.0), at(2.1), at(1.9), at(2.4)];
        let refs = stretch_references(&offsets, 0.3, 0, 10, 1);
        assert_eq!(refs, [Some(0.3), Some(0.3), Some(0.3), None, None, None, Some(2.0), Some(2.0), Some(2.0), Some(2.0)]);
        // A second junction: a second reference.
        let offsets = [at(0.0), junction, at(1.0), at(1.0), at(1.0), junction, at(-2.0), at(-2.0), at(-2.0)];
        let refs = stretch_references(&offsets, 0.0, 0, 9, 1);
        assert_eq!(refs[2..5], [Some(1.0); 3]);
        assert_eq!(refs[6..], [Some(-2.0); 3]);
    }

    #[test]
    fn a_tracker_step_is_removed_and_motion_is_kept() {
        // 0.1 s frames: a 2 m step in one frame (20 m/s sideways) is the tracker's, and the
        // offsets from it on are shifted back by it; 0.1 m a frame is motion. A missing frame
        // does not end the correction.
        let time: Vec<f64> = (0..6).map(|f| f as f64 * 0.1).collect();
        let mut offsets = vec![at(0.0), at(0.1), at(2.1), None, at(2.3), at(2.4)];
        remove_sideways_steps(&mut offsets, &time, 1.0, 5.0);
        let want = [Some(0.0), Some(0.1), Some(0.1), None, Some(0.3), Some(0.4)];
        for (o, w) in offsets.iter().zip(want) {
            assert_eq!(o.is_some(), w.is_some());
            if let (Some(o), Some(w)) = (o, w) {
                assert!((o.offset - w).abs() < 1e-9, "{} != {w}", o.offset);
            }
        }
        // The same step over 1 s (2 m/s) is a car moving: kept.
        let slow: Vec<f64> = (0..3).map(|f| f as f64).collect();
        let mut offsets = vec![at(0.0), at(0.1), at(2.1)];
        remove_sideways_steps(&mut offsets, &slow, 1.0, 5.0);
        assert_eq!(offsets[2].map(|o| o.offset), Some(2.1));
    }

    #[test]
    fn a_shift_from_the_t0_path_that_the_driven_lanes_do_not_see_is_not_a_nudge() {
        // 0.1 s frames, 0 .. 2 history, 3 .. 9 future. From the t = 0 lane path the agent
        // seems 1.2 m over from frame 5 on (the nearest path vector switched to a lane beside,
        // or the path runs straight where the road bends); from the lanes it drives it stays
        // within 0.2 m: no sideways move. A frame the driven lanes leave unmeasured (8) keeps
        // the path's shift.
        let time: Vec<f64> = (0..10).map(|f| f as f64 * 0.1 - 0.2).collect();
        let of = |v: &[Option<f64>]| LateralShift {
            shift: v.to_vec(),
            measured: v.to_vec(),
            largest: 0.0,
            largest_angle: 0.0,
            from_t0: 0.0,
            unmeasured: None,
        };
        let path = [None, None, None, Some(0.1), Some(0.2), Some(1.2), Some(1.2), Some(1.3), Some(1.2), Some(1.2)];
        let driven = [None, None, None, Some(0.1), Some(0.1), Some(0.2), Some(0.1), Some(0.2), None, Some(0.2)];
        let mut shift = of(&path);
        assert!(shift.held(&time, 3, 10, 0.3) > 1.1);
        shift.off_the_driven_lanes(&of(&driven));
        assert!(shift.held(&time, 3, 10, 0.3) <= 0.2 + 1e-9);
        assert_eq!(shift.shift[8], Some(1.2));
        // A real nudge is off both: kept.
        let mut shift = of(&path);
        shift.off_the_driven_lanes(&of(&path.map(|d| d.map(|d| d - 0.05))));
        assert!(shift.held(&time, 3, 10, 0.3) > 1.1);
    }

    #[test]
    fn sideways_motion_that_began_in_a_turn_is_not_the_reference() {
        // 0.1 s frames, t = 0 at frame 20. The offset falls 0.2 m a frame up to t = 0, from
        // 5 m to 1 m, then stays: walking back finds where that motion began, 5 m over.
        let time: Vec<f64> = (0..30).map(|f| f as f64 * 0.1 - 2.0).collect();
        let w = ReferenceWindow { t0: 20, n: 30, half: 2, lookback: 0, motion_speed: 0.2 };
        let settling = |aligned_before: bool| -> Vec<Option<PathOffsetAt>> {
            (0..30)
                .map(|f| {
                    let offset = if f < 20 { 5.0 - 0.2 * f as f64 } else { 1.0 };
                    Some(PathOffsetAt { offset, lane_heading: 0.0, junction: false, turning: false, aligned: f >= 20 || aligned_before })
                })
                .collect()
        };
        // Driving along its lane where the motion began (a lane change crossing at t = 0): the
        // whole move is the shift.
        let (r, _) = lateral_reference(&settling(true), &time, &w).unwrap();
        assert!(r > 4.0, "{r}");
        // Heading off the lane all the way back (a turn settling into the lane): the reference
        // stays t = 0's.
        let (r, _) = lateral_reference(&settling(false), &time, &w).unwrap();
        assert!((r - 1.0).abs() < 1e-9, "{r}");
    }

    #[test]
    fn the_end_of_a_turn_out_of_a_junction_is_not_measured() {
        // 0.1 s frames, t = 0 at frame 20 inside a junction (frames 15-22); out of it the agent
        // still turns into its exit lane for 0.5 s (heading across the lane, the offset closing
        // 4 m → 0.5 m), then drives along it 0.3 m off its centre. The reference is taken there
        // (frame 28 on), and the turn's frames before it are not measured.
        let time: Vec<f64> = (0..40).map(|f| f as f64 * 0.1 - 2.0).collect();
        let w = ReferenceWindow { t0: 20, n: 40, half: 2, lookback: 0, motion_speed: 0.2 };
        let offsets: Vec<Option<PathOffsetAt>> = (0..40)
            .map(|f| {
                let (offset, junction, aligned) = match f {
                    15..=22 => (6.0, true, false),
                    23..=27 => (4.0 - 0.75 * (f - 23) as f64, false, false),
                    _ => (0.3, false, true),
                };
                Some(PathOffsetAt { offset, lane_heading: 0.0, junction, turning: junction, aligned })
            })
            .collect();
        assert_eq!(after_the_turn(&offsets, 20, 40), Some(28));
        let (r, from) = lateral_reference(&offsets, &time, &w).unwrap();
        assert!((r - 0.3).abs() < 1e-9 && from == 28, "{r} {from}");
        // Never along a lane after the junction: nothing measured.
        let turning: Vec<Option<PathOffsetAt>> = offsets.iter().map(|o| o.map(|o| PathOffsetAt { aligned: false, ..o })).collect();
        assert_eq!(after_the_turn(&turning, 20, 40), None);
        assert_eq!(lateral_reference(&turning, &time, &w), None);
    }

    #[test]
    fn median_and_sideways_motion() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some(2.0));
        // An even count takes the upper of the two middle values.
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), Some(3.0));
        assert_eq!(median(&mut []), None);
        // 0.5 m in 0.1 s is 5 m/s sideways: at least 2 m/s, either way.
        assert!(moves_sideways(0.5, 0.1, 2.0));
        assert!(moves_sideways(-0.5, 0.1, 2.0));
        assert!(!moves_sideways(0.1, 0.1, 2.0));
        assert!(!moves_sideways(0.5, 0.0, 2.0));
    }
}
