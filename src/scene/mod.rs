//! The scene of SPEC §3: one sequence in its own frame, with agents, lane vectors and the
//! lane-graph relations. [`build_scene`] is a pure function of a sequence, its city map and
//! the configuration.

pub mod adjacency;
pub mod agents;
pub mod frame;
pub mod lanes;

use crate::config::{AdjacencyConfig, SceneConfig};
use crate::map::{CityMap, TurnDirection};
use crate::rejection::{RejectKind, Rejection};
use crate::sequence::{FUT, HIST, ObjectClass, Sequence};
use crate::util::geometry::SceneFrame;

pub use adjacency::{RELATION_NAMES, Relations};
pub use frame::HeadingSource;

/// One agent in the scene frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    pub track_id: String,
    pub class: ObjectClass,
    /// History positions, frames 0..19 (0 where not observed).
    pub history: [[f32; 2]; HIST],
    pub history_valid: [bool; HIST],
    /// a_t = (Δx, Δy, class code, flag): Δ from the previous observed frame, 0 for the first.
    pub features: [[f32; 4]; HIST],
    /// Position at t = 0 (frame 19).
    pub position: [f32; 2],
    /// Future positions, frames 20..49 (0 where not observed).
    pub future: [[f32; 2]; FUT],
    pub future_valid: [bool; FUT],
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
    /// Frame timestamps relative to t = 0, seconds; 20 (test split) to 50 entries.
    pub timestamps: Vec<f64>,
    /// AGENT first, AV second, then OTHERS by track id.
    pub agents: Vec<Agent>,
    /// Lanes by lane id, vectors in driving order.
    pub vectors: Vec<LaneVector>,
    pub relations: Relations,
}

impl Scene {
    pub fn has_future(&self) -> bool {
        self.timestamps.len() == HIST + FUT
    }
}

/// Builds the scene of one sequence.
pub fn build_scene(
    seq: &Sequence,
    split: &str,
    map: &CityMap,
    scene_cfg: &SceneConfig,
    adj_cfg: &AdjacencyConfig,
    input: &str,
) -> Result<Scene, Rejection> {
    let agent = seq.agent().ok_or_else(|| Rejection::new(input, RejectKind::NoAgent, "no AGENT track"))?;
    let (theta, heading_source) = frame::agent_heading(agent, map, scene_cfg);
    let frame = SceneFrame::new(agent.pos[crate::sequence::T0], theta);
    let agents = agents::select_agents(seq, &frame, scene_cfg.roi_half_size);
    let lanes = lanes::lanes_in_roi(map, &frame, scene_cfg.roi_half_size);
    let vectors = lanes::lane_vectors(map, &lanes, &frame);
    let relations = adjacency::relations(map, &lanes, &vectors, adj_cfg);
    let t0 = seq.timestamps[crate::sequence::T0];
    Ok(Scene {
        scene_id: format!("{split}/{}", seq.id),
        split: split.to_string(),
        sequence_id: seq.id.clone(),
        city: seq.city.clone(),
        frame,
        heading_source,
        timestamps: seq.timestamps.iter().map(|t| t - t0).collect(),
        agents,
        vectors,
        relations,
    })
}
