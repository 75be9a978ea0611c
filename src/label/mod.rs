//! Maneuver decisions (S N D F I U) and lane-decision ground truth (docs/reference.md §4, paper
//! Table 2). [`label_scene`] is a pure function of a scene and the label thresholds; thresholds
//! stated in seconds become steps through the scene's time base.

pub mod kinematics;
pub mod lanes;

use std::borrow::Cow;
use std::collections::{BTreeSet, HashMap};

use crate::config::LabelConfig;
use crate::scene::Scene;
use crate::timebase::TimeBase;
use crate::util::geometry::heading_difference;
use crate::util::hash::IdHashing;
use kinematics::{Trajectory, headings, max_step_speed, speed};
use lanes::{LaneTypes, SceneLanes};

pub use crate::maneuver::Maneuver;

/// The quantities behind a label (what `--explain` prints and the label shard stores). All of
/// them are measured on the cleaned track (docs/reference.md §4).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Measurements {
    /// Steps the dataset observed, history (t_hst steps, t = 0 the last) and future, before
    /// cleaning (which decides what the fits use, not whether the agent is judged) and without
    /// the steps after an identity switch (they are another object's).
    pub valid_history: usize,
    pub valid_future: usize,
    /// The track switched onto another, standing object in the future
    /// ([`kinematics::identity_switch`]); the steps from the switch on are dropped. Not stored
    /// in label shards (the rule says it).
    pub identity_switch: bool,
    /// Frames cleaned away: repeated positions of a moving object, physically impossible jumps.
    pub cleaned_repeated: usize,
    pub cleaned_jumps: usize,
    /// The largest speed between consecutive cleaned frames, m/s (a track above
    /// `broken_speed` is U).
    pub max_step_speed: f64,
    /// Robust speed (1 s local fit) at t = 0, m/s (NaN when undefined).
    pub speed_t0: f64,
    /// Minimum robust speed over the future, m/s.
    pub min_future_speed: f64,
    /// Time the robust speed stays at least D's drop below v0, s (D needs
    /// decel_min_hold_seconds: a one-frame dip of a noisy fit is no slow-down). Not stored in
    /// label shards.
    pub decel_hold: f64,
    /// Robust speed at each step, m/s (NaN where the frame is missing). Not stored
    /// in label shards (50 floats an agent would make them ten times larger; read back, it is
    /// empty): `label_scene` recomputes it.
    pub speeds: Vec<f32>,
    /// |lateral offset − reference| from the t = 0 lane path at each step, m (NaN
    /// where unmeasured: history, missing, no path lane near, in a junction). Not stored in
    /// label shards, as `speeds`; `htkit show --labels` draws it.
    pub lateral_shifts: Vec<f32>,
    /// Longest stop in the future: the longest stretch whose fitted speed is below stop_speed
    /// ([`kinematics::longest_stop`]), s; 0 without a frame slower than 4 × stop_speed.
    pub stop_duration: f64,
    /// Still (robust speed below still_speed) over every observed frame of the 5 s.
    pub parked: bool,
    /// Lane ids the agent is matched to, t = 0 then the future, repeats collapsed.
    pub lane_sequence: Vec<i64>,
    /// Longest time a sideways lane (neighbour, or not linked and more than lane_change_jump
    /// away) is held after the agent moves onto it, s.
    pub lane_change_hold: f64,
    /// The lane change's lateral shift: the largest |signed offset − reference| from the lanes
    /// the agent drives over the future, outside junctions, m (docs/reference.md §4.4);
    /// measured only where a sideways lane is reached and held (lane_change_hold, or to the end
    /// of the window), else 0.
    pub lateral_shift: f64,
    /// A lane change: a sideways lane held for lane_change_hold and a lateral shift of at
    /// least lane_change_offset.
    pub lane_change: bool,
    /// The largest lateral shift held for nudge_hold (outside junctions), m.
    pub nudge_offset: f64,
    /// Largest heading deviation from the path lane while moving, outside junctions, degrees.
    pub nudge_angle: f64,
    /// A static object type (static, background, construction, riderless_bicycle): S when
    /// parked, else U (docs/reference.md §6.2). Not stored in label shards.
    pub static_type: bool,
    /// What cleaning found on the track beyond repeats and jumps (reported in the label
    /// summary; not stored in label shards).
    pub track: TrackFindings,
    /// Share of the observed future time with a leader (each frame standing for its span).
    pub follow_share: f64,
    /// Share of it with a leader found only along the lane path (round a bend, through a
    /// junction), not ahead on the straight heading line. Not stored in label shards.
    pub follow_along_path_share: f64,
    /// Most frequent leader (track id) and its mean gap, m.
    pub leader: Option<(String, f64)>,
}

/// What the labeller found on one track besides repeats and jumps (docs/reference.md §6.2): the
/// frames discounted at its ends, and, where the dataset gives its own velocity, where that
/// column disagrees with the robust speed. Counts of steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TrackFindings {
    /// Observed steps within track_end_seconds of the track's first or last observation: they
    /// do not measure speed (their robust velocity is the one fitted just inside).
    pub end_frames: usize,
    /// The dataset's velocity differs from the robust speed by more than velocity_fault_speed
    /// at the track's first observed step ...
    pub velocity_first_row: usize,
    /// ... at its last ...
    pub velocity_last_row: usize,
    /// ... elsewhere, below the robust speed (a lag, e.g. when pulling away) ...
    pub velocity_low: usize,
    /// ... elsewhere, above it (a spike).
    pub velocity_high: usize,
    /// Steps still by the velocity column (below still_speed over the whole robust window
    /// around them) while the positions move: a standing object whose position jumps.
    pub standing_jumps: usize,
    /// The track carries the dataset's velocity (the counts above are measured).
    pub has_velocity: bool,
}

/// The rule that decided a label, in priority order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// U: too few observed frames.
    TooShort,
    /// U: too few observed frames before the track switches onto another object.
    IdentitySwitch,
    /// U: a cleaned track still faster than physically possible between two frames.
    Broken,
    /// U: a static object type whose track is not still over the whole scenario.
    StaticMoving,
    /// S: still over the whole 5 s.
    Parked,
    /// S: still for stop_duration of the future.
    Stop,
    /// N: a lane change.
    LaneChange,
    /// N: a lane change still under way when the window ends (the new lane held to the end,
    /// less than lane_change_hold).
    LaneChangeAtWindowEnd,
    /// N: a nudge.
    Nudge,
    /// D: a sustained slow-down.
    Decelerate,
    /// F: a leader ahead on the lane path for follow_min_share of the future.
    Follow,
    /// F: the same, reached only by counting the leaders found along the lane path (round a
    /// bend, through a junction).
    FollowAlongPath,
    /// I: moving and none of the above.
    Ignore,
}

impl Rule {
    pub const ALL: [Rule; 13] = [
        Rule::TooShort,
        Rule::IdentitySwitch,
        Rule::Broken,
        Rule::StaticMoving,
        Rule::Parked,
        Rule::Stop,
        Rule::LaneChange,
        Rule::LaneChangeAtWindowEnd,
        Rule::Nudge,
        Rule::Decelerate,
        Rule::Follow,
        Rule::FollowAlongPath,
        Rule::Ignore,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Rule::TooShort => "too_short",
            Rule::IdentitySwitch => "identity_switch",
            Rule::Broken => "broken",
            Rule::StaticMoving => "static_moving",
            Rule::Parked => "parked",
            Rule::Stop => "stop",
            Rule::LaneChange => "lane_change",
            Rule::LaneChangeAtWindowEnd => "lane_change_at_window_end",
            Rule::Nudge => "nudge",
            Rule::Decelerate => "decelerate",
            Rule::Follow => "follow",
            Rule::FollowAlongPath => "follow_along_path",
            Rule::Ignore => "ignore",
        }
    }

    pub fn from_name(s: &str) -> Option<Rule> {
        Rule::ALL.iter().copied().find(|r| r.name() == s)
    }

    pub fn maneuver(self) -> Maneuver {
        match self {
            Rule::TooShort | Rule::IdentitySwitch | Rule::Broken | Rule::StaticMoving => Maneuver::Unknown,
            Rule::Parked | Rule::Stop => Maneuver::Stop,
            Rule::LaneChange | Rule::LaneChangeAtWindowEnd | Rule::Nudge => Maneuver::Nudge,
            Rule::Decelerate => Maneuver::Decelerate,
            Rule::Follow | Rule::FollowAlongPath => Maneuver::Follow,
            Rule::Ignore => Maneuver::Ignore,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct AgentLabel {
    pub agent_index: usize,
    pub track_id: String,
    pub maneuver: Maneuver,
    /// The rule that decided it.
    pub rule: Rule,
    pub measured: Measurements,
    /// Lane-decision ground truth: positive vector indices, ascending.
    pub lane_positive: Vec<u32>,
}

impl AgentLabel {
    /// Parked agents are S, flagged: the paper's S is a stop forced by others.
    pub fn parked(&self) -> bool {
        self.rule == Rule::Parked
    }
}

struct AgentMotion {
    /// The cleaned track.
    traj: Trajectory,
    /// Steps the dataset observed in the history and the future (before cleaning, without the
    /// steps after an identity switch).
    observed: (usize, usize),
    /// The track switched onto another object (the steps from then on are dropped).
    switched: bool,
    /// The observed steps that measure speed (not at the track's ends where the dataset's
    /// tracks shrink their steps there).
    trusted: Vec<bool>,
    findings: TrackFindings,
    cleaning: kinematics::Cleaning,
    /// Robust velocity of each observed frame.
    vel: Vec<Option<[f64; 2]>>,
    /// The same with full-length windows at the track's ends (the parked test).
    steady: Vec<Option<[f64; 2]>>,
    /// Robust velocity at t = 0, also where that frame was cleaned away.
    vel_t0: Option<[f64; 2]>,
    heading: Vec<Option<f64>>,
    /// The matched lane vector at t = 0 and in the future (history frames are not matched).
    lane: Vec<Option<u32>>,
    /// Vectors within lane_match_distance aligned with the motion, steps t0.. (with distances),
    /// indexed by step − t0.
    near: Vec<Vec<(u32, f64)>>,
}

impl AgentMotion {
    fn speed(&self, f: usize) -> Option<f64> {
        speed(self.vel[f])
    }
}

/// Labels every agent of a scene.
pub fn label_scene(scene: &Scene, cfg: &LabelConfig) -> Vec<AgentLabel> {
    let lanes = SceneLanes::new(scene);
    let match_angle = cfg.lane_match_angle_deg.to_radians();
    let rule = kinematics::CleanRule::of(cfg, &scene.time_base);
    let motions: Vec<AgentMotion> = scene
        .agents
        .iter()
        .map(|a| {
            let mut traj = Trajectory::of(a, scene);
            let switch = kinematics::identity_switch(
                &traj,
                rule.half_window,
                cfg.repeat_moving_speed,
                cfg.still_speed,
                cfg.jump_min_offset,
                cfg.jump_acceleration,
            );
            if let Some(s) = switch {
                traj.valid[s..].fill(false);
            }
            let observed = (traj.valid_in(0..traj.history_steps), traj.valid_in(traj.future()));
            let cleaning = kinematics::clean_in_place(&mut traj, &rule);
            let (t0, steps) = (traj.t0(), traj.len());
            // Argoverse 2's tracks (those that carry the dataset's velocity) shrink their
            // position steps over the first and last ~0.5 s: those steps do not measure speed.
            let margin = if a.velocity.is_some() { cfg.track_end_seconds } else { 0.0 };
            let trusted = kinematics::trusted_frames(&traj, margin);
            let (mut vel, mut steady, vel_t0) = if trusted == traj.valid {
                kinematics::fits(&traj, rule.half_window, t0)
            } else {
                let inside = Trajectory { valid: trusted.clone(), ..traj.clone() };
                kinematics::fits(&inside, rule.half_window, t0)
            };
            kinematics::hold_at_ends(&mut vel, &traj.valid, &trusted);
            kinematics::hold_at_ends(&mut steady, &traj.valid, &trusted);
            let findings = track_findings(a, &traj, &trusted, &vel, rule.half_window, cfg);
            let heading = headings(&vel, &traj.valid, cfg.still_speed);
            let types = LaneTypes::for_object(a.object_type);
            let mut lane = vec![None; steps];
            let mut near = vec![Vec::new(); steps - t0];
            for f in t0..steps {
                if traj.valid[f] {
                    near[f - t0] = lanes.near(traj.pos[f], heading[f], cfg.lane_match_distance, match_angle, types);
                    lane[f] = lanes::nearest(&near[f - t0]);
                }
            }
            AgentMotion {
                traj,
                observed,
                switched: switch.is_some(),
                trusted,
                findings,
                cleaning,
                vel,
                steady,
                vel_t0,
                heading,
                lane,
                near,
            }
        })
        .collect();
    let mut downstream: HashMap<i64, BTreeSet<i64>, IdHashing> = HashMap::default();
    (0..scene.agents.len()).map(|i| label_agent(i, scene, &lanes, &motions, &mut downstream, cfg)).collect()
}

fn label_agent(
    i: usize,
    scene: &Scene,
    lanes: &SceneLanes,
    motions: &[AgentMotion],
    downstream: &mut HashMap<i64, BTreeSet<i64>, IdHashing>,
    cfg: &LabelConfig,
) -> AgentLabel {
    let me = &motions[i];
    let t = &me.traj;
    let (t0, hist) = (t.t0(), t.history_steps);
    let n = scene.timestamps.len().min(t.len());
    let mut m = Measurements {
        valid_history: me.observed.0,
        valid_future: me.observed.1,
        identity_switch: me.switched,
        cleaned_repeated: me.cleaning.repeated,
        cleaned_jumps: me.cleaning.jumps,
        max_step_speed: max_step_speed(t),
        speeds: (0..t.len()).map(|f| me.speed(f).map_or(f32::NAN, |s| s as f32)).collect(),
        static_type: is_static_type(scene.agents[i].object_type),
        track: me.findings,
        ..Measurements::default()
    };
    // Where the decision rule equals the matching rule, the per-frame candidates are reused.
    let same_rule = cfg.lane_decision_distance == cfg.lane_match_distance && cfg.lane_decision_angle_deg == cfg.lane_match_angle_deg;
    let angle = cfg.lane_decision_angle_deg.to_radians();
    let types = LaneTypes::for_object(scene.agents[i].object_type);
    let lane_positive = lane_decision(t, &me.vel, cfg, lanes, |f| {
        if same_rule {
            Cow::Borrowed(me.near[f - t0].as_slice())
        } else {
            Cow::Owned(lanes.near(t.pos[f], me.heading[f], cfg.lane_decision_distance, angle, types))
        }
    });

    // At t = 0 even where that frame was cleaned away (a jump at t = 0): the fit over the
    // frames around it.
    m.speed_t0 = speed(me.vel_t0).unwrap_or(f64::NAN);
    m.min_future_speed = (hist..n).filter_map(|f| me.speed(f)).fold(f64::NAN, f64::min);
    m.decel_hold = decel_hold(&m, me, t, hist..n, cfg);
    // A slow stretch is sought only where the robust speed comes near stopping somewhere.
    m.stop_duration = if m.min_future_speed < 4.0 * cfg.stop_speed {
        kinematics::longest_still_stop(t, &me.trusted, &me.vel, cfg.stop_speed, cfg.stop_edge_speed)
    } else {
        0.0
    };
    // Still at every observed step of the scenario: by the positions' fit, or, where the
    // dataset gives a velocity, by that column over the whole fit window around the step (a
    // standing object whose detected position wanders or jumps metres).
    let column_still = column_still_steps(&scene.agents[i], t, rule_half_window(cfg, &scene.time_base), cfg.still_speed);
    m.parked = (0..n)
        .filter(|&f| t.valid[f])
        .all(|f| speed(me.steady[f]).is_some_and(|s| s < cfg.still_speed) || column_still.as_ref().is_some_and(|c| c[f]));
    // A static object type stands by definition unless its track moves as a whole: the box
    // centre of a long or half-hidden object wanders metres while the object stands.
    if m.static_type && !m.parked {
        m.parked = kinematics::whole_track_speed(t, &me.trusted).is_some_and(|s| s < cfg.still_speed);
    }
    let sequence = lane_sequence(me, lanes, n);
    m.lane_sequence = sequence.iter().map(|&(_, v)| lanes.lane_of(v)).collect();
    // Too short to judge (U), or stopped (S, which outranks N, D and F): the costlier
    // measurements below are skipped and stay 0 / none.
    let unknown = too_short(&m, cfg, &scene.time_base) || m.static_type;
    let stopped = m.parked || is_stop(m.stop_duration, cfg);
    if !unknown && !stopped {
        let hold = sideways_hold(me, &sequence, lanes, n, cfg);
        m.lane_change_hold = hold.longest;
        // The lane change's shift: signed, from the lanes the agent drives; the nudge's:
        // unsigned, from the whole t = 0 lane path (see LateralShift::measure).
        // Measured only where the lane change can fire: a sideways lane reached and held (the
        // costlier lane chain is built for few agents).
        m.lateral_shift = if hold.longest >= cfg.lane_change_hold || hold.to_the_end {
            LateralShift::measure(me, lanes, downstream, PathOffset::DrivenSigned, n, cfg, &scene.time_base).largest
        } else {
            0.0
        };
        let shift = LateralShift::measure(me, lanes, downstream, PathOffset::PathUnsigned, n, cfg, &scene.time_base);
        m.lateral_shifts = shift.measured.iter().map(|d| d.map_or(f32::NAN, |d| d as f32)).collect();
        m.nudge_offset = shift.held(&t.time, hist, n, cfg.nudge_hold);
        m.nudge_angle = shift.largest_angle.to_degrees();
        // A stay on the new lane that the end of the window cuts short is held: the agent has
        // not gone back (a flicker between two lanes goes back).
        m.lane_change = (m.lane_change_hold >= cfg.lane_change_hold || hold.to_the_end) && m.lateral_shift >= cfg.lane_change_offset;
        let driven = driven_lanes(lanes, downstream, &lane_positive, &sequence);
        let following = follow(i, motions, lanes, downstream, &driven, n, cfg);
        m.follow_share = following.share;
        m.follow_along_path_share = following.along_path_share;
        m.leader = following.leader.map(|(j, gap)| (scene.agents[j].track_id.clone(), gap));
    }

    let rule = classify(&m, cfg, &scene.time_base);
    AgentLabel { agent_index: i, track_id: scene.agents[i].track_id.clone(), maneuver: rule.maneuver(), rule, measured: m, lane_positive }
}

/// The lane and everything downstream of it, computed once per scene (`cache`).
fn downstream_of<'c>(cache: &'c mut HashMap<i64, BTreeSet<i64>, IdHashing>, lanes: &SceneLanes, lane: i64) -> &'c BTreeSet<i64> {
    cache.entry(lane).or_insert_with(|| lanes.downstream(lane))
}

/// The agent's matched lane vector at each change of lane: t = 0, then the future, a frame
/// kept where the matched lane differs from the previous one.
fn lane_sequence(me: &AgentMotion, lanes: &SceneLanes, n: usize) -> Vec<(usize, u32)> {
    let mut seq: Vec<(usize, u32)> = Vec::new();
    let t = &me.traj;
    for f in std::iter::once(t.t0()).chain(t.history_steps..n) {
        if let Some(v) = me.lane[f]
            && seq.last().is_none_or(|&(_, w)| lanes.lane_of(w) != lanes.lane_of(v))
        {
            seq.push((f, v));
        }
    }
    seq
}

/// What [`sideways_hold`] measured.
#[derive(Debug, Clone, Copy, Default)]
struct SidewaysHold {
    /// The longest stay on a lane reached sideways, s.
    longest: f64,
    /// The agent is still on such a lane at the end of its observed future (the window cuts
    /// the stay short).
    to_the_end: bool,
}

/// N, lane change, first half: the longest time the agent stays on a lane it moved onto
/// sideways — a move between consecutive lanes of its sequence that are not linked along the
/// lane graph, and are left / right neighbours or more than `lane_change_jump` apart. Frames
/// where it is matched to no lane do not end the stay; a frame on another lane does (so an
/// A → B → A flip of the nearest lane counts only B's short stay).
fn sideways_hold(me: &AgentMotion, seq: &[(usize, u32)], lanes: &SceneLanes, n: usize, cfg: &LabelConfig) -> SidewaysHold {
    let mut out = SidewaysHold::default();
    for (k, w) in seq.windows(2).enumerate() {
        let (a, b) = (lanes.lane_of(w[0].1), lanes.lane_of(w[1].1));
        // Neighbours whose centres lie less than lane_change_jump apart where the agent moves
        // over are lanes fanning out or merging (a lane widening into two), not a lane beside.
        let gap = lanes.lateral_gap(w[1].1, a);
        if lanes.linked(a, b) || gap <= cfg.lane_change_jump {
            continue;
        }
        let start = w[1].0;
        let (mut end, mut left) = (start, false);
        for f in start..n {
            match me.lane[f] {
                Some(v) if lanes.lane_of(v) == b => end = f,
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
        out.to_the_end |= !left && held >= cfg.lane_change_hold / 4.0 - 1e-9 && !seq[..=k].iter().any(|&(_, v)| lanes.lane_of(v) == b);
    }
    out
}

/// How [`LateralShift::measure`] measures the offset from the agent's lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PathOffset {
    DrivenSigned,
    PathUnsigned,
}

/// The agent's lateral offset from its t = 0 lane path over the future (N).
struct LateralShift {
    /// |offset − reference| per frame, None where unmeasured (missing, no path lane near, or in
    /// a junction).
    shift: Vec<Option<f64>>,
    /// The same before the nudge's heading test clears it (what a picture shows).
    measured: Vec<Option<f64>>,
    largest: f64,
    /// Largest heading deviation from the path lane while moving (outside junctions), radians.
    largest_angle: f64,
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
    fn measure(
        me: &AgentMotion,
        lanes: &SceneLanes,
        downstream: &mut HashMap<i64, BTreeSet<i64>, IdHashing>,
        how: PathOffset,
        n: usize,
        cfg: &LabelConfig,
        time_base: &TimeBase,
    ) -> LateralShift {
        let t = &me.traj;
        let mut out = LateralShift { shift: vec![None; t.len()], measured: vec![None; t.len()], largest: 0.0, largest_angle: 0.0 };
        let (t0, hist) = (t.t0(), t.history_steps);
        let path = match how {
            PathOffset::DrivenSigned => {
                let Some(v0) = me.lane[t0] else { return out };
                driven_chain(lanes, lanes.lane_of(v0), t, hist..n, 2.0 * cfg.lane_match_distance)
            }
            PathOffset::PathUnsigned => {
                let mut path = BTreeSet::new();
                for &(v, _) in &me.near[0] {
                    let l = lanes.lane_of(v);
                    path.extend(downstream_of(downstream, lanes, l).iter().copied());
                }
                path
            }
        };
        if path.is_empty() {
            return out;
        }
        let mask = lanes.lane_mask(&path);
        let aligned_max = cfg.nudge_angle_deg.to_radians();
        let half = cfg.lateral_reference_steps(time_base);
        let lookback = t0.saturating_sub(time_base.steps(cfg.lateral_reference_lookback_seconds));
        let offset_at = |f: usize| {
            (f < n && t.valid[f]).then(|| lanes.offset_from_lanes(t.pos[f], &mask)).flatten().map(|(o, h, v)| PathOffsetAt {
                offset: if how == PathOffset::PathUnsigned { o.abs() } else { o },
                lane_heading: h,
                junction: lanes.scene.vectors[v as usize].intersection,
                aligned: me.heading[f].is_none_or(|a| heading_difference(a, h) <= aligned_max),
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
        let Some(o_ref) = lateral_reference(&offsets, &t.time, &window) else { return out };
        for f in (hist..n).filter(|&f| t.valid[f]) {
            let Some(PathOffsetAt { offset: o, lane_heading, junction, .. }) = offsets[f] else { continue };
            if junction {
                continue;
            }
            let d = (o - o_ref).abs();
            out.shift[f] = Some(d);
            out.largest = out.largest.max(d);
            if let (Some(h), true) = (me.heading[f], me.speed(f).is_some_and(|s| s >= cfg.still_speed)) {
                out.largest_angle = out.largest_angle.max(heading_difference(h, lane_heading));
            }
        }
        out.measured = out.shift.clone();
        // The nudge's heading test: only a shift made at an angle counts.
        if out.largest_angle <= cfg.nudge_angle_deg.to_radians() {
            out.shift.fill(None);
        }
        out
    }

    /// The largest shift held for `hold` seconds: the maximum over frames f of the smallest
    /// shift over the measured frames from f to f + hold (a missing frame does not break the
    /// hold; an unmeasured one in a junction does not either). 0 when no stretch lasts `hold`.
    /// `future_start` is the first future step.
    fn held(&self, time: &[f64], future_start: usize, n: usize, hold: f64) -> f64 {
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
    /// ... which lies in an intersection.
    junction: bool,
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
///   "shift", and the first frames after a junction may still be the turn; None where the
///   agent never drives along a lane after it;
/// - where the agent is already moving sideways at t = 0 (the median offset changing by at
///   least `motion_speed`): where that motion began, going back frame by frame while the
///   median keeps moving the same way, at most to `lookback` ([`sideways_motion_start`]).
fn lateral_reference(offsets: &[Option<PathOffsetAt>], time: &[f64], w: &ReferenceWindow) -> Option<f64> {
    let (t0, n, half) = (w.t0, w.n, w.half);
    let around: Vec<PathOffsetAt> = (t0.saturating_sub(half)..=t0 + half).filter(|&f| f < n).filter_map(|f| offsets[f]).collect();
    if around.iter().any(|o| o.junction) {
        let mut after: Vec<f64> = (t0..n)
            .filter_map(|f| offsets[f])
            .skip_while(|o| o.junction || !o.aligned)
            .take(2 * half + 1)
            .filter(|o| !o.junction)
            .map(|o| o.offset)
            .collect();
        return median(&mut after);
    }
    sideways_motion_start(offsets, time, w)
}

fn median(x: &mut [f64]) -> Option<f64> {
    x.sort_by(f64::total_cmp);
    x.get(x.len() / 2).copied()
}

/// The median offset over the measured frames within ±`half` of `f`, outside junctions.
fn median_offset_around(offsets: &[Option<PathOffsetAt>], f: usize, w: &ReferenceWindow) -> Option<f64> {
    let mut x: Vec<f64> = (f.saturating_sub(w.half)..=f + w.half)
        .filter(|&g| g < w.n)
        .filter_map(|g| offsets[g])
        .filter(|o| !o.junction)
        .map(|o| o.offset)
        .collect();
    median(&mut x)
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
    Some(r)
}

/// The lanes the agent drives — those of its lane decision (`lane_positive`), each held
/// lane_decision_hold (a lane the nearest match only flickers to, at a junction, is not
/// driven) — and everything downstream of the last of them in its lane `sequence`: where a
/// leader along the path may be ([`leader_along_path`]; a car taking the other branch of a fork
/// is on the t = 0 lane's downstream, not on the agent's path).
fn driven_lanes(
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
struct Following {
    share: f64,
    along_path_share: f64,
    leader: Option<(usize, f64)>,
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
fn follow(
    i: usize,
    motions: &[AgentMotion],
    lanes: &SceneLanes,
    downstream: &mut HashMap<i64, BTreeSet<i64>, IdHashing>,
    driven: &BTreeSet<i64>,
    n: usize,
    cfg: &LabelConfig,
) -> Following {
    let me = &motions[i];
    let t = &me.traj;
    let (mut lead_time, mut path_time) = (0.0, 0.0);
    let mut leaders: HashMap<usize, (usize, f64), IdHashing> = HashMap::default();
    // Every lane path the agent may need, computed (or found cached) before the frame loop, so
    // the loop only reads them.
    for near in &me.near {
        for &(v, _) in near {
            let l = lanes.lane_of(v);
            downstream_of(downstream, lanes, l);
        }
    }
    let on_driven = |lane: i64| driven.contains(&lane);
    let downstream = &*downstream;
    let mut paths: Vec<&BTreeSet<i64>> = Vec::new();
    let t0 = t.t0();
    for f in t.future().take_while(|&f| f < n) {
        let (Some(h), Some(s)) = (me.heading[f], me.speed(f)) else { continue };
        if s < cfg.still_speed || me.near[f - t0].is_empty() {
            continue;
        }
        paths.clear();
        let mut last = None;
        for &(v, _) in &me.near[f - t0] {
            let l = lanes.lane_of(v);
            if last != Some(l) {
                paths.extend(downstream.get(&l));
                last = Some(l);
            }
        }
        let on_path = |lane: i64| paths.iter().any(|d| d.contains(&lane));
        let reach = (cfg.follow_headway * s + cfg.follow_gap_offset).min(cfg.follow_max_gap);
        let (c, sn) = (h.cos(), h.sin());
        // (agent, gap, found only along the path)
        let mut best: Option<(usize, f64, bool)> = None;
        for (j, other) in motions.iter().enumerate() {
            if j == i || !other.traj.valid[f] {
                continue;
            }
            // The cheap geometric tests first; the lane-path lookups only for agents that pass them.
            let d = [other.traj.pos[f][0] - t.pos[f][0], other.traj.pos[f][1] - t.pos[f][1]];
            if d[0] * d[0] + d[1] * d[1] > reach * reach || other.near[f - t0].is_empty() {
                continue;
            }
            let lon = c * d[0] + sn * d[1];
            let lat = -sn * d[0] + c * d[1];
            if lon > 0.0 && lon <= reach && lat.abs() <= cfg.follow_lateral {
                if best.is_none_or(|b| lon < b.1) && other.near[f - t0].iter().any(|&(v, _)| on_path(lanes.lane_of(v))) {
                    best = Some((j, lon, false));
                }
            } else if let Some(gap) =
                leader_along_path(lanes, t.pos[f], me.lane[f], other.traj.pos[f], &other.near[f - t0], &on_driven, reach, cfg)
                && best.is_none_or(|b| gap < b.1)
            {
                best = Some((j, gap, true));
            }
        }
        if let Some((j, gap, along_path)) = best {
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

/// A leader along the lane path (F through curves and junctions): the other agent, at `q`
/// with candidate vectors `other_near`, is on a lane of the agent's path (`on_path`: the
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
    other_near: &[(u32, f64)],
    on_path: &dyn Fn(i64) -> bool,
    reach: f64,
    cfg: &LabelConfig,
) -> Option<f64> {
    let bend_min = cfg.follow_path_bend_deg.to_radians();
    let mut best: Option<f64> = None;
    for &(w, _) in other_near {
        let lb = lanes.lane_of(w);
        if !on_path(lb) {
            continue;
        }
        let (to, across) = (lanes.station(q, w), lanes.signed_offset(q, w));
        if let Some(v) = own {
            // Only where the path bends between the two: along a straight path (a straight
            // crossing of a junction too) the heading line is the path, and its test stands.
            let bend = heading_difference(lanes.heading(v), lanes.heading(w)) > bend_min;
            if !bend || (lanes.signed_offset(p, v) - across).abs() > cfg.follow_lateral {
                continue;
            }
            if let Some(g) = lanes.path_distance(lanes.lane_of(v), lanes.station(p, v), lb, to, reach)
                && g > 0.0
                && best.is_none_or(|b| g < b)
            {
                best = Some(g);
            }
        }
    }
    best
}

/// The priority rule S > N > D > F > I, with U for tracks too short or too broken to judge;
/// returns the rule that decided. An agent that is not moving is never I: still over the
/// whole future it has stopped for all of it (S).
pub fn classify(m: &Measurements, cfg: &LabelConfig, time_base: &TimeBase) -> Rule {
    if too_short(m, cfg, time_base) {
        return if m.identity_switch { Rule::IdentitySwitch } else { Rule::TooShort };
    }
    if m.static_type {
        // Static objects do not drive: still over the whole scenario they are parked; a track
        // that moves is an artefact (a wandering detection) or a wrong type, not a maneuver.
        return if m.parked { Rule::Parked } else { Rule::StaticMoving };
    }
    if m.max_step_speed > cfg.broken_speed {
        return Rule::Broken;
    }
    if m.parked {
        return Rule::Parked;
    }
    if is_stop(m.stop_duration, cfg) {
        return Rule::Stop;
    }
    if m.lane_change {
        return if m.lane_change_hold >= cfg.lane_change_hold { Rule::LaneChange } else { Rule::LaneChangeAtWindowEnd };
    }
    if m.nudge_offset > cfg.nudge_offset {
        return Rule::Nudge;
    }
    if m.speed_t0.is_finite()
        && m.min_future_speed.is_finite()
        && m.speed_t0 - m.min_future_speed >= decel_threshold(m.speed_t0, cfg)
        && m.decel_hold >= cfg.decel_min_hold_seconds - 1e-9
    {
        return Rule::Decelerate;
    }
    if m.follow_share >= cfg.follow_min_share {
        let straight = m.follow_share - m.follow_along_path_share;
        return if straight >= cfg.follow_min_share { Rule::Follow } else { Rule::FollowAlongPath };
    }
    Rule::Ignore
}

/// Object types that do not drive: static, background, construction, riderless_bicycle.
pub fn is_static_type(t: crate::sequence::ObjectType) -> bool {
    use crate::sequence::ObjectType as O;
    matches!(t, O::Static | O::Background | O::Construction | O::RiderlessBicycle)
}

fn rule_half_window(cfg: &LabelConfig, time_base: &TimeBase) -> usize {
    cfg.robust_half_window_steps(time_base)
}

/// Where the agent carries the dataset's velocity: for each observed step, whether that
/// velocity is below `still` at every observed step within ±`half` of it.
fn column_still_steps(agent: &crate::scene::Agent, t: &Trajectory, half: usize, still: f64) -> Option<Vec<bool>> {
    let v = agent.velocity.as_ref()?;
    let slow: Vec<bool> = (0..t.len()).map(|f| !t.valid[f] || f >= v.len() || (v[f][0] as f64).hypot(v[f][1] as f64) < still).collect();
    Some((0..t.len()).map(|f| t.valid[f] && (f.saturating_sub(half)..=(f + half).min(t.len() - 1)).all(|k| slow[k])).collect())
}

/// What cleaning finds on a track beyond repeats and jumps ([`TrackFindings`]): steps
/// discounted at its ends; where the dataset gives a velocity, the steps where it differs
/// from the robust speed by more than velocity_fault_speed (first row, last row, low, high),
/// and the steps still by that column while the positions move.
fn track_findings(
    agent: &crate::scene::Agent,
    t: &Trajectory,
    trusted: &[bool],
    vel: &[Option<[f64; 2]>],
    half: usize,
    cfg: &LabelConfig,
) -> TrackFindings {
    let mut out = TrackFindings { end_frames: (0..t.len()).filter(|&f| t.valid[f] && !trusted[f]).count(), ..TrackFindings::default() };
    let Some(col) = agent.velocity.as_ref() else { return out };
    out.has_velocity = true;
    // Repeats and jumps are dropped from `t`: the first and last steps the dataset observed.
    let observed: Vec<usize> = (0..t.len())
        .filter(|&f| {
            if f < agent.history_valid.len() {
                agent.history_valid[f]
            } else {
                agent.future_valid.get(f - agent.history_valid.len()).copied().unwrap_or(false)
            }
        })
        .collect();
    let (Some(&first), Some(&last)) = (observed.first(), observed.last()) else { return out };
    let still = column_still_steps(agent, t, half, cfg.still_speed).unwrap_or_default();
    for f in (0..t.len().min(col.len())).filter(|&f| t.valid[f]) {
        let Some(robust) = speed(vel[f]) else { continue };
        let c = (col[f][0] as f64).hypot(col[f][1] as f64);
        if (c - robust).abs() > cfg.velocity_fault_speed {
            match f {
                _ if f == first => out.velocity_first_row += 1,
                _ if f == last => out.velocity_last_row += 1,
                _ if c < robust => out.velocity_low += 1,
                _ => out.velocity_high += 1,
            }
        }
        if still.get(f).copied().unwrap_or(false) && robust >= cfg.still_speed {
            out.standing_jumps += 1;
        }
    }
    out
}

/// U: fewer observed history or future steps than min_history_seconds / min_future_seconds
/// make in the time base.
fn too_short(m: &Measurements, cfg: &LabelConfig, time_base: &TimeBase) -> bool {
    m.valid_history < time_base.steps(cfg.min_history_seconds) || m.valid_future < time_base.steps(cfg.min_future_seconds)
}

/// The nominal length of a whole sequence, s, to a tenth (AV1: 5).
fn whole_span(time_base: &TimeBase) -> f64 {
    (time_base.steps_total() as f64 * time_base.nominal_tick() * 10.0).round() / 10.0
}

/// S: a stop of at least stop_duration (to a microsecond: a stretch of ten 0.1 s frames sums to
/// 0.9999999 s).
fn is_stop(duration: f64, cfg: &LabelConfig) -> bool {
    duration >= cfg.stop_duration - 1e-6
}

/// D, sustained: the time (frame spans) of the future frames whose robust speed is at least
/// D's drop below v0 ([`decel_threshold`]); 0 where v0 is undefined.
fn decel_hold(m: &Measurements, me: &AgentMotion, t: &Trajectory, frames: std::ops::Range<usize>, cfg: &LabelConfig) -> f64 {
    if !m.speed_t0.is_finite() {
        return 0.0;
    }
    let below = m.speed_t0 - decel_threshold(m.speed_t0, cfg);
    let n = frames.end;
    frames.filter(|&f| me.speed(f).is_some_and(|v| v <= below)).map(|f| kinematics::frame_span(&t.time, n, f)).fold(0.0, |a, x| a + x)
}

/// D's drop: max(decel_min_drop, decel_min_ratio × v0).
pub fn decel_threshold(v0: f64, cfg: &LabelConfig) -> f64 {
    cfg.decel_min_drop.max(cfg.decel_min_ratio * v0)
}

/// Why each rule before the deciding one did not fire, and why that one did, in priority
/// order (what `htkit label --explain` prints).
pub fn reasons(m: &Measurements, cfg: &LabelConfig, time_base: &TimeBase) -> Vec<String> {
    let decided = classify(m, cfg, time_base);
    let mut out = Vec::new();
    for rule in Rule::ALL {
        let (fired, text) = match rule {
            Rule::IdentitySwitch => (
                decided == rule,
                format!(
                    "switches onto another object in the future: {}",
                    if m.identity_switch { "yes (the steps from then on dropped)" } else { "no" }
                ),
            ),
            Rule::TooShort => (
                decided == rule,
                format!(
                    "history {} (U below {}), future {} (U below {})",
                    m.valid_history,
                    time_base.steps(cfg.min_history_seconds),
                    m.valid_future,
                    time_base.steps(cfg.min_future_seconds)
                ),
            ),
            Rule::Broken => (decided == rule, format!("fastest cleaned step {:.1} m/s (U above {})", m.max_step_speed, cfg.broken_speed)),
            Rule::StaticMoving => (
                decided == rule,
                format!(
                    "static object type: {}",
                    if !m.static_type {
                        "no"
                    } else if m.parked {
                        "yes, still over the whole scenario"
                    } else {
                        "yes, and not still over the whole scenario"
                    }
                ),
            ),
            Rule::Parked => {
                (decided == rule, format!("still over the whole {} s: {}", whole_span(time_base), if m.parked { "yes" } else { "no" }))
            }
            Rule::Stop => (
                decided == rule,
                format!("longest stop {:.2} s (S from {} s below {} m/s)", m.stop_duration, cfg.stop_duration, cfg.stop_speed),
            ),
            Rule::LaneChange => (
                decided == rule,
                format!(
                    "sideways lane held {:.2} s (from {} s), lateral shift {:.2} m (from {} m)",
                    m.lane_change_hold, cfg.lane_change_hold, m.lateral_shift, cfg.lane_change_offset
                ),
            ),
            Rule::LaneChangeAtWindowEnd => {
                (decided == rule, format!("new lane held to the window's end: {}", if decided == rule { "yes" } else { "no" }))
            }
            Rule::Nudge => (
                decided == rule,
                format!(
                    "shift held {} s: {:.2} m (N above {} m), heading off the lane up to {:.0}° (needs > {}°)",
                    cfg.nudge_hold, m.nudge_offset, cfg.nudge_offset, m.nudge_angle, cfg.nudge_angle_deg
                ),
            ),
            Rule::Decelerate => (
                decided == rule,
                format!(
                    "v0 {:.2} → min {:.2} m/s: drop {:.2} (D from {:.2}) held {:.2} s (from {})",
                    m.speed_t0,
                    m.min_future_speed,
                    m.speed_t0 - m.min_future_speed,
                    decel_threshold(m.speed_t0, cfg),
                    m.decel_hold,
                    cfg.decel_min_hold_seconds
                ),
            ),
            Rule::Follow => {
                let straight = m.follow_share - m.follow_along_path_share;
                (decided == rule, format!("leader share {straight:.2} straight ahead (F from {})", cfg.follow_min_share))
            }
            Rule::FollowAlongPath => (
                decided == rule,
                format!("leader share {:.2} with those along the lane path (F from {})", m.follow_share, cfg.follow_min_share),
            ),
            Rule::Ignore => (decided == rule, "moving, none of the above".to_string()),
        };
        out.push(format!("{} {:<11} {text}", if fired { "=>" } else { "  " }, rule.name()));
        if fired {
            break;
        }
    }
    out
}

/// Lane vectors within `lane_decision_distance` of an observed future position whose heading is
/// within `lane_decision_angle` of the motion there (`candidates(f)`: those vectors with their
/// distances); where the agent is still (slower than still_speed), only the vector it stands on:
/// the nearest candidate (lowest index on ties), aligned with its last heading when it has one.
/// A lane counts only where the agent is matched to it for `lane_decision_hold` seconds in all
/// (each frame standing for its [`kinematics::frame_span`]): a fork branch it only brushes, or
/// a crossing lane at one bad frame, gives no positives.
pub fn lane_decision<'a>(
    t: &Trajectory,
    vel: &[Option<[f64; 2]>],
    cfg: &LabelConfig,
    lanes: &SceneLanes,
    candidates: impl Fn(usize) -> Cow<'a, [(u32, f64)]>,
) -> Vec<u32> {
    let n = t.time.iter().take_while(|x| !x.is_nan()).count();
    let mut vectors = BTreeSet::new();
    let mut lane_time: Vec<(i64, f64)> = Vec::new();
    let mut frame_lanes: Vec<i64> = Vec::new();
    for (f, &v) in vel.iter().enumerate().take(n.min(t.len())).skip(t.history_steps) {
        if !t.valid[f] {
            continue;
        }
        let near = candidates(f);
        frame_lanes.clear();
        if speed(v).is_some_and(|s| s >= cfg.still_speed) {
            for x in near.iter() {
                vectors.insert(x.0);
                frame_lanes.push(lanes.lane_of(x.0));
            }
        } else if let Some(v) = lanes::nearest(&near) {
            vectors.insert(v);
            frame_lanes.push(lanes.lane_of(v));
        }
        frame_lanes.sort_unstable();
        frame_lanes.dedup();
        let span = kinematics::frame_span(&t.time, n, f);
        for &l in &frame_lanes {
            match lane_time.iter_mut().find(|x| x.0 == l) {
                Some(x) => x.1 += span,
                None => lane_time.push((l, span)),
            }
        }
    }
    let held = |l: i64| lane_time.iter().any(|x| x.0 == l && x.1 >= cfg.lane_decision_hold - 1e-9);
    vectors.into_iter().filter(|&v| held(lanes.lane_of(v))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn judged() -> Measurements {
        Measurements {
            valid_history: 20,
            valid_future: 30,
            speed_t0: 10.0,
            min_future_speed: 9.5,
            decel_hold: 1.0,
            ..Measurements::default()
        }
    }

    #[test]
    fn classify_follows_the_priority_s_n_d_f_i() {
        let av1 = TimeBase::new(20, 30, crate::timebase::Tick::ByRank { nominal_seconds: 0.1 });
        let classify = |m: &Measurements, cfg: &LabelConfig| super::classify(m, cfg, &av1).maneuver();
        let cfg = LabelConfig::default();
        let m = judged();
        assert_eq!(classify(&m, &cfg), Maneuver::Ignore);
        assert_eq!(classify(&Measurements { follow_share: 0.5, ..m.clone() }, &cfg), Maneuver::Follow);
        // D: a drop of at least max(1.5 m/s, 20 % of v0); 10 → 8 is 2.0 = 20 %.
        assert_eq!(classify(&Measurements { min_future_speed: 8.0, follow_share: 1.0, ..m.clone() }, &cfg), Maneuver::Decelerate);
        assert_eq!(classify(&Measurements { min_future_speed: 8.1, ..m.clone() }, &cfg), Maneuver::Ignore);
        // ... held for more than one 0.1 s frame: a one-frame dip is no slow-down.
        assert_eq!(classify(&Measurements { min_future_speed: 8.0, decel_hold: 0.1, ..m.clone() }, &cfg), Maneuver::Ignore);
        // A slow agent: 3 → 1.6 is only 1.4 m/s.
        assert_eq!(classify(&Measurements { speed_t0: 3.0, min_future_speed: 1.6, ..m.clone() }, &cfg), Maneuver::Ignore);
        assert_eq!(classify(&Measurements { nudge_offset: 1.1, min_future_speed: 0.0, ..m.clone() }, &cfg), Maneuver::Nudge);
        assert_eq!(classify(&Measurements { lane_change: true, ..m.clone() }, &cfg), Maneuver::Nudge);
        assert_eq!(classify(&Measurements { stop_duration: 1.0, lane_change: true, ..m.clone() }, &cfg), Maneuver::Stop);
        assert_eq!(classify(&Measurements { valid_future: 19, stop_duration: 5.0, ..m.clone() }, &cfg), Maneuver::Unknown);
        assert_eq!(classify(&Measurements { valid_history: 9, ..m.clone() }, &cfg), Maneuver::Unknown);
        // The U thresholds are seconds: at a regular 0.1 s tick 1.0 s and 2.0 s are 10 and 20
        // steps; at 0.2 s, 5 and 10.
        let coarse = TimeBase::new(10, 15, crate::timebase::Tick::Regular { seconds: 0.2 });
        let at = |m: &Measurements| super::classify(m, &cfg, &coarse).maneuver();
        assert_eq!(at(&Measurements { valid_history: 5, valid_future: 10, ..m.clone() }), Maneuver::Ignore);
        assert_eq!(at(&Measurements { valid_history: 4, valid_future: 10, ..m.clone() }), Maneuver::Unknown);
        assert_eq!(at(&Measurements { valid_history: 5, valid_future: 9, ..m }), Maneuver::Unknown);
    }
}
