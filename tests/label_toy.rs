//! Maneuver labels and lane-decision ground truth on toy roads, one trajectory per class.
//!
//! The road (city frame): lane 1 (y = 0) and lane 2 (y = 3.5, its left neighbour) run from
//! x = -100 to 100 in 10 m segments, continued by lanes 3 and 4 to x = 300; lane 5 leaves
//! lane 1's end at (100, 0) and bends right (a junction). The labelled AGENT is at (0, 0) at
//! t = 0, heading +x, so the scene frame equals the city frame.

mod common;

use common::{FRAMES, ToyLane, build_toy_scene, lane, parse_toy_map};
use htkit::config::Config;
use htkit::label::{Maneuver, label_scene};
use htkit::map::LaneMap;
use htkit::scene::Scene;
use htkit::sequence::{ObjectClass, Track};

fn road() -> LaneMap {
    let straight = |id: i64, x0: f64, y: f64| lane(id, &(0..=20).map(|i| [x0 + 10.0 * i as f64, y]).collect::<Vec<_>>());
    let mut l1 = straight(1, -100.0, 0.0);
    l1.successors = vec![3, 5];
    l1.left = Some(2);
    let mut l2 = straight(2, -100.0, 3.5);
    l2.successors = vec![4];
    l2.right = Some(1);
    let mut l3 = straight(3, 100.0, 0.0);
    l3.left = Some(4);
    let mut l4 = straight(4, 100.0, 3.5);
    l4.right = Some(3);
    let mut l5: ToyLane = lane(5, &[[100.0, 0.0], [108.0, -2.0], [114.0, -8.0], [116.0, -16.0], [116.0, -60.0]]);
    l5.turn = "RIGHT";
    parse_toy_map("road.xml", &[l1, l2, l3, l4, l5])
}

fn times_regular() -> Vec<f64> {
    (0..FRAMES).map(|f| 100.0 + 0.1 * f as f64).collect()
}

fn track(id: &str, class: ObjectClass, at: impl Fn(usize) -> Option<[f64; 2]>) -> Track {
    Track::from_fn(id, class, FRAMES, at)
}

/// Time of frame f relative to t = 0 for the given timestamps.
fn rel(times: &[f64], f: usize) -> f64 {
    times[f] - times[19]
}

fn scene(tracks: Vec<Track>, times: Vec<f64>) -> Scene {
    build_toy_scene(&road(), tracks, times)
}

fn labels(s: &Scene) -> Vec<Maneuver> {
    label_scene(s, &Config::default().label).iter().map(|l| l.maneuver).collect()
}

/// A track observed at every step at `at(t)` (x, y as a function of the time from t = 0).
fn along(id: &str, class: ObjectClass, times: &[f64], at: impl Fn(f64) -> [f64; 2]) -> Track {
    let t: Vec<f64> = (0..FRAMES).map(|f| rel(times, f)).collect();
    track(id, class, move |f| Some(at(t[f])))
}

/// The AGENT at 10 m/s along lane 1 until t = 0, then `future(t)` (x, y as a function of time).
fn agent(times: &[f64], future: impl Fn(f64) -> [f64; 2]) -> Track {
    let t: Vec<f64> = (0..FRAMES).map(|f| rel(times, f)).collect();
    track("agent", ObjectClass::Agent, move |f| Some(if f <= 19 { [10.0 * t[f], 0.0] } else { future(t[f]) }))
}

#[test]
fn cruising_alone_is_ignore() {
    let times = times_regular();
    let s = scene(vec![agent(&times, |t| [10.0 * t, 0.0])], times);
    assert_eq!(labels(&s), [Maneuver::Ignore]);
}

#[test]
fn parked_is_stop() {
    let times = times_regular();
    let parked = track("agent", ObjectClass::Agent, |_| Some([0.0, 0.0]));
    let s = scene(vec![parked], times);
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Stop);
    assert!((l[0].measured.stop_duration - 3.0).abs() < 1e-6, "{}", l[0].measured.stop_duration);
}

#[test]
fn braking_to_a_stop_behind_a_leader_is_stop_not_follow() {
    let times = times_regular();
    // Decelerates at 5 m/s² to a stop after 2 s (10 m), then stands for 1 s.
    let me = agent(&times, |t| if t < 2.0 { [10.0 * t - 2.5 * t * t, 0.0] } else { [10.0, 0.0] });
    let lead = track("lead", ObjectClass::Others, |_| Some([14.0, 0.0]));
    let s = scene(vec![me, lead], times);
    assert_eq!(labels(&s)[0], Maneuver::Stop);
}

#[test]
fn slowing_down_is_decelerate() {
    let times = times_regular();
    // 10 m/s to 6 m/s over 2 s (-2 m/s²), then steady: a drop of 4 m/s > max(1.5, 2).
    let me = agent(&times, |t| if t < 2.0 { [10.0 * t - t * t, 0.0] } else { [16.0 + 6.0 * (t - 2.0), 0.0] });
    let s = scene(vec![me], times);
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Decelerate);
    // The 1 s fit at t = 0 spans the first 0.5 s of braking.
    assert!((l[0].measured.speed_t0 - 10.0).abs() < 0.3, "{}", l[0].measured.speed_t0);
    assert!((l[0].measured.min_future_speed - 6.0).abs() < 0.1);
}

#[test]
fn a_small_slowdown_is_not_decelerate() {
    let times = times_regular();
    // 10 → 9 m/s: a drop of 1 m/s < 1.5.
    let me = agent(&times, |t| if t < 1.0 { [10.0 * t - 0.5 * t * t, 0.0] } else { [9.5 + 9.0 * (t - 1.0), 0.0] });
    assert_eq!(labels(&scene(vec![me], times)), [Maneuver::Ignore]);
}

#[test]
fn behind_a_leader_is_follow() {
    let times = times_regular();
    let me = agent(&times, |t| [10.0 * t, 0.0]);
    let t: Vec<f64> = (0..FRAMES).map(|f| rel(&times, f)).collect();
    let lead = track("lead", ObjectClass::Others, move |f| Some([15.0 + 10.0 * t[f], 0.0]));
    // Same speed in the neighbouring lane: not a leader.
    let beside = track("side", ObjectClass::Others, {
        let t = (0..FRAMES).map(|f| rel(&times, f)).collect::<Vec<_>>();
        move |f| Some([8.0 + 10.0 * t[f], 3.5])
    });
    let s = scene(vec![me, lead, beside], times);
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Follow);
    assert_eq!(l[0].measured.follow_share, 1.0);
    let (who, gap) = l[0].measured.leader.clone().unwrap();
    assert_eq!(who, "lead");
    assert!((gap - 15.0).abs() < 1e-3);
    // The leader itself has nobody ahead.
    assert_eq!(l[1].maneuver, Maneuver::Ignore);
}

#[test]
fn changing_lane_is_nudge_even_while_slowing() {
    let times = times_regular();
    // Moves to the left lane over 2 s while slowing from 10 to 6 m/s.
    let me = agent(&times, |t| {
        let y = if t < 2.0 { 3.5 * (t / 2.0) } else { 3.5 };
        let x = if t < 2.0 { 10.0 * t - t * t } else { 16.0 + 6.0 * (t - 2.0) };
        [x, y]
    });
    let s = scene(vec![me], times);
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Nudge, "{:?}", l[0].measured);
    assert!(l[0].measured.lane_change);
    assert_eq!(l[0].measured.lane_sequence, [1, 2]);
}

#[test]
fn turning_at_a_junction_is_not_a_lane_change() {
    let times = times_regular();
    // Drives straight to x = 100 then follows lane 5; t = 0 at x = 0 means the turn starts
    // after 10 s, so shift: the AGENT is at x = 80 at t = 0.
    let me = track("agent", ObjectClass::Agent, {
        let t: Vec<f64> = (0..FRAMES).map(|f| rel(&times, f)).collect();
        move |f| {
            let s = 80.0 + 10.0 * t[f];
            Some(if s <= 100.0 { [s, 0.0] } else { along_lane5(s - 100.0) })
        }
    });
    let s = scene(vec![me], times);
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].measured.lane_sequence, [1, 5]);
    assert!(!l[0].measured.lane_change);
    assert_eq!(l[0].maneuver, Maneuver::Ignore, "{:?}", l[0].measured);
}

/// The point `d` metres along lane 5's centerline.
fn along_lane5(mut d: f64) -> [f64; 2] {
    let pts: [[f64; 2]; 5] = [[100.0, 0.0], [108.0, -2.0], [114.0, -8.0], [116.0, -16.0], [116.0, -60.0]];
    for w in pts.windows(2) {
        let len = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if d <= len {
            let r = d / len;
            return [w[0][0] + r * (w[1][0] - w[0][0]), w[0][1] + r * (w[1][1] - w[0][1])];
        }
        d -= len;
    }
    pts[4]
}

#[test]
fn speeds_come_from_real_timestamps() {
    // The AGENT keeps moving 1 m per frame, but the future ticks stretch from 0.1 s to 0.25 s:
    // its real speed drops from 10 to 4 m/s (D). Counting frames would say constant speed (I).
    let mut times = vec![100.0];
    for f in 1..FRAMES {
        times.push(times[f - 1] + if f <= 22 { 0.1 } else { 0.25 });
    }
    let me = track("agent", ObjectClass::Agent, |f| Some([f as f64 - 19.0, 0.0]));
    let s = scene(vec![me], times);
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Decelerate, "{:?}", l[0].measured);
    assert!((l[0].measured.min_future_speed - 4.0).abs() < 1e-6);
}

#[test]
fn short_tracks_are_unknown() {
    let times = times_regular();
    let me = agent(&times, |t| [10.0 * t, 0.0]);
    // Seen from frame 15 only: 5 history frames.
    let late = track("late", ObjectClass::Others, |f| (f >= 15).then_some([-20.0 + f as f64, 3.5]));
    // Leaves after 10 future frames.
    let gone = track("gone", ObjectClass::Others, |f| (f < 30).then_some([-40.0 + f as f64, 3.5]));
    let s = scene(vec![me, late, gone], times);
    let l: Vec<(String, Maneuver)> = label_scene(&s, &Config::default().label).into_iter().map(|l| (l.track_id, l.maneuver)).collect();
    assert_eq!(l[1], ("gone".to_string(), Maneuver::Unknown));
    assert_eq!(l[2], ("late".to_string(), Maneuver::Unknown));
}

#[test]
fn lane_decision_straight_along_one_lane() {
    let times = times_regular();
    let me = agent(&times, |t| [10.0 * t, 0.0]);
    let s = scene(vec![me], times);
    let l = label_scene(&s, &Config::default().label);
    // Future positions x = 1 .. 30 on y = 0: the lane-1 segments [-10, 0] (1 m from x = 1),
    // [0, 10], [10, 20], [20, 30] and [30, 40] (x = 30 is on its start), nothing of lane 2.
    let got: Vec<(i64, u32)> =
        l[0].lane_positive.iter().map(|&v| (s.vectors[v as usize].lane_id, s.vectors[v as usize].index_in_lane)).collect();
    assert_eq!(got, [(1, 9), (1, 10), (1, 11), (1, 12), (1, 13)]);
}

#[test]
fn a_cruising_car_with_three_repeated_positions_is_ignore_not_decelerate() {
    let times = times_regular();
    let t: Vec<f64> = (0..FRAMES).map(|f| rel(&times, f)).collect();
    // 10 m/s; frames 30..32 repeat frame 29 (a frozen tracker), then a catch-up spike.
    let me = track("agent", ObjectClass::Agent, move |f| Some([10.0 * t[if (30..33).contains(&f) { 29 } else { f }], 0.0]));
    let l = label_scene(&scene(vec![me], times), &Config::default().label);
    assert_eq!(l[0].measured.cleaned_repeated, 3);
    assert_eq!(l[0].maneuver, Maneuver::Ignore, "{:?}", l[0].measured);
}

#[test]
fn a_two_metre_jump_at_t0_is_ignore_not_decelerate() {
    let times = times_regular();
    let t: Vec<f64> = (0..FRAMES).map(|f| rel(&times, f)).collect();
    // 10 m/s; at t = 0 the position jumps 2 m ahead, inflating the raw start speed.
    let me = track("agent", ObjectClass::Agent, move |f| Some([10.0 * t[f] + if f == 19 { 2.0 } else { 0.0 }, 0.0]));
    let l = label_scene(&scene(vec![me], times), &Config::default().label);
    assert_eq!(l[0].measured.cleaned_jumps, 1);
    assert!((l[0].measured.speed_t0 - 10.0).abs() < 0.01, "{}", l[0].measured.speed_t0);
    assert_eq!(l[0].maneuver, Maneuver::Ignore, "{:?}", l[0].measured);
}

#[test]
fn a_parked_car_with_jitter_is_parked_stop() {
    let times = times_regular();
    let me = agent(&times, |t| [10.0 * t, 0.0]);
    // Beside lane 2, 0.4 m of jitter about (30, 5) for all 5 s.
    let parked = track("parked", ObjectClass::Others, |f| {
        Some([30.0 + 0.4 * ((f * 7) % 5) as f64 / 4.0 - 0.2, 5.0 + 0.4 * ((f * 3) % 4) as f64 / 3.0 - 0.2])
    });
    let l = label_scene(&scene(vec![me, parked], times), &Config::default().label);
    assert_eq!((l[1].maneuver, l[1].rule.name(), l[1].parked()), (Maneuver::Stop, "parked", true), "{:?}", l[1].measured);
}

#[test]
fn two_detections_alternating_two_metres_apart_are_stop() {
    let times = times_regular();
    let me = agent(&times, |t| [10.0 * t, 0.0]);
    let ghost = track("ghost", ObjectClass::Others, |f| Some([if f % 2 == 0 { 40.0 } else { 42.0 }, 6.0]));
    let l = label_scene(&scene(vec![me, ghost], times), &Config::default().label);
    assert_eq!(l[1].maneuver, Maneuver::Stop, "{:?}", l[1].measured);
}

#[test]
fn a_nudge_around_something_is_nudge() {
    let times = times_regular();
    // At 5 m/s, swerves 1.3 m left over 1 s (heading off the lane by ~15°), holds 1 s.
    let t: Vec<f64> = (0..FRAMES).map(|f| rel(&times, f)).collect();
    let me = track("agent", ObjectClass::Agent, move |f| {
        let t = t[f];
        let y = if t < 0.5 {
            0.0
        } else if t < 1.5 {
            1.3 * (t - 0.5)
        } else {
            1.3
        };
        Some([5.0 * t, y])
    });
    let l = label_scene(&scene(vec![me], times), &Config::default().label);
    let m = &l[0].measured;
    assert!(!m.lane_change && m.nudge_offset > 1.0 && m.nudge_angle > 10.0, "{m:?}");
    assert_eq!((l[0].maneuver, l[0].rule.name()), (Maneuver::Nudge, "nudge"));
}

#[test]
fn driving_straight_between_two_lanes_is_not_a_lane_change() {
    let times = times_regular();
    // Straight along y = 1.75, half way between lanes 1 and 2, with ±0.1 m of noise: the
    // nearest lane flips back and forth under the car.
    let t: Vec<f64> = (0..FRAMES).map(|f| rel(&times, f)).collect();
    let me = track("agent", ObjectClass::Agent, move |f| Some([10.0 * t[f], 1.75 + if f % 2 == 0 { 0.1 } else { -0.1 }]));
    let l = label_scene(&scene(vec![me], times), &Config::default().label);
    let m = &l[0].measured;
    assert!(m.lane_sequence.len() > 2, "the nearest lane flips: {:?}", m.lane_sequence);
    assert!(!m.lane_change && m.nudge_offset <= 1.0, "{m:?}");
    assert_eq!(l[0].maneuver, Maneuver::Ignore);
}

#[test]
fn a_leader_on_another_candidate_lane_is_still_followed() {
    let times = times_regular();
    let t: Vec<f64> = (0..FRAMES).map(|f| rel(&times, f)).collect();
    let t2 = t.clone();
    // Me at y = 1.6 (nearest lane 1), the leader 20 m ahead at y = 1.9 (nearest lane 2): both
    // lanes are candidates of both, so the leader is on my lane path.
    let me = track("agent", ObjectClass::Agent, move |f| Some([10.0 * t[f], 1.6]));
    let lead = track("lead", ObjectClass::Others, move |f| Some([20.0 + 10.0 * t2[f], 1.9]));
    let l = label_scene(&scene(vec![me, lead], times), &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Follow, "{:?}", l[0].measured);
    assert_eq!(l[0].measured.leader.as_ref().map(|x| x.0.as_str()), Some("lead"));
}

#[test]
fn a_queue_round_a_bend_is_follow_along_the_lane_path() {
    use htkit::label::Rule;
    let times = times_regular();
    // The AGENT reaches lane 5's bend at t = 0.5 s and drives round it at 10 m/s; its leader is
    // 15 m ahead along the same path, metres off the AGENT's heading line in the bend.
    let at = |s: f64| if s <= 100.0 { [s, 0.0] } else { along_lane5(s - 100.0) };
    let me = along("agent", ObjectClass::Agent, &times, move |t| at(95.0 + 10.0 * t));
    let lead = along("lead", ObjectClass::Others, &times, move |t| at(110.0 + 10.0 * t));
    let s = scene(vec![me, lead], times);
    let l = label_scene(&s, &Config::default().label);
    let m = &l[0].measured;
    assert_eq!(l[0].maneuver, Maneuver::Follow, "{m:?}");
    assert_eq!(l[0].rule, Rule::FollowAlongPath, "straight ahead alone it would not be F: {m:?}");
    assert!(m.follow_share > 0.9 && m.follow_along_path_share > 0.2, "{m:?}");
    assert!(m.follow_share - m.follow_along_path_share < 0.5, "{m:?}");
    let (who, gap) = m.leader.clone().unwrap();
    assert_eq!(who, "lead");
    // The gap along the path: the 15 m of lane between them (the chord is shorter).
    assert!((gap - 15.0).abs() < 0.5, "{gap}");
}

#[test]
fn following_that_changes_leader_counts_every_leader() {
    use htkit::label::Rule;
    let times = times_regular();
    let t: Vec<f64> = (0..FRAMES).map(|f| rel(&times, f)).collect();
    let me = agent(&times, |t| [10.0 * t, 0.0]);
    // One car 15 m ahead until t = 1.4 s (then its track ends), the next merging in from the
    // left lane 20 m ahead between t = 1.6 and 2.0 s: neither leads half the future, the two do.
    let first = track("first", ObjectClass::Others, {
        let t = t.clone();
        move |f| (t[f] <= 1.4).then(|| [15.0 + 10.0 * t[f], 0.0])
    });
    let next = track("next", ObjectClass::Others, move |f| {
        let y = 3.5 * (1.0 - ((t[f] - 1.6) / 0.4).clamp(0.0, 1.0));
        Some([20.0 + 10.0 * t[f], y])
    });
    let s = scene(vec![me, first, next], times);
    let l = label_scene(&s, &Config::default().label);
    let m = &l[0].measured;
    assert_eq!(l[0].rule, Rule::Follow, "{m:?}");
    assert!((0.8..0.95).contains(&m.follow_share), "{m:?}");
    // The leader reported is the one ahead longest.
    assert_eq!(m.leader.as_ref().unwrap().0, "first");
}

/// A lane change from lane 1 (y = 0) to lane 2 (y = 3.5) at 10 m/s whose lateral motion runs
/// from `start` to `start + 2` s, smooth (cosine); the AGENT crosses the lane boundary
/// (y = 1.75) at `start + 1`.
fn lane_change_from(start: f64) -> impl Fn(f64) -> [f64; 2] {
    move |t| {
        let r = ((t - start) / 2.0).clamp(0.0, 1.0);
        [10.0 * t, 3.5 * (1.0 - (std::f64::consts::PI * r).cos()) / 2.0]
    }
}

#[test]
fn a_lane_change_crossing_the_boundary_at_t0_is_a_lane_change() {
    use htkit::label::Rule;
    let times = times_regular();
    let me = along("agent", ObjectClass::Agent, &times, lane_change_from(-1.0));
    let s = scene(vec![me], times);
    let l = label_scene(&s, &Config::default().label);
    let m = &l[0].measured;
    assert_eq!(l[0].rule, Rule::LaneChange, "{m:?}");
    // Measured from where it was before the manoeuvre, lane 1's centre: the whole 3.5 m.
    assert!((m.lateral_shift - 3.5).abs() < 0.2, "{m:?}");
}

#[test]
fn a_lane_change_the_window_cuts_short_is_a_lane_change() {
    use htkit::label::Rule;
    let times = times_regular();
    // Starts moving over at t = 1.6 s, crosses the boundary at 2.6 s, 2.8 m over at t = 3 s:
    // on the new lane for 0.4 s when the window ends.
    let me = along("agent", ObjectClass::Agent, &times, lane_change_from(1.6));
    let s = scene(vec![me], times);
    let l = label_scene(&s, &Config::default().label);
    let m = &l[0].measured;
    assert_eq!(l[0].rule, Rule::LaneChangeAtWindowEnd, "{m:?}");
    assert!(m.lane_change_hold < 1.0 && m.lateral_shift > 2.0, "{m:?}");
    assert_eq!(m.lane_sequence, [1, 2]);
    // Onto the new lane only for the window's last frame or two (0.15 s): not yet a lane
    // change (a last-frame jump looks the same).
    let s = scene(vec![along("agent", ObjectClass::Agent, &times_regular(), lane_change_from(1.85))], times_regular());
    let l = label_scene(&s, &Config::default().label);
    assert_ne!(l[0].rule, Rule::LaneChangeAtWindowEnd, "{:?}", l[0].measured);
}

#[test]
fn a_one_frame_sideways_step_of_the_track_is_not_a_nudge() {
    let times = times_regular();
    // At t = 1.5 s the tracker's box steps 1.8 m to the left in one frame and stays there
    // (18 m/s sideways: no car moves so), at a slight angle while it drifts back 0.3 m.
    let me = along("agent", ObjectClass::Agent, &times, |t| [10.0 * t, if t >= 1.5 { 1.8 - 0.3 * (t - 1.5) / 1.5 } else { 0.0 }]);
    let s = scene(vec![me], times);
    let l = label_scene(&s, &Config::default().label);
    let m = &l[0].measured;
    assert_eq!(l[0].maneuver, Maneuver::Ignore, "{m:?}");
    assert!(m.nudge_offset < 0.5 && m.lateral_shift < 0.5, "{m:?}");
    // Taken for motion, the step would be a 1.5-1.8 m shift.
    let mut cfg = Config::default().label;
    cfg.lateral_jump_speed = 1000.0;
    let l = label_scene(&s, &cfg);
    assert!(l[0].measured.lateral_shift > 1.4, "{:?}", l[0].measured);
}

#[test]
fn a_lane_change_held_on_into_the_new_lanes_successor_is_a_lane_change() {
    use htkit::label::Rule;
    let times = times_regular();
    // From x = 75 at t = 0, moving over from t = 0.8 s: onto lane 2 at x = 93 (t = 1.8 s), on
    // along lane 2 into its successor lane 4 at x = 100 (t = 2.5 s) and there to the end: the
    // new lane held 1.2 s. Lane 4 is lane 2 driven on, not a lane left.
    let change = lane_change_from(0.8);
    let me = along("agent", ObjectClass::Agent, &times, |t| [75.0 + change(t)[0], change(t)[1]]);
    let s = scene(vec![me], times);
    let l = label_scene(&s, &Config::default().label);
    let m = &l[0].measured;
    assert_eq!(m.lane_sequence, [1, 2, 4], "{m:?}");
    assert!((m.lane_change_hold - 1.2).abs() < 0.11, "{m:?}");
    assert_eq!(l[0].rule, Rule::LaneChange, "{m:?}");
}

#[test]
fn a_lane_change_under_way_at_t0_whose_boundary_was_crossed_before_is_a_lane_change() {
    use htkit::label::Rule;
    let times = times_regular();
    // A slow change at 1 m/s sideways, from lane 1's centre at t = -2 s to lane 2's at 1.5 s:
    // the boundary (y = 1.75) crossed at t = -0.25 s, 1.5 m of the move still to come at t = 0.
    let drift = |t: f64| [10.0 * t, (t + 2.0).clamp(0.0, 3.5)];
    let s = scene(vec![along("agent", ObjectClass::Agent, &times, drift)], times.clone());
    let l = label_scene(&s, &Config::default().label);
    let m = &l[0].measured;
    assert_eq!(m.lane_sequence, [2], "on lane 2 from t = 0: no move in the future {m:?}");
    assert_eq!(l[0].rule, Rule::LaneChange, "{m:?}");
    // the shift counted from where the move began (lane 1's centre)
    assert!(m.lateral_shift > 3.0 && (m.lane_change_hold - 3.0).abs() < 0.11, "{m:?}");
    // The same change completed at t = 0 (settled on lane 2's centre): what it does from now
    // is drive straight along lane 2, not a lane change.
    let done = |t: f64| [10.0 * t, (t + 3.5).clamp(0.0, 3.5)];
    let s = scene(vec![along("agent", ObjectClass::Agent, &times, done)], times);
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Ignore, "{:?}", l[0].measured);
}

#[test]
fn a_leader_in_line_on_no_lane_leads_when_it_moves_the_agents_way() {
    // One lane along y = 0. The AGENT drives 0.9 m left of its centre at 8 m/s; 12 m ahead, the
    // other car drives 2.3 m left of it (1.4 m from the AGENT's line, within follow_lateral),
    // further than lane_match_distance (2 m) from any lane: matched to no lane, as a leader
    // mid-turn on a path the map does not draw. Moving the AGENT's way, it leads (F); parked
    // there, it does not.
    let one_lane = parse_toy_map("one_lane.xml", &[lane(10, &(0..=20).map(|i| [-100.0 + 10.0 * i as f64, 0.0]).collect::<Vec<_>>())]);
    let times = times_regular();
    let me = along("agent", ObjectClass::Agent, &times, |t| [8.0 * t, 0.9]);
    let ahead = along("ahead", ObjectClass::Others, &times, |t| [12.0 + 8.0 * t, 2.3]);
    let s = build_toy_scene(&one_lane, vec![me.clone(), ahead], times.clone());
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Follow, "{:?}", l[0].measured);
    assert!(l[0].measured.follow_share > 0.9, "{:?}", l[0].measured);
    // Parked at the roadside there instead (2.3 m off the lane, 12 m ahead at t = 0: in line
    // until the AGENT passes it at t = 1.5 s): matched to no lane and still, no leader.
    let parked = along("parked", ObjectClass::Others, &times, |_| [12.0, 2.3]);
    let s = build_toy_scene(&one_lane, vec![me, parked], times);
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Ignore, "{:?}", l[0].measured);
}

#[test]
fn a_lane_change_whose_t0_position_was_cleaned_away_is_still_measured() {
    use htkit::label::Rule;
    let times = times_regular();
    let t: Vec<f64> = (0..FRAMES).map(|f| rel(&times, f)).collect();
    // A lane change from lane 1 to lane 2 from t = 0.2 s over 2 s; the t = 0 position jumps 2 m
    // ahead (a tracker artefact, cleaned away). The lanes it is on do not change because of one
    // bad position: the lane at t = 0 is the one at the next kept frame, and the 3.5 m move is
    // measured (gold 92/32: the shift was 0, unmeasured, without a lane at t = 0).
    let change = lane_change_from(0.2);
    let me = track("agent", ObjectClass::Agent, move |f| {
        let p = change(t[f]);
        Some([p[0] + if f == 19 { 2.0 } else { 0.0 }, p[1]])
    });
    let l = label_scene(&scene(vec![me], times), &Config::default().label);
    let m = &l[0].measured;
    assert_eq!(m.cleaned_jumps, 1, "{m:?}");
    assert_eq!(l[0].rule, Rule::LaneChange, "{m:?}");
    assert!((m.lateral_shift - 3.5).abs() < 0.3, "{m:?}");
}

/// Lane 10 (y = 0, x = -100..0) into lane 11, a junction's straight lane (x = 0..30), into lane
/// 12 (x = 30..200) beside lane 13 (y = 3.5, its left neighbour); 11 also has a right turn, lane
/// 14, out of the junction.
fn junction_then_two_lanes() -> LaneMap {
    let straight = |id: i64, x0: f64, x1: f64, y: f64| {
        let n = ((x1 - x0) / 10.0).round() as usize;
        lane(id, &(0..=n).map(|i| [x0 + 10.0 * i as f64, y]).collect::<Vec<_>>())
    };
    let mut l10 = straight(10, -100.0, 0.0, 0.0);
    l10.successors = vec![11, 14];
    let mut l11 = straight(11, 0.0, 30.0, 0.0);
    l11.intersection = true;
    l11.successors = vec![12];
    let mut l12 = straight(12, 30.0, 200.0, 0.0);
    l12.left = Some(13);
    let mut l13 = straight(13, 30.0, 200.0, 3.5);
    l13.right = Some(12);
    let mut l14 = lane(14, &[[0.0, 0.0], [8.0, -2.0], [14.0, -8.0], [16.0, -16.0], [16.0, -60.0]]);
    l14.intersection = true;
    l14.turn = "RIGHT";
    parse_toy_map("junction.xml", &[l10, l11, l12, l13, l14])
}

#[test]
fn a_lane_change_made_leaving_a_junction_straight_counts_from_t0() {
    use htkit::label::Rule;
    // At t = 0 the AGENT is on the junction's straight lane (x = 10), 0.3 m left of its centre,
    // at 10 m/s; from t = 0.3 s it moves left at 0.75 m/s, out of the junction at t = 2 s, over
    // the boundary onto lane 13 at t = 2.23 s: 2.3 m left at t = 3 s, a 2.0 m shift from where it
    // was at t = 0. Crossing a junction straight is no turn: the reference taken on its
    // straight lane holds. Taken after the junction instead (as past a turn), mid-change, the
    // shift would be 1.35 m, under lane_change_offset (gold fresh/val_16 056118).
    let road = junction_then_two_lanes();
    let times = times_regular();
    let me = along("agent", ObjectClass::Agent, &times, |t| [10.0 + 10.0 * t, 0.3 + 0.75 * (t - 0.3).max(0.0)]);
    let s = build_toy_scene(&road, vec![me], times);
    let l = label_scene(&s, &Config::default().label);
    let m = &l[0].measured;
    assert_eq!(m.lane_sequence, [11, 12, 13], "{m:?}");
    assert_eq!(l[0].maneuver, Maneuver::Nudge, "{m:?}");
    assert_eq!(l[0].rule, Rule::LaneChangeAtWindowEnd, "{m:?}");
    assert!((m.lateral_shift - 2.0).abs() < 0.15, "{m:?}");
}

#[test]
fn a_slow_drift_the_window_cuts_short_is_a_lane_change() {
    use htkit::label::Rule;
    let times = times_regular();
    // Driving 0.9 m left of lane 1's centre, from t = 0.2 s drifting left at 0.5 m/s: over the
    // boundary (y = 1.75) at t = 1.9 s, on lane 2 for 1.1 s when the window ends, 1.4 m moved
    // and still moving. The window, not the agent, stops the shift short of
    // lane_change_offset (gold av2 60849, a slow drift across a highway lane).
    let drift = |start: f64| move |t: f64| [10.0 * t, 0.9 + 0.5 * (t - start).max(0.0)];
    let l = label_scene(&scene(vec![along("agent", ObjectClass::Agent, &times, drift(0.2))], times.clone()), &Config::default().label);
    let m = &l[0].measured;
    assert!(m.lateral_shift < 1.5 && m.lateral_shift > 1.2, "{m:?}");
    assert!(m.lane_change_hold >= 1.0, "{m:?}");
    assert!((m.shift_growth_at_end - 0.5).abs() < 0.05, "{m:?}");
    assert_eq!(l[0].rule, Rule::LaneChangeAtWindowEnd, "{m:?}");
    // The same drift begun 0.3 s later: over the boundary for 0.8 s only at the end; the hold is
    // not relaxed (a follower drifting onto the boundary: gold fresh/val_16 055742, F).
    let l = label_scene(&scene(vec![along("agent", ObjectClass::Agent, &times, drift(0.5))], times.clone()), &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Ignore, "{:?}", l[0].measured);
    // Settled 1.4 m over, on the boundary's far side, a second before the end: no longer moving
    // over, so lane_change_offset applies, and 1.4 m is not a lane change.
    let settled = |t: f64| [10.0 * t, 0.9 + 0.7 * (t - 0.0).clamp(0.0, 2.0)];
    let l = label_scene(&scene(vec![along("agent", ObjectClass::Agent, &times, settled)], times.clone()), &Config::default().label);
    let m = &l[0].measured;
    assert!(m.lateral_shift < 1.5 && m.lane_change_hold >= 1.0, "{m:?}");
    assert_eq!(l[0].maneuver, Maneuver::Ignore, "{m:?}");
}

#[test]
fn a_leader_re_identified_after_t0_is_still_followed() {
    // The AGENT at 10 m/s along lane 1; 15 m ahead a car at the same speed, tracked as "first"
    // until t = 1 s, then (the tracker's new id) as "second" to the end: "second" is not
    // observed at t = 0, so it is no agent, but the scene carries it as a future track and it
    // leads (gold fresh/val_3 136025: its leader's new id lived 0.8 s of the future only).
    let times = times_regular();
    let t: Vec<f64> = (0..FRAMES).map(|f| rel(&times, f)).collect();
    let me = along("agent", ObjectClass::Agent, &times, |t| [10.0 * t, 0.0]);
    let (t1, t2) = (t.clone(), t.clone());
    let first = track("first", ObjectClass::Others, move |f| (t1[f] <= 1.0).then_some([15.0 + 10.0 * t1[f], 0.0]));
    let second = track("second", ObjectClass::Others, move |f| (t2[f] > 1.05).then_some([15.0 + 10.0 * t2[f], 0.0]));
    let s = scene(vec![me.clone(), first.clone(), second], times.clone());
    assert_eq!(s.agents.len(), 2);
    assert_eq!(s.future_tracks.iter().map(|t| t.track_id.as_str()).collect::<Vec<_>>(), ["second"]);
    let l = label_scene(&s, &Config::default().label);
    let m = &l[0].measured;
    assert_eq!(l[0].maneuver, Maneuver::Follow, "{m:?}");
    assert!(m.follow_share > 0.9, "{m:?}");
    assert_eq!(m.leader.as_ref().map(|l| l.0.as_str()), Some("second"), "{m:?}");
    // Without the new id, the leader is there a third of the future: not F.
    let s = scene(vec![me, first], times);
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Ignore, "{:?}", l[0].measured);
    assert_eq!(l.len(), 2, "future tracks are not labelled");
}

#[test]
fn a_car_on_a_sibling_turn_lane_is_no_leader_along_the_path() {
    // Two left-turn lanes round one centre: lane 20 (radius 25 m) and lane 21 (22.4 m), 2.6 m
    // apart. The AGENT turns on lane 20, 0.5 m to its inside (2.1 m from lane 21: not one of its
    // lanes); another car turns on lane 21, 0.7 m to its outside, 10 m ahead: 1.9 m from lane 20,
    // so within lane_match_distance of the AGENT's lane, but on its own. Off the AGENT's heading
    // line (3.7 m aside), only the lane graph could make it a leader, and its lane is another
    // path: not F (gold fresh/val_15365 045132, a left turn beside the AV on the inner lane). On
    // the AGENT's own lane it leads along the path (F).
    let arc = |id: i64, r: f64| {
        let mut l = lane(
            id,
            &(0..=40).map(|k| (k as f64) * std::f64::consts::PI / 40.0).map(|p| [r * p.sin(), 25.0 - r * p.cos()]).collect::<Vec<_>>(),
        );
        l.turn = "LEFT";
        l.intersection = true;
        l
    };
    let road = parse_toy_map("siblings.xml", &[arc(20, 25.0), arc(21, 22.4)]);
    let times = times_regular();
    let on_circle = |r: f64, lead: f64| {
        move |t: f64| {
            let p = 0.1 + lead + 8.0 / 24.5 * (t + 1.9);
            [r * p.sin(), 25.0 - r * p.cos()]
        }
    };
    let me = along("agent", ObjectClass::Agent, &times, on_circle(24.5, 0.0));
    let beside = along("beside", ObjectClass::Others, &times, on_circle(23.1, 0.45));
    let s = build_toy_scene(&road, vec![me.clone(), beside], times.clone());
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].measured.lane_sequence, [20], "{:?}", l[0].measured);
    assert_eq!(l[0].maneuver, Maneuver::Ignore, "{:?}", l[0].measured);
    // The same car on lane 20, 0.2 m to its outside: a leader along the path.
    let ahead = along("ahead", ObjectClass::Others, &times, on_circle(25.2, 0.45));
    let s = build_toy_scene(&road, vec![me, ahead], times);
    let l = label_scene(&s, &Config::default().label);
    assert_eq!(l[0].maneuver, Maneuver::Follow, "{:?}", l[0].measured);
}
