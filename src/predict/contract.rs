//! The model contract (docs/reference.md §5.1), as data: one scene per call, these inputs and
//! outputs. `schemas/model.contract.json` is generated from it (`htkit schema model`).
//!
//! Shapes name their sizes: A agents, V lane vectors, E edges, K modes, and the time base of
//! the shards the model is run on: `t_hst` history steps and `t_fut` future steps (Argoverse 1:
//! 20 and 30). A model that fixes a size must fix it to the shards' value.

use crate::timebase::TimeBase;

/// One tensor of the contract: name, element type, shape (symbols A, V, E, K, t_hst, t_fut)
/// and meaning.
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

/// The shape symbol of the history steps.
pub const T_HST: &str = "t_hst";
/// The shape symbol of the future steps (the predicted horizon).
pub const T_FUT: &str = "t_fut";

/// The size a shape symbol stands for in `time_base` (None: any size, such as A or K).
pub fn resolve(symbol: &str, time_base: &TimeBase) -> Option<i64> {
    match symbol {
        T_HST => Some(time_base.history_steps as i64),
        T_FUT => Some(time_base.future_steps as i64),
        s => s.parse().ok(),
    }
}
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
        shape: &["A", T_HST, "4"],
        doc: "a_t = (dx, dy, class, flag) per history step, scene frame (the scene shard's agent_features)",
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
        shape: &["A", "K", T_FUT, "2"],
        doc: "K predicted future positions per agent, the t_fut steps after t = 0, scene frame, m (absolute positions, not displacements)",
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
        "frame": "scene frame: origin = AGENT at t = 0, x-axis = AGENT heading at t = 0 (docs/reference.md §3.1)",
        "maneuver_order": MANEUVER_ORDER,
        "time_base": "t_hst and t_fut are the history and future steps of the shards' time base (manifest.json `time_base`; Argoverse 1: 20 and 30, Argoverse 2: 50 and 60); eval refuses a model whose fixed sizes differ, and one whose metadata htkit.dataset names another dataset than the shards'",
        "metadata": {"htkit.dataset": "the dataset of the shards the model was trained on (argoverse1, argoverse2); written by htkit.ht.export (python -m htkit.ht.export), optional", "htkit.time_base": "their time base as JSON, as manifest.json writes it; optional"},
        "inputs": INPUTS.iter().map(t).collect::<Vec<_>>(),
        "outputs": OUTPUTS.iter().map(t).collect::<Vec<_>>(),
    })
}
