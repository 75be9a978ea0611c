//! The model contract of SPEC §5, as data: one scene per call, these inputs and outputs.
//! `schemas/model.contract.json` is generated from it (`htkit schema model`).

/// One tensor of the contract: name, element type, shape (symbols A, V, E, K) and meaning.
pub struct TensorSpec {
    pub name: &'static str,
    pub dtype: &'static str,
    pub shape: &'static [&'static str],
    pub doc: &'static str,
}

pub const AGENT_FEATURES: &str = "agent_features";
pub const AGENT_POSITIONS: &str = "agent_positions";
pub const LANE_FEATURES: &str = "lane_features";
pub const LANE_POSITIONS: &str = "lane_positions";
pub const TRAJECTORIES: &str = "trajectories";
pub const PROBABILITIES: &str = "probabilities";
pub const MANEUVER_PROBABILITIES: &str = "maneuver_probabilities";
pub const LANE_PROBABILITIES: &str = "lane_probabilities";

/// Steps of a predicted trajectory.
pub const HORIZON: usize = 30;
/// Maneuver classes, in output order.
pub const MANEUVER_ORDER: [&str; 6] = crate::maneuver::Maneuver::LETTERS;

macro_rules! edge_input {
    ($name:literal) => {
        TensorSpec {
            name: $name,
            dtype: "int64",
            shape: &["E", "2"],
            doc: "edge list (u, v) of this relation, vector indices (schemas/README.md)",
        }
    };
}

pub const INPUTS: &[TensorSpec] = &[
    TensorSpec {
        name: AGENT_FEATURES,
        dtype: "float32",
        shape: &["A", "20", "4"],
        doc: "a_t = (dx, dy, class, flag) per history frame, scene frame (the scene shard's agent_features)",
    },
    TensorSpec { name: AGENT_POSITIONS, dtype: "float32", shape: &["A", "2"], doc: "agent positions at t = 0, scene frame, m" },
    TensorSpec {
        name: LANE_FEATURES,
        dtype: "float32",
        shape: &["V", "6"],
        doc: "m_f = (dx, dy, heading, turn, traf, intersect) per lane vector",
    },
    TensorSpec { name: LANE_POSITIONS, dtype: "float32", shape: &["V", "2"], doc: "lane-vector midpoints, scene frame, m" },
    edge_input!("pre_1"),
    edge_input!("pre_2"),
    edge_input!("pre_3"),
    edge_input!("pre_4"),
    edge_input!("pre_5"),
    edge_input!("pre_6"),
    edge_input!("suc_1"),
    edge_input!("suc_2"),
    edge_input!("suc_3"),
    edge_input!("suc_4"),
    edge_input!("suc_5"),
    edge_input!("suc_6"),
    edge_input!("left"),
    edge_input!("right"),
    edge_input!("merge"),
    edge_input!("overlap"),
];

pub const OUTPUTS: &[TensorSpec] = &[
    TensorSpec {
        name: TRAJECTORIES,
        dtype: "float32",
        shape: &["A", "K", "30", "2"],
        doc: "K predicted future positions per agent, frames 20..49, scene frame, m (absolute positions, not displacements)",
    },
    TensorSpec {
        name: PROBABILITIES,
        dtype: "float32",
        shape: &["A", "K"],
        doc: "probability of each trajectory (need not sum to 1: the top 6 are renormalised)",
    },
    TensorSpec {
        name: MANEUVER_PROBABILITIES,
        dtype: "float32",
        shape: &["A", "6"],
        doc: "maneuver probabilities in the order S N D F I U",
    },
    TensorSpec {
        name: LANE_PROBABILITIES,
        dtype: "float32",
        shape: &["A", "V"],
        doc: "probability that each lane vector is a lane decision of the agent (positive at >= 0.5)",
    },
];

pub fn contract_json() -> serde_json::Value {
    let t = |s: &TensorSpec| serde_json::json!({ "name": s.name, "dtype": s.dtype, "shape": s.shape, "doc": s.doc });
    serde_json::json!({
        "contract": "htkit.model/1",
        "call": "one scene per call; A agents (AGENT first), V lane vectors, E edges per relation, K modes (any K >= 1)",
        "frame": "scene frame: origin = AGENT at t = 0, x-axis = AGENT heading at t = 0 (SPEC §3)",
        "maneuver_order": MANEUVER_ORDER,
        "horizon": HORIZON,
        "inputs": INPUTS.iter().map(t).collect::<Vec<_>>(),
        "outputs": OUTPUTS.iter().map(t).collect::<Vec<_>>(),
    })
}
