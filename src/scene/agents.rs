//! Agent selection and the agent features (docs/reference.md §3.2).

use super::{Agent, FutureTrack};
use crate::sequence::{ChallengeRole, Sequence, Track, TrackCategory};
use crate::timebase::TimeBase;
use crate::util::geometry::SceneFrame;

/// Every track observed at t = 0 inside the ROI square, and every focal or scored track
/// observed at t = 0 wherever it is (Argoverse 2 scores tracks beyond 100 m: a submission must
/// forecast them), in the scene frame. The tracks the dataset asks to forecast come first, in
/// its order ([`ChallengeRole::to_predict`]: WOMD's tracks to predict), then AGENT, AV, OTHERS by
/// track id (as text); a dataset without such a list (Argoverse 1 and 2): AGENT, AV, OTHERS.
pub fn select_agents(seq: &Sequence, frame: &SceneFrame, roi_half_size: f64) -> Vec<Agent> {
    let t0 = seq.time_base.t0();
    let mut chosen: Vec<&Track> = seq
        .tracks
        .iter()
        .filter(|t| t.valid[t0])
        .filter(|t| in_roi(frame.to_scene(t.pos[t0]), roi_half_size) || matches!(t.category, TrackCategory::Focal | TrackCategory::Scored))
        .collect();
    // (false, Some(rank)) for a listed track: before every unlisted one, by its rank.
    let key = |t: &Track| {
        let rank = t.role.and_then(ChallengeRole::predict_rank);
        (rank.is_none(), rank, t.class)
    };
    chosen.sort_by(|a, b| (key(a), &a.id).cmp(&(key(b), &b.id)));
    chosen.into_iter().map(|t| scene_agent(t, frame, &seq.time_base, seq.num_frames())).collect()
}

/// Every track not observed at t = 0 but observed in the future, whose first future position
/// lies inside the ROI square ([`FutureTrack`]), by track id; none without a future (a test
/// split).
pub fn select_future_tracks(seq: &Sequence, frame: &SceneFrame, roi_half_size: f64) -> Vec<FutureTrack> {
    let (t0, hist, fut) = (seq.time_base.t0(), seq.time_base.history_steps, seq.time_base.future_steps);
    let steps = seq.num_frames().min(hist + fut);
    let mut chosen: Vec<FutureTrack> = seq
        .tracks
        .iter()
        .filter(|t| !t.valid.get(t0).copied().unwrap_or(false))
        .filter_map(|t| {
            let first = (hist..steps).find(|&f| t.valid.get(f).copied().unwrap_or(false))?;
            in_roi(frame.to_scene(t.pos[first]), roi_half_size).then(|| {
                let (future, future_valid) = future_in_frame(t, frame, &seq.time_base, seq.num_frames());
                FutureTrack { track_id: t.id.clone(), object_type: t.object_type, future, future_valid }
            })
        })
        .collect();
    chosen.sort_by(|a, b| a.track_id.cmp(&b.track_id));
    chosen
}

/// One track in the scene frame with its a_t features; the sequence has `num_frames` steps.
pub fn scene_agent(track: &Track, frame: &SceneFrame, time_base: &TimeBase, num_frames: usize) -> Agent {
    let (hist, fut) = (time_base.history_steps, time_base.future_steps);
    let class = track.class.code() as f32;
    let mut history = vec![[0f32; 2]; hist];
    let mut history_valid = vec![false; hist];
    let mut features = vec![[0f32; 4]; hist];
    let mut previous: Option<[f64; 2]> = None;
    for f in 0..hist {
        features[f][2] = class;
        if !track.valid[f] {
            continue;
        }
        let p = frame.to_scene(track.pos[f]);
        history[f] = [p[0] as f32, p[1] as f32];
        history_valid[f] = true;
        let d = previous.map_or([0.0, 0.0], |q| [p[0] - q[0], p[1] - q[1]]);
        features[f] = [d[0] as f32, d[1] as f32, class, 1.0];
        previous = Some(p);
    }
    let (future, future_valid) = future_in_frame(track, frame, time_base, num_frames);
    let position = history[hist - 1];
    // The dataset's heading and velocity at every step of the time base, in the scene frame.
    let steps = hist + fut;
    let observed = |f: usize| f < num_frames && f < track.valid.len() && track.valid[f];
    let heading = track
        .heading
        .as_ref()
        .map(|h| (0..steps).map(|f| if observed(f) { frame.heading_to_scene(h[f]) as f32 } else { 0.0 }).collect::<Vec<f32>>());
    let velocity = track.velocity.as_ref().map(|v| {
        (0..steps)
            .map(|f| {
                if !observed(f) {
                    return [0.0; 2];
                }
                let r = frame.rotate_to_scene(v[f]);
                [r[0] as f32, r[1] as f32]
            })
            .collect::<Vec<[f32; 2]>>()
    });
    let box_size = track.box_size.as_ref().map(|b| (0..steps).map(|f| if observed(f) { b[f] } else { [0.0; 2] }).collect());
    Agent {
        role: track.role,
        box_size,
        track_id: track.id.clone(),
        class: track.class,
        object_type: track.object_type,
        category: track.category,
        history,
        history_valid,
        features,
        position,
        future,
        future_valid,
        heading,
        velocity,
    }
}

/// A scene-frame point inside the ROI square |x|, |y| ≤ `roi_half_size`.
fn in_roi(p: [f64; 2], roi_half_size: f64) -> bool {
    p[0].abs() <= roi_half_size && p[1].abs() <= roi_half_size
}

/// A track's positions at the future steps (t_hst..t_hst + t_fut) in the scene frame, and where
/// it is observed: 0 and false where not, or past the sequence's `num_frames` (a test split).
fn future_in_frame(track: &Track, frame: &SceneFrame, time_base: &TimeBase, num_frames: usize) -> (Vec<[f32; 2]>, Vec<bool>) {
    let (hist, fut) = (time_base.history_steps, time_base.future_steps);
    let mut future = vec![[0f32; 2]; fut];
    let mut future_valid = vec![false; fut];
    for k in 0..fut {
        let f = hist + k;
        if f < num_frames && track.valid[f] {
            let p = frame.to_scene(track.pos[f]);
            future[k] = [p[0] as f32, p[1] as f32];
            future_valid[k] = true;
        }
    }
    (future, future_valid)
}

/// Recomputes a_t's Δx, Δy from history positions and validity (used by noise injection).
pub fn recompute_deltas(agent: &mut Agent) {
    let mut previous: Option<[f32; 2]> = None;
    for f in 0..agent.history.len() {
        if !agent.history_valid[f] {
            agent.features[f][0] = 0.0;
            agent.features[f][1] = 0.0;
            continue;
        }
        let p = agent.history[f];
        let d = previous.map_or([0.0, 0.0], |q| [p[0] - q[0], p[1] - q[1]]);
        agent.features[f][0] = d[0];
        agent.features[f][1] = d[1];
        previous = Some(p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sequence::ObjectClass;

    fn track(id: &str, class: ObjectClass, at: impl Fn(usize) -> Option<[f64; 2]>) -> Track {
        Track::from_fn(id, class, 50, at)
    }

    #[test]
    fn agents_are_ordered_filtered_and_featurised() {
        let seq = Sequence {
            id: "1".into(),
            city: "PIT".into(),
            timestamps: (0..50).map(|f| f as f64 * 0.1).collect(),
            tracks: vec![
                track("z", ObjectClass::Others, |f| Some([f as f64, 3.0])),
                track("far", ObjectClass::Others, |_| Some([500.0, 0.0])),
                {
                    let mut t = track("scored", ObjectClass::Others, |_| Some([500.0, 5.0]));
                    t.category = TrackCategory::Scored;
                    t
                },
                track("gone", ObjectClass::Others, |f| (f < 10).then_some([1.0, 1.0])),
                track("b", ObjectClass::Others, |f| (f % 2 == 1).then_some([f as f64, -3.0])),
                track("av", ObjectClass::Av, |_| Some([0.0, 10.0])),
                track("a", ObjectClass::Agent, |f| Some([f as f64, 0.0])),
            ],
            time_base: TimeBase::new(20, 30, crate::timebase::Tick::ByRank { nominal_seconds: 0.1 }),
            frame_track: None,
        };
        // Scene frame: origin at the AGENT's t = 0 position (19, 0), heading +x.
        let frame = SceneFrame::new([19.0, 0.0], 0.0);
        let agents = select_agents(&seq, &frame, 100.0);
        let ids: Vec<&str> = agents.iter().map(|a| a.track_id.as_str()).collect();
        assert_eq!(ids, ["a", "av", "b", "scored", "z"], "a scored track is an agent wherever it is");
        let a = &agents[0];
        assert_eq!(a.position, [0.0, 0.0]);
        assert_eq!(a.features[0], [0.0, 0.0, 0.0, 1.0], "first observed frame has Δ = 0");
        assert_eq!(a.features[5], [1.0, 0.0, 0.0, 1.0]);
        assert_eq!(a.future[0], [1.0, 0.0]);
        assert!(a.future_valid.iter().all(|&v| v));
        // "b" is seen on odd frames only: Δ spans the gap, unobserved frames are zero with flag 0.
        let b = &agents[2];
        assert_eq!(b.features[0], [0.0, 0.0, 2.0, 0.0]);
        assert_eq!(b.features[1], [0.0, 0.0, 2.0, 1.0]);
        assert_eq!(b.features[3], [2.0, 0.0, 2.0, 1.0]);
        assert_eq!(b.history[3], [3.0 - 19.0, -3.0]);
        assert!(!b.future_valid[0]);
        assert!(b.future_valid[1]);
        let mut c = b.clone();
        c.features[3] = [9.0, 9.0, 2.0, 1.0];
        recompute_deltas(&mut c);
        assert_eq!(c.features, b.features);

        // A dataset that lists the tracks to forecast (WOMD): those first, in its order, then
        // AGENT (if not listed), AV, OTHERS by id; an unlisted far track stays out.
        let mut listed = seq.clone();
        let rank = |seq: &mut Sequence, id: &str, r: u32| {
            seq.tracks.iter_mut().find(|t| t.id == id).unwrap().role =
                Some(ChallengeRole { to_predict: Some((r, 1)), ..Default::default() })
        };
        rank(&mut listed, "scored", 1);
        rank(&mut listed, "z", 0);
        rank(&mut listed, "b", 2);
        let ids: Vec<String> = select_agents(&listed, &frame, 100.0).into_iter().map(|a| a.track_id).collect();
        assert_eq!(ids, ["z", "scored", "b", "a", "av"]);

        // Tracks observed in the future but not at t = 0, first seen (after t = 0) inside the ROI:
        // "late" from frame 30 at x = 50 (scene x 31), "back" seen in the history, gone at t = 0,
        // back at frame 25; "away" first seen at x = 500 and "gone" never after t = 0 are not kept,
        // nor any agent.
        let mut seq = seq;
        seq.tracks.push(track("late", ObjectClass::Others, |f| (f >= 30).then_some([50.0 + f as f64, 1.0])));
        seq.tracks.push(track("back", ObjectClass::Others, |f| (!(10..25).contains(&f)).then_some([30.0, -2.0])));
        seq.tracks.push(track("away", ObjectClass::Others, |f| (f >= 30).then_some([500.0 - f as f64, 1.0])));
        let later = select_future_tracks(&seq, &frame, 100.0);
        let ids: Vec<&str> = later.iter().map(|t| t.track_id.as_str()).collect();
        assert_eq!(ids, ["back", "late"]);
        let late = &later[1];
        assert_eq!((late.future.len(), late.future_valid.iter().filter(|&&v| v).count()), (30, 20));
        assert!(!late.future_valid[9] && late.future_valid[10]);
        assert_eq!(late.future[10], [50.0 + 30.0 - 19.0, 1.0]);
        assert_eq!(later[0].future_valid.iter().filter(|&&v| v).count(), 25);
        // A test split (no future): none.
        let mut observed = seq.clone();
        observed.timestamps.truncate(20);
        assert!(select_future_tracks(&observed, &frame, 100.0).is_empty());
    }
}
