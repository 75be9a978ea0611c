//! The scene (docs/reference.md §3): one sequence in its own frame, with agents, lane vectors
//! and the lane-graph relations. [`build_scene`] is a pure function of a sequence, its lane map
//! and the configuration; the sequence's time base sets every length.

pub mod adjacency;
pub mod agents;
pub mod frame;
pub mod lanes;

use crate::config::{AdjacencyConfig, SceneConfig};
use crate::map::{LaneDetails, LaneMap, LaneType, TurnDirection};
use crate::rejection::{RejectKind, Rejection};
use crate::sequence::{ChallengeRole, ObjectClass, ObjectType, Sequence, TrackCategory};
use crate::timebase::TimeBase;
use crate::util::geometry::SceneFrame;

pub use adjacency::{RELATION_NAMES, Relations};
pub use frame::HeadingSource;

/// One agent in the scene frame. The history has `time_base.history_steps` entries (the last
/// is t = 0), the future `time_base.future_steps`.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    pub track_id: String,
    pub class: ObjectClass,
    /// What the object is (Argoverse 1: vehicle).
    pub object_type: ObjectType,
    /// The dataset's category (Argoverse 1: focal for the AGENT, unscored for the others).
    pub category: TrackCategory,
    /// History positions, steps 0..t_hst (0 where not observed).
    pub history: Vec<[f32; 2]>,
    pub history_valid: Vec<bool>,
    /// a_t = (Δx, Δy, class code, flag): Δ from the previous observed step, 0 for the first.
    pub features: Vec<[f32; 4]>,
    /// Position at t = 0 (the last history step).
    pub position: [f32; 2],
    /// Future positions, steps t_hst..t_hst + t_fut (0 where not observed).
    pub future: Vec<[f32; 2]>,
    pub future_valid: Vec<bool>,
    /// The dataset's own heading at every step (history then future, t_hst + t_fut), scene
    /// frame, rad; 0 where not observed. None where the dataset has none (Argoverse 1).
    pub heading: Option<Vec<f32>>,
    /// The dataset's own velocity at every step (t_hst + t_fut), scene frame, m/s; 0 where not
    /// observed. None where the dataset has none (Argoverse 1).
    pub velocity: Option<Vec<[f32; 2]>>,
    /// What the dataset's challenge lists say of the track (WOMD); None elsewhere.
    pub role: Option<ChallengeRole>,
    /// The box [length, width] at every step (t_hst + t_fut), m; 0 where not observed. None
    /// where the dataset has none (Argoverse 1 and 2).
    pub box_size: Option<Vec<[f32; 2]>>,
}

/// A track the dataset observes in the future but not at t = 0, inside the ROI square where it is
/// first seen after t = 0: not an agent (no state at t = 0, no model input), kept for the
/// labels: it can be the car ahead (a tracker re-identifying the leader mid-future, a car
/// pulling in ahead). Future positions in the scene frame, steps t_hst..t_hst + t_fut (0 where
/// not observed).
#[derive(Debug, Clone, PartialEq)]
pub struct FutureTrack {
    pub track_id: String,
    pub object_type: ObjectType,
    pub future: Vec<[f32; 2]>,
    pub future_valid: Vec<bool>,
}

impl FutureTrack {
    /// The track as an OTHERS agent of its object type never observed in the history (no
    /// position at t = 0: zeros), for what reads agents' motion (the labels' leader search, the
    /// pictures).
    pub fn as_agent(&self, time_base: &TimeBase) -> Agent {
        let hist = time_base.history_steps;
        Agent {
            track_id: self.track_id.clone(),
            class: ObjectClass::Others,
            object_type: self.object_type,
            category: TrackCategory::Unscored,
            history: vec![[0.0; 2]; hist],
            history_valid: vec![false; hist],
            features: vec![[0.0; 4]; hist],
            position: [0.0; 2],
            future: self.future.clone(),
            future_valid: self.future_valid.clone(),
            heading: None,
            velocity: None,
            role: None,
            box_size: None,
        }
    }
}

/// One lane vector: the segment between two consecutive centerline waypoints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneVector {
    pub lane_id: i64,
    pub index_in_lane: u32,
    /// Midpoint in the scene frame.
    pub position: [f32; 2],
    pub delta: [f32; 2],
    pub heading: f32,
    pub turn: TurnDirection,
    pub traffic_control: bool,
    pub intersection: bool,
    /// Who the lane is for (Argoverse 1: vehicle).
    pub lane_type: LaneType,
}

impl LaneVector {
    /// The paper's m_f = (Δx, Δy, heading, turn, traf, intersect).
    pub fn features(&self) -> [f32; 6] {
        [self.delta[0], self.delta[1], self.heading, self.turn.feature(), self.traffic_control as u8 as f32, self.intersection as u8 as f32]
    }

    /// Segment endpoints in the scene frame.
    pub fn endpoints(&self) -> ([f64; 2], [f64; 2]) {
        let (mx, my) = (self.position[0] as f64, self.position[1] as f64);
        let (hx, hy) = (self.delta[0] as f64 / 2.0, self.delta[1] as f64 / 2.0);
        ([mx - hx, my - hy], [mx + hx, my + hy])
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// `<split>/<sequence_id>`.
    pub scene_id: String,
    pub split: String,
    pub sequence_id: String,
    pub city: String,
    pub frame: SceneFrame,
    pub heading_source: HeadingSource,
    /// Step timestamps relative to t = 0, seconds: t_hst (a test split: no future) to
    /// t_hst + t_fut entries.
    pub timestamps: Vec<f64>,
    /// Steps of history and future and the tick, as the dataset reader set them.
    pub time_base: TimeBase,
    /// AGENT first, AV second, then OTHERS by track id.
    pub agents: Vec<Agent>,
    /// The tracks observed in the future but not at t = 0 ([`FutureTrack`]), by track id.
    pub future_tracks: Vec<FutureTrack>,
    /// Lanes by lane id, vectors in driving order.
    pub vectors: Vec<LaneVector>,
    /// What the dataset tells of each vector's lane beyond m_f (WOMD: road class, speed limit,
    /// signal state per history step), one per vector; None where it tells nothing more
    /// (Argoverse 1 and 2).
    pub lane_details: Option<Vec<LaneDetails>>,
    pub relations: Relations,
}

impl Scene {
    pub fn has_future(&self) -> bool {
        self.timestamps.len() == self.time_base.steps_total()
    }
}

/// Builds the scene of one sequence.
pub fn build_scene(
    seq: &Sequence,
    split: &str,
    map: &LaneMap,
    scene_cfg: &SceneConfig,
    adj_cfg: &AdjacencyConfig,
    input: &str,
) -> Result<Scene, Rejection> {
    let agent = seq.agent().ok_or_else(|| Rejection::new(input, RejectKind::NoTarget, "no AGENT track"))?;
    let t0 = seq.time_base.t0();
    // The AGENT's frame (its reader checked it at t = 0), or the track the sequence names.
    let anchor = match seq.frame_track {
        None => agent,
        Some(i) => seq.tracks.get(i).filter(|t| t.valid.get(t0) == Some(&true)).ok_or_else(|| {
            Rejection::new(input, RejectKind::NoTarget, format!("track {i}, the scene frame's, is not observed at t = 0"))
        })?,
    };
    let (theta, heading_source) = frame::agent_heading(anchor, t0, map, scene_cfg);
    let frame = SceneFrame::new(anchor.pos[t0], theta);
    let agents = agents::select_agents(seq, &frame, scene_cfg.roi_half_size);
    let future_tracks = agents::select_future_tracks(seq, &frame, scene_cfg.roi_half_size);
    let lanes = lanes::lanes_in_roi(map, &frame, scene_cfg.roi_half_size);
    let vectors = lanes::lane_vectors(map, &lanes, &frame);
    let lane_details = lanes::lane_details(map, &lanes);
    let relations = adjacency::relations(map, &lanes, &vectors, adj_cfg);
    let t0_time = seq.timestamps[t0];
    Ok(Scene {
        scene_id: format!("{split}/{}", seq.id),
        split: split.to_string(),
        sequence_id: seq.id.clone(),
        city: seq.city.clone(),
        frame,
        heading_source,
        timestamps: seq.timestamps.iter().map(|t| t - t0_time).collect(),
        time_base: seq.time_base,
        agents,
        future_tracks,
        vectors,
        lane_details,
        relations,
    })
}
