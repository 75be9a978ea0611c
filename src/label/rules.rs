//! The rules that turn an agent's [`Measurements`] into its class: the priority rule
//! S > N > D > F > I with U for tracks too short or too broken to judge ([`classify`], each
//! [`Rule`] it can decide by), the thresholds the driver shares with it (a stop, a slow-down
//! held, too few frames), and why a rule fired or did not ([`reasons`]).

use super::kinematics::{self, Trajectory};
use super::{AgentMotion, Measurements};
use crate::config::LabelConfig;
use crate::maneuver::Maneuver;
use crate::timebase::TimeBase;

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
        let full = m.lane_change_hold >= cfg.lane_change_hold && m.lateral_shift >= cfg.lane_change_offset;
        return if full { Rule::LaneChange } else { Rule::LaneChangeAtWindowEnd };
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

/// U: fewer observed history or future steps than min_history_seconds / min_future_seconds
/// make in the time base.
pub(super) fn too_short(m: &Measurements, cfg: &LabelConfig, time_base: &TimeBase) -> bool {
    m.valid_history < time_base.steps(cfg.min_history_seconds) || m.valid_future < time_base.steps(cfg.min_future_seconds)
}

/// The nominal length of a whole sequence, s, to a tenth (AV1: 5).
fn whole_span(time_base: &TimeBase) -> f64 {
    (time_base.steps_total() as f64 * time_base.nominal_tick() * 10.0).round() / 10.0
}

/// S: a stop of at least stop_duration (to a microsecond: a stretch of ten 0.1 s frames sums to
/// 0.9999999 s).
pub(super) fn is_stop(duration: f64, cfg: &LabelConfig) -> bool {
    duration >= cfg.stop_duration - 1e-6
}

/// D, sustained: the time (frame spans) of the future frames whose robust speed is at least
/// D's drop below v0 ([`decel_threshold`]); 0 where v0 is undefined.
pub(super) fn decel_hold(m: &Measurements, me: &AgentMotion, t: &Trajectory, frames: std::ops::Range<usize>, cfg: &LabelConfig) -> f64 {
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
        let fired = decided == rule;
        let text = reason(rule, decided, m, cfg, time_base);
        out.push(format!("{} {:<11} {text}", if fired { "=>" } else { "  " }, rule.name()));
        if fired {
            break;
        }
    }
    out
}

/// What [`reasons`] says of `rule` when `decided` decided: the measurements it tests and the
/// thresholds they are tested against.
fn reason(rule: Rule, decided: Rule, m: &Measurements, cfg: &LabelConfig, time_base: &TimeBase) -> String {
    match rule {
        Rule::IdentitySwitch => format!(
            "switches onto another object in the future: {}",
            if m.identity_switch { "yes (the steps from then on dropped)" } else { "no" }
        ),
        Rule::TooShort => too_short_reason(m, cfg, time_base),
        Rule::Broken => format!("fastest cleaned step {:.1} m/s (U above {})", m.max_step_speed, cfg.broken_speed),
        Rule::StaticMoving => static_type_reason(m),
        Rule::Parked => format!("still over the whole {} s: {}", whole_span(time_base), if m.parked { "yes" } else { "no" }),
        Rule::Stop => format!("longest stop {:.2} s (S from {} s below {} m/s)", m.stop_duration, cfg.stop_duration, cfg.stop_speed),
        Rule::LaneChange => format!(
            "sideways lane held {:.2} s (from {} s), lateral shift {:.2} m (from {} m)",
            m.lane_change_hold, cfg.lane_change_hold, m.lateral_shift, cfg.lane_change_offset
        ),
        Rule::LaneChangeAtWindowEnd => format!(
            "new lane held to the window's end: {}; shift growing {:.2} m/s over the last {} s (cut short from {} m/s with {} m moved)",
            if decided == rule { "yes" } else { "no" },
            m.shift_growth_at_end,
            cfg.lane_change_hold,
            cfg.lateral_motion_speed,
            cfg.nudge_offset
        ),
        Rule::Nudge => format!(
            "shift held {} s: {:.2} m (N above {} m), heading off the lane up to {:.0}° (needs > {}°)",
            cfg.nudge_hold, m.nudge_offset, cfg.nudge_offset, m.nudge_angle, cfg.nudge_angle_deg
        ),
        Rule::Decelerate => decelerate_reason(m, cfg),
        Rule::Follow => {
            let straight = m.follow_share - m.follow_along_path_share;
            format!("leader share {straight:.2} straight ahead (F from {})", cfg.follow_min_share)
        }
        Rule::FollowAlongPath => {
            format!("leader share {:.2} with those along the lane path (F from {})", m.follow_share, cfg.follow_min_share)
        }
        Rule::Ignore => "moving, none of the above".to_string(),
    }
}

/// [`Rule::TooShort`]'s reason: the observed history and future steps against their minimums.
fn too_short_reason(m: &Measurements, cfg: &LabelConfig, time_base: &TimeBase) -> String {
    format!(
        "history {} (U below {}), future {} (U below {})",
        m.valid_history,
        time_base.steps(cfg.min_history_seconds),
        m.valid_future,
        time_base.steps(cfg.min_future_seconds)
    )
}

/// [`Rule::StaticMoving`]'s reason: whether the object type is static, and then whether its
/// track is still over the whole scenario.
fn static_type_reason(m: &Measurements) -> String {
    format!(
        "static object type: {}",
        if !m.static_type {
            "no"
        } else if m.parked {
            "yes, still over the whole scenario"
        } else {
            "yes, and not still over the whole scenario"
        }
    )
}

/// [`Rule::Decelerate`]'s reason: v0, the slowest future speed, the drop against D's and the
/// time it is held.
fn decelerate_reason(m: &Measurements, cfg: &LabelConfig) -> String {
    format!(
        "v0 {:.2} → min {:.2} m/s: drop {:.2} (D from {:.2}) held {:.2} s (from {})",
        m.speed_t0,
        m.min_future_speed,
        m.speed_t0 - m.min_future_speed,
        decel_threshold(m.speed_t0, cfg),
        m.decel_hold,
        cfg.decel_min_hold_seconds
    )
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
