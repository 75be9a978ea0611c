//! Maneuver decisions (S N D F I U) and lane-decision ground truth (docs/reference.md §4, paper
//! Table 2). [`label_scene`] is a pure function of a scene and the label thresholds; thresholds
//! stated in seconds become steps through the scene's time base.
//!
//! This module is the driver: it measures each agent's motion ([`Measurements`]) and hands the
//! measurements to the rules. The concepts live beside it: [`kinematics`] (cleaning, robust
//! speed), [`lanes`] (lane matching, the lane graph), `lateral` (lateral motion: lane changes
//! and nudges), `following` (leaders ahead) and `rules` (the priority rule S > N > D > F > I
//! with U, and why it decided).

mod following;
pub mod kinematics;
pub mod lanes;
mod lateral;
mod rules;
pub mod runs;

use std::borrow::Cow;
use std::collections::{BTreeSet, HashMap};

use crate::config::LabelConfig;
use crate::scene::{Agent, Scene};
use crate::trajectory_type::{MotionState, TrajectoryType, classify_trajectory};
use crate::util::hash::IdHashing;
use following::{driven_lanes, follow};
use kinematics::{Trajectory, headings, max_step_speed, speed};
use lanes::{LaneTypes, SceneLanes};
use lateral::{LateralShift, PathOffset, cut_short, lane_matches, lane_sequence, sideways_hold, straddles_t0};
use rules::{decel_hold, is_stop, too_short};

pub use crate::maneuver::Maneuver;
pub use rules::{Rule, classify, decel_threshold, is_static_type, reasons};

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
    /// Why `lateral_shifts` holds no measured step (None where one is measured). Not stored
    /// in label shards; `htkit show --labels` says it under the empty chart.
    pub lateral_unmeasured: Option<LateralUnmeasured>,
    /// Longest stop in the future: the longest stretch whose fitted speed is below stop_speed
    /// ([`kinematics::longest_stop`]), s; 0 without a frame slower than 4 × stop_speed.
    pub stop_duration: f64,
    /// Still (robust speed below still_speed) over every observed frame of the 5 s.
    pub parked: bool,
    /// Lane ids the agent is matched to, t = 0 then the future, repeats collapsed.
    pub lane_sequence: Vec<i64>,
    /// The lane vector the agent is matched to at each step that has one, t = 0 then the
    /// future: (step, vector), ascending by step; `lane_sequence` is its lanes, repeats
    /// collapsed. Not stored in label shards (read back, it is empty); `htkit show --labels`
    /// and `--explain` read the spans of the lanes from it ([`lane_runs`]).
    pub lane_matches: Vec<(usize, u32)>,
    /// Longest time a sideways lane (neighbour, or not linked and more than lane_change_jump
    /// away) is held after the agent moves onto it, s.
    pub lane_change_hold: f64,
    /// The lane change's lateral shift: the largest |signed offset − reference| from the lanes
    /// the agent drives over the future, outside junctions, m (docs/reference.md §4.4);
    /// measured only where a sideways lane is reached and held (lane_change_hold, or to the end
    /// of the window), else 0.
    pub lateral_shift: f64,
    /// A lane change: a sideways lane held for lane_change_hold and a lateral shift of at
    /// least lane_change_offset, or one whose shift the end of the observed future cuts short
    /// ([`lateral::cut_short`]).
    pub lane_change: bool,
    /// How fast the lane change's shift grows over the last lane_change_hold of the observed
    /// future, m/s (0 where unmeasured). Not stored in label shards.
    pub shift_growth_at_end: f64,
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
    /// The challenge's trajectory-type bucket of the ground truth ([`trajectory_type_of`]);
    /// None without the dataset's heading and velocity, or without an observed future step.
    pub trajectory_type: Option<TrajectoryType>,
}

/// Why no step of an agent's lateral shift was measured ([`Measurements::lateral_unmeasured`]):
/// the one reason that applies, so a picture need not list them all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LateralUnmeasured {
    /// Too short to judge (U): the lateral measurements are skipped.
    TooShort,
    /// A static object type: it makes no lane decision, skipped.
    StaticType,
    /// Parked or stopped: S outranks N, skipped.
    Stopped,
    /// No lane vector within lane_match_distance aligned with the motion at t = 0: no lane
    /// path to measure from.
    NoLaneAtT0,
    /// The t = 0 position was cleaned away (a jump or a repeat) or is missing: no lane matched
    /// there, no lane path to measure from.
    NoPositionAtT0,
    /// The frames around t = 0 lie in a junction and the agent never drives along a lane
    /// outside it afterwards: no reference offset to measure from.
    ReferenceInJunction,
    /// No offset measured around t = 0 to take the reference from.
    NoReference,
    /// Every future step from the reference on lies in a junction or is missing.
    FutureInJunction,
}

impl LateralUnmeasured {
    /// The reason in words, thresholds from `cfg`.
    pub fn describe(self, cfg: &LabelConfig) -> String {
        match self {
            LateralUnmeasured::TooShort => "too short to judge (U): not measured".into(),
            LateralUnmeasured::StaticType => "static object type: makes no lane decision".into(),
            LateralUnmeasured::Stopped => "stopped or parked (S outranks N): not measured".into(),
            LateralUnmeasured::NoLaneAtT0 => {
                format!("no lane within {} m aligned with its motion at t = 0", cfg.lane_match_distance)
            }
            LateralUnmeasured::NoPositionAtT0 => "the t = 0 position was cleaned away (or is missing): no lane path from it".into(),
            LateralUnmeasured::ReferenceInJunction => {
                "the t = 0 reference falls in a junction, and no lane is driven along after it".into()
            }
            LateralUnmeasured::NoReference => "no offset measured around t = 0 to take the reference from".into(),
            LateralUnmeasured::FutureInJunction => "every future step from the reference on is in a junction or missing".into(),
        }
    }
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

/// When [`AgentMotion::of`] matches a motion's steps to lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LaneMatching {
    /// Every step from t = 0 on, at once: an agent's (its labels read them all).
    Now,
    /// Only the steps a leader search asks for ([`AgentMotion::near_at`]): a future track's, as
    /// most are never near an agent's path and a WOMD scene has up to ~150 of them.
    WhenAsked,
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
    /// Where the dataset gives a velocity: the steps still by it ([`column_still_steps`]).
    column_still: Option<Vec<bool>>,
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
    /// indexed by step − t0. Empty for a future track: [`AgentMotion::near_at`] matches its
    /// steps when a leader search first asks.
    near: Vec<Vec<(u32, f64)>>,
    /// A future track's lane matches, made when first asked ([`AgentMotion::near_at`]); empty
    /// for an agent.
    near_asked: Vec<std::cell::OnceCell<Vec<(u32, f64)>>>,
    /// The lane types the object is matched to.
    types: LaneTypes,
}

impl AgentMotion {
    /// One agent's motion: its track without the steps after an identity switch, cleaned by
    /// `rule`; the robust velocities fitted over the frames that measure speed, its headings,
    /// and its lane matches from t = 0 on (aligned within `match_angle`), made as `matching`
    /// says.
    #[allow(clippy::too_many_arguments)]
    fn of(
        a: &Agent,
        scene: &Scene,
        lanes: &SceneLanes,
        rule: &kinematics::CleanRule,
        match_angle: f64,
        cfg: &LabelConfig,
        matching: LaneMatching,
    ) -> AgentMotion {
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
        let cleaning = kinematics::clean_in_place(&mut traj, rule);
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
        let column_still = column_still_steps(a, &traj, rule.half_window, cfg.still_speed);
        let findings = track_findings(a, &traj, &trusted, &vel, column_still.as_deref(), cfg);
        let heading = headings(&vel, &traj.valid, cfg.still_speed);
        let types = LaneTypes::for_object(a.object_type);
        let mut lane = vec![None; steps];
        let mut near = vec![Vec::new(); steps - t0];
        let mut near_asked = Vec::new();
        if matching == LaneMatching::Now {
            for f in t0..steps {
                if traj.valid[f] {
                    near[f - t0] = lanes.near(traj.pos[f], heading[f], cfg.lane_match_distance, match_angle, types);
                    lane[f] = lanes::nearest(&near[f - t0]);
                }
            }
        } else {
            near_asked = vec![std::cell::OnceCell::new(); steps - t0];
        }
        AgentMotion {
            traj,
            observed,
            switched: switch.is_some(),
            trusted,
            findings,
            column_still,
            cleaning,
            vel,
            steady,
            vel_t0,
            heading,
            lane,
            near,
            near_asked,
            types,
        }
    }

    /// The vectors near step `f` (from t = 0 on; as `near`): an agent's, or a future track's,
    /// matched the first time they are asked for.
    fn near_at(&self, f: usize, lanes: &SceneLanes, cfg: &LabelConfig) -> &[(u32, f64)] {
        let k = f - self.traj.t0();
        match self.near_asked.get(k) {
            None => &self.near[k],
            Some(cell) => cell.get_or_init(|| {
                if !self.traj.valid[f] {
                    return Vec::new();
                }
                lanes.near(self.traj.pos[f], self.heading[f], cfg.lane_match_distance, cfg.lane_match_angle_deg.to_radians(), self.types)
            }),
        }
    }

    /// The matched lane vector at the first observed frame from lateral_reference_lookback_seconds
    /// before t = 0 (before t = 0), matched as the frames from t = 0 on are: the lane a change
    /// under way at t = 0 began on ([`lateral::sideways_hold`]). One match, made only for the
    /// agents that need it.
    fn lane_before_t0(&self, a: &Agent, scene: &Scene, lanes: &SceneLanes, cfg: &LabelConfig) -> Option<u32> {
        let t = &self.traj;
        let t0 = t.t0();
        let lookback = t0.saturating_sub(scene.time_base.steps(cfg.lateral_reference_lookback_seconds));
        let f = (lookback..t0).find(|&f| t.valid[f])?;
        let near = lanes.near(
            t.pos[f],
            self.heading[f],
            cfg.lane_match_distance,
            cfg.lane_match_angle_deg.to_radians(),
            LaneTypes::for_object(a.object_type),
        );
        lanes::nearest(&near)
    }

    fn speed(&self, f: usize) -> Option<f64> {
        speed(self.vel[f])
    }
}

/// Labels every agent of a scene. The scene's future tracks ([`crate::scene::FutureTrack`]: observed in the
/// future, not at t = 0) are not labelled, but can lead: their motions follow the agents'.
pub fn label_scene(scene: &Scene, cfg: &LabelConfig) -> Vec<AgentLabel> {
    let lanes = SceneLanes::new(scene);
    let match_angle = cfg.lane_match_angle_deg.to_radians();
    let rule = kinematics::CleanRule::of(cfg, &scene.time_base);
    let agents: Vec<AgentMotion> =
        scene.agents.iter().map(|a| AgentMotion::of(a, scene, &lanes, &rule, match_angle, cfg, LaneMatching::Now)).collect();
    let later: Vec<LaterMotion> = scene
        .future_tracks
        .iter()
        .map(|t| {
            let agent = t.as_agent(&scene.time_base);
            LaterMotion { raw: Trajectory::of(&agent, scene), agent, motion: std::cell::OnceCell::new() }
        })
        .collect();
    let by_x = Motions::by_x(&agents, &later, scene.timestamps.len());
    let motions = Motions { agents, later, by_x, scene, lanes: &lanes, rule, match_angle, cfg };
    let mut downstream: HashMap<i64, BTreeSet<i64>, IdHashing> = HashMap::default();
    (0..scene.agents.len()).map(|i| label_agent(i, scene, &lanes, &motions, &mut downstream, cfg)).collect()
}

/// The motions a leader search reads ([`follow`]): the agents' (index `j` below the agents'
/// count), made before any is labelled, and past them the scene's future tracks', each made the
/// first time a search finds its track within reach ([`Motions::within`]): most of WOMD's ~150
/// a scene never come near a moving agent.
struct Motions<'s> {
    agents: Vec<AgentMotion>,
    later: Vec<LaterMotion>,
    /// Per step, the motions observed there (an agent's cleaned step, a future track's raw one)
    /// as (x, index), ascending: who can be within reach ([`Motions::candidates`]).
    by_x: Vec<Vec<(f64, usize)>>,
    scene: &'s Scene,
    lanes: &'s SceneLanes<'s>,
    rule: kinematics::CleanRule,
    match_angle: f64,
    cfg: &'s LabelConfig,
}

/// A future track as an agent, its raw steps, and its motion once made.
struct LaterMotion {
    agent: Agent,
    /// The steps before cleaning: cleaning only drops steps, never moves one, so a step that is
    /// out of reach here is out of reach in the motion.
    raw: Trajectory,
    motion: std::cell::OnceCell<AgentMotion>,
}

impl Motions<'_> {
    fn by_x(agents: &[AgentMotion], later: &[LaterMotion], steps: usize) -> Vec<Vec<(f64, usize)>> {
        let tracks = agents.iter().map(|m| &m.traj).chain(later.iter().map(|l| &l.raw));
        let mut by_x: Vec<Vec<(f64, usize)>> = vec![Vec::new(); steps];
        for (j, t) in tracks.enumerate() {
            for (f, at) in by_x.iter_mut().enumerate().take(t.len()) {
                if t.valid[f] {
                    at.push((t.pos[f][0], j));
                }
            }
        }
        for at in &mut by_x {
            at.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        }
        by_x
    }

    /// The motions observed at step `f` whose x is within `reach` of `p`'s, by x: a superset of
    /// those [`Motions::within`] `reach`.
    fn candidates(&self, f: usize, p: [f64; 2], reach: f64) -> impl Iterator<Item = usize> + '_ {
        let at = self.by_x.get(f).map_or(&[][..], Vec::as_slice);
        let lo = at.partition_point(|&(x, _)| x < p[0] - reach);
        at[lo..].iter().take_while(move |&&(x, _)| x <= p[0] + reach).map(|&(_, j)| j)
    }

    /// Motion `j` where its cleaned track is observed at step `f` within `reach` of `p` (a
    /// future track's motion made here, the first time its raw step passes).
    #[inline]
    fn within(&self, j: usize, f: usize, p: [f64; 2], reach: f64) -> Option<&AgentMotion> {
        let near = |t: &Trajectory| {
            let d = [t.pos[f][0] - p[0], t.pos[f][1] - p[1]];
            t.valid[f] && d[0] * d[0] + d[1] * d[1] <= reach * reach
        };
        let other = match self.agents.get(j) {
            Some(m) => m,
            None => {
                let l = &self.later[j - self.agents.len()];
                if !near(&l.raw) {
                    return None;
                }
                l.motion.get_or_init(|| {
                    AgentMotion::of(&l.agent, self.scene, self.lanes, &self.rule, self.match_angle, self.cfg, LaneMatching::WhenAsked)
                })
            }
        };
        near(&other.traj).then_some(other)
    }
}

/// The track id of motion `j` of [`label_scene`]: an agent's, or past them a future track's.
fn track_id_of(scene: &Scene, j: usize) -> &str {
    match scene.agents.get(j) {
        Some(a) => &a.track_id,
        None => &scene.future_tracks[j - scene.agents.len()].track_id,
    }
}

fn label_agent(
    i: usize,
    scene: &Scene,
    lanes: &SceneLanes,
    motions: &Motions,
    downstream: &mut HashMap<i64, BTreeSet<i64>, IdHashing>,
    cfg: &LabelConfig,
) -> AgentLabel {
    let me = &motions.agents[i];
    let t = &me.traj;
    let hist = t.history_steps;
    let n = scene.timestamps.len().min(t.len());
    let mut m = track_measurements(me, &scene.agents[i]);
    let lane_positive = lane_positives(me, &scene.agents[i], lanes, cfg);
    measure_speed(&mut m, me, n, cfg);
    m.parked = parked(m.static_type, me, n, cfg);
    m.lane_matches = lane_matches(me, n);
    let sequence = lane_sequence(&m.lane_matches, lanes);
    m.lane_sequence = sequence.iter().map(|&(_, v)| lanes.lane_of(v)).collect();
    // Too short to judge (U), or stopped (S, which outranks N, D and F): the costlier
    // measurements below are skipped and stay 0 / none.
    let unknown = too_short(&m, cfg, &scene.time_base) || m.static_type;
    let stopped = m.parked || is_stop(m.stop_duration, cfg);
    if !unknown && !stopped {
        let mut hold = sideways_hold(me, &sequence, None, lanes, n, cfg);
        // A change crossed onto the t = 0 lane just before t = 0, still under way (straddles_t0):
        // measured with that move.
        let mut driven = None;
        // A move begun in a junction is the turn (turning is not N): a wide turn settling
        // into its exit lane crosses lanes the same way.
        let before = if hold.holds(cfg) {
            None
        } else {
            me.lane_before_t0(&scene.agents[i], scene, lanes, cfg).filter(|&v| !scene.vectors[v as usize].intersection)
        };
        if let Some(before) = before {
            let entered = sideways_hold(me, &sequence, Some(before), lanes, n, cfg);
            if entered.holds(cfg) {
                let d = LateralShift::measure(me, lanes, downstream, PathOffset::DrivenSigned, n, cfg, &scene.time_base);
                if straddles_t0(&hold, &entered, &d, cfg) {
                    hold = entered;
                }
                driven = Some(d);
            }
        }
        m.lane_change_hold = hold.longest;
        // The lane change's shift: signed, from the lanes the agent drives; the nudge's:
        // unsigned, from the whole t = 0 lane path (see LateralShift::measure), and no more than
        // the driven lanes' shift at each frame (a nudge leaves the lanes the agent drives).
        // The costlier driven lanes are measured only where either can fire: a sideways lane
        // reached and held, or a path shift held above nudge_offset (the driven lanes can only
        // lower it).
        let sideways = hold.holds(cfg);
        let mut cut = false;
        let mut shift = LateralShift::measure(me, lanes, downstream, PathOffset::PathUnsigned, n, cfg, &scene.time_base);
        if sideways || shift.held(&t.time, hist, n, cfg.nudge_hold) > cfg.nudge_offset {
            let driven =
                driven.unwrap_or_else(|| LateralShift::measure(me, lanes, downstream, PathOffset::DrivenSigned, n, cfg, &scene.time_base));
            m.lateral_shift = if sideways { driven.largest } else { 0.0 };
            if sideways {
                (cut, m.shift_growth_at_end) = cut_short(&hold, &driven, &t.time, n, cfg);
            }
            shift.off_the_driven_lanes(&driven);
        }
        m.lateral_shifts = shift.measured.iter().map(|d| d.map_or(f32::NAN, |d| d as f32)).collect();
        m.lateral_unmeasured = shift.unmeasured;
        m.nudge_offset = shift.held(&t.time, hist, n, cfg.nudge_hold);
        m.nudge_angle = shift.largest_angle.to_degrees();
        // A stay on the new lane that the end of the window cuts short is held: the agent has
        // not gone back (a flicker between two lanes goes back).
        m.lane_change =
            ((m.lane_change_hold >= cfg.lane_change_hold || hold.to_the_end) && m.lateral_shift >= cfg.lane_change_offset) || cut;
        let driven = driven_lanes(lanes, downstream, &lane_positive, &sequence);
        let following = follow(i, motions, lanes, downstream, &driven, n, cfg);
        m.follow_share = following.share;
        m.follow_along_path_share = following.along_path_share;
        m.leader = following.leader.map(|(j, gap)| (track_id_of(scene, j).to_string(), gap));
    } else {
        m.lateral_unmeasured = Some(if !unknown {
            LateralUnmeasured::Stopped
        } else if m.static_type {
            LateralUnmeasured::StaticType
        } else {
            LateralUnmeasured::TooShort
        });
    }

    m.trajectory_type = trajectory_type_of(&scene.agents[i]);
    let rule = classify(&m, cfg, &scene.time_base);
    AgentLabel { agent_index: i, track_id: scene.agents[i].track_id.clone(), maneuver: rule.maneuver(), rule, measured: m, lane_positive }
}

/// The challenge's trajectory-type bucket of an agent's ground truth, from t = 0 to its last
/// observed future step, with the dataset's own heading and velocity
/// ([`crate::trajectory_type::classify_trajectory`], as the motion-forecasting metrics compute
/// it; in the scene frame, which changes none of its measures). None without them (Argoverse 1).
pub fn trajectory_type_of(agent: &Agent) -> Option<TrajectoryType> {
    let (heading, velocity) = (agent.heading.as_ref()?, agent.velocity.as_ref()?);
    let hist = agent.history.len();
    let states: Vec<MotionState> = (0..hist + agent.future.len())
        .map(|k| {
            let (p, valid) =
                if k < hist { (agent.history[k], agent.history_valid[k]) } else { (agent.future[k - hist], agent.future_valid[k - hist]) };
            let (h, v) = (heading.get(k).copied().unwrap_or(0.0), velocity.get(k).copied().unwrap_or([0.0; 2]));
            MotionState { x: p[0] as f64, y: p[1] as f64, heading: h, vx: v[0], vy: v[1], valid }
        })
        .collect();
    classify_trajectory(&states, hist - 1)
}

/// The measurements read off the agent's cleaned track as it is (frame counts, cleaning,
/// speeds, object type, findings); [`label_agent`] fills in the rest.
fn track_measurements(me: &AgentMotion, agent: &Agent) -> Measurements {
    let t = &me.traj;
    Measurements {
        valid_history: me.observed.0,
        valid_future: me.observed.1,
        identity_switch: me.switched,
        cleaned_repeated: me.cleaning.repeated,
        cleaned_jumps: me.cleaning.jumps,
        max_step_speed: max_step_speed(t),
        speeds: (0..t.len()).map(|f| me.speed(f).map_or(f32::NAN, |s| s as f32)).collect(),
        static_type: is_static_type(agent.object_type),
        track: me.findings,
        ..Measurements::default()
    }
}

/// The agent's lane-decision ground truth ([`lane_decision`]), on the candidates of lane
/// matching where the decision rule equals the matching rule.
fn lane_positives(me: &AgentMotion, agent: &Agent, lanes: &SceneLanes, cfg: &LabelConfig) -> Vec<u32> {
    let t = &me.traj;
    let t0 = t.t0();
    // Where the decision rule equals the matching rule, the per-frame candidates are reused.
    let same_rule = cfg.lane_decision_distance == cfg.lane_match_distance && cfg.lane_decision_angle_deg == cfg.lane_match_angle_deg;
    let angle = cfg.lane_decision_angle_deg.to_radians();
    let types = LaneTypes::for_object(agent.object_type);
    lane_decision(t, &me.vel, cfg, lanes, |f| {
        if same_rule {
            Cow::Borrowed(me.near[f - t0].as_slice())
        } else {
            Cow::Owned(lanes.near(t.pos[f], me.heading[f], cfg.lane_decision_distance, angle, types))
        }
    })
}

/// The speed measurements behind S and D: v0, the slowest future speed, the time D's drop is
/// held and the longest stop, over the frames before `n`.
fn measure_speed(m: &mut Measurements, me: &AgentMotion, n: usize, cfg: &LabelConfig) {
    let t = &me.traj;
    let hist = t.history_steps;
    // At t = 0 even where that frame was cleaned away (a jump at t = 0): the fit over the
    // frames around it.
    m.speed_t0 = speed(me.vel_t0).unwrap_or(f64::NAN);
    m.min_future_speed = (hist..n).filter_map(|f| me.speed(f)).fold(f64::NAN, f64::min);
    m.decel_hold = decel_hold(m, me, t, hist..n, cfg);
    // A slow stretch is sought only where the robust speed comes near stopping somewhere.
    m.stop_duration = if m.min_future_speed < 4.0 * cfg.stop_speed {
        kinematics::longest_still_stop(t, &me.trusted, &me.vel, cfg.stop_speed, cfg.stop_edge_speed)
    } else {
        0.0
    };
}

/// Parked ([`Measurements::parked`]): still over every observed step before `n`; for a static
/// object type (`static_type`), also still as a whole track.
fn parked(static_type: bool, me: &AgentMotion, n: usize, cfg: &LabelConfig) -> bool {
    let t = &me.traj;
    // Still at every observed step of the scenario: by the positions' fit, or, where the
    // dataset gives a velocity, by that column over the whole fit window around the step (a
    // standing object whose detected position wanders or jumps metres).
    let still = (0..n)
        .filter(|&f| t.valid[f])
        .all(|f| speed(me.steady[f]).is_some_and(|s| s < cfg.still_speed) || me.column_still.as_ref().is_some_and(|c| c[f]));
    // A static object type stands by definition unless its track moves as a whole: the box
    // centre of a long or half-hidden object wanders metres while the object stands.
    if static_type && !still {
        return kinematics::whole_track_speed(t, &me.trusted).is_some_and(|s| s < cfg.still_speed);
    }
    still
}

/// The lane and everything downstream of it, computed once per scene (`cache`).
fn downstream_of<'c>(cache: &'c mut HashMap<i64, BTreeSet<i64>, IdHashing>, lanes: &SceneLanes, lane: i64) -> &'c BTreeSet<i64> {
    cache.entry(lane).or_insert_with(|| lanes.downstream(lane))
}

/// Where the agent carries the dataset's velocity: for each observed step, whether that
/// velocity is below `still` at every observed step within ±`half` of it.
fn column_still_steps(agent: &crate::scene::Agent, t: &Trajectory, half: usize, still: f64) -> Option<Vec<bool>> {
    let v = agent.velocity.as_ref()?;
    // fast[k]: the steps before k that are observed and not slow; a window holds none of them
    // when the count does not change across it.
    let mut fast = Vec::with_capacity(t.len() + 1);
    fast.push(0usize);
    for f in 0..t.len() {
        let slow = !t.valid[f] || f >= v.len() || (v[f][0] as f64).hypot(v[f][1] as f64) < still;
        fast.push(fast[f] + usize::from(!slow));
    }
    Some((0..t.len()).map(|f| t.valid[f] && fast[(f + half).min(t.len() - 1) + 1] == fast[f.saturating_sub(half)]).collect())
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
    column_still: Option<&[bool]>,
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
    let still = column_still.unwrap_or_default();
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
mod trajectory_type_tests {
    use super::*;
    use crate::scene::agents::scene_agent;
    use crate::sequence::{ObjectClass, Track};
    use crate::timebase::{Tick, TimeBase};
    use crate::util::geometry::SceneFrame;

    /// An agent of 11 + 80 steps at 0.1 s moving along `at(t)` (position, heading, speed).
    fn agent(at: impl Fn(f64) -> ([f64; 2], f64, f64), with_heading: bool) -> Agent {
        let tb = TimeBase::new(11, 80, Tick::Regular { seconds: 0.1 });
        let mut t = Track::from_fn("a", ObjectClass::Agent, 91, |k| Some(at((k as f64 - 10.0) * 0.1).0));
        if with_heading {
            t.heading = Some((0..91).map(|k| at((k as f64 - 10.0) * 0.1).1).collect());
            t.velocity = Some(
                (0..91)
                    .map(|k| {
                        let (_, h, v) = at((k as f64 - 10.0) * 0.1);
                        [v * h.cos(), v * h.sin()]
                    })
                    .collect(),
            );
        }
        scene_agent(&t, &SceneFrame::new([0.0, 0.0], 0.0), &tb, 91)
    }

    /// Still by the velocity column at a step: slow at every observed step of the ±half window
    /// (hand-checked: fast at steps 20 and 60, step 40 unobserved).
    #[test]
    fn column_still_steps_are_the_windows_slow_throughout() {
        let mut a = agent(|t| ([0.1 * t, 0.0], 0.0, 0.1), true);
        let v = a.velocity.as_mut().unwrap();
        v[20] = [3.0, 0.0];
        v[60] = [0.0, -2.0];
        v[40] = [9.0, 0.0];
        let mut t = Trajectory::unobserved(11, 91);
        t.valid.fill(true);
        t.valid[40] = false;
        let still = column_still_steps(&a, &t, 5, 0.5).unwrap();
        let expected: Vec<bool> = (0..91).map(|f| f != 40 && !(15..=25).contains(&f) && !(55..=65).contains(&f)).collect();
        assert_eq!(still, expected);
        a.velocity = None;
        assert_eq!(column_still_steps(&a, &t, 5, 0.5), None);
    }

    #[test]
    fn the_bucket_reads_the_motion_from_t0_to_the_last_observed_step() {
        // 10 m/s along x: 80 m ahead, no turn.
        assert_eq!(trajectory_type_of(&agent(|t| ([10.0 * t, 0.0], 0.0, 10.0), true)), Some(TrajectoryType::Straight));
        // A quarter circle to the left at 10 m/s, radius 40 m (2π·40/4 = 62.8 m in 6.3 s, then
        // on north): heading +90°, 40 m to the left.
        let left = |t: f64| {
            let (r, w) = (40.0, 10.0 / 40.0);
            let a = (w * t.max(0.0)).min(std::f64::consts::FRAC_PI_2);
            let rest = (t - std::f64::consts::FRAC_PI_2 / w).max(0.0) * 10.0;
            let p = if t < 0.0 { [10.0 * t, 0.0] } else { [r * a.sin(), r * (1.0 - a.cos()) + rest] };
            (p, a, 10.0)
        };
        assert_eq!(trajectory_type_of(&agent(left, true)), Some(TrajectoryType::LeftTurn));
        // Standing (1 m of drift, 0.1 m/s): stationary.
        assert_eq!(trajectory_type_of(&agent(|t| ([0.1 * t.max(0.0), 0.0], 0.0, 0.1), true)), Some(TrajectoryType::Stationary));
        // 3 m to the right over 80 m, heading unchanged: straight-right.
        let drift = |t: f64| ([10.0 * t, -3.0 * (t.max(0.0) / 8.0)], 0.0, 10.0);
        assert_eq!(trajectory_type_of(&agent(drift, true)), Some(TrajectoryType::StraightRight));
        // Without the dataset's heading and velocity (Argoverse 1): none.
        assert_eq!(trajectory_type_of(&agent(|t| ([10.0 * t, 0.0], 0.0, 10.0), false)), None);
        // No observed future step: none.
        let mut past = agent(|t| ([10.0 * t, 0.0], 0.0, 10.0), true);
        past.future_valid.iter_mut().for_each(|v| *v = false);
        assert_eq!(trajectory_type_of(&past), None);
    }
}
