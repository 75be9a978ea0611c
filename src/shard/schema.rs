//! Shard schemas as data: one table of column specs per shard kind, from which the Arrow
//! schema, the machine-readable `schemas/*.schema.json` and the checks are all derived.

use arrow_schema::{DataType, Field, Schema};
use std::sync::Arc;

/// Version of the scene shard layout, stored in each file's metadata.
pub const SCENE_SCHEMA_VERSION: &str = "htkit.scene/3";

/// One column: name, Arrow type, logical shape and meaning.
pub struct ColumnSpec {
    pub name: &'static str,
    pub dtype: fn() -> DataType,
    pub shape: &'static str,
    pub doc: &'static str,
}

pub fn list(dt: DataType) -> DataType {
    DataType::List(Arc::new(Field::new("item", dt, false)))
}

fn utf8() -> DataType {
    DataType::Utf8
}
fn f64_() -> DataType {
    DataType::Float64
}
fn bool_() -> DataType {
    DataType::Boolean
}
fn list_f64() -> DataType {
    list(DataType::Float64)
}
fn list_utf8() -> DataType {
    list(DataType::Utf8)
}
fn list_i8() -> DataType {
    list(DataType::Int8)
}
fn list_i32() -> DataType {
    list(DataType::Int32)
}
fn list_i64() -> DataType {
    list(DataType::Int64)
}
fn list2_f32() -> DataType {
    list(list(DataType::Float32))
}
fn list2_bool() -> DataType {
    list(list(DataType::Boolean))
}
fn list3_f32() -> DataType {
    list(list(list(DataType::Float32)))
}
pub fn edge_list() -> DataType {
    list(DataType::Int32)
}

macro_rules! edge_col {
    ($name:literal, $doc:literal) => {
        ColumnSpec { name: $name, dtype: edge_list, shape: "[2E]", doc: $doc }
    };
}

/// The scene shard: one row per sequence (docs/reference.md §3). A = agents, V = lane vectors,
/// E = edges; t_hst and t_fut are the history and future steps of the time base in the
/// manifest and the file metadata (Argoverse 1: 20 and 30).
pub const SCENE_COLUMNS: &[ColumnSpec] = &[
    ColumnSpec { name: "scene_id", dtype: utf8, shape: "", doc: "`<split>/<sequence_id>`, unique across splits" },
    ColumnSpec { name: "split", dtype: utf8, shape: "", doc: "split name (train, val, test_obs, or the input directory's name)" },
    ColumnSpec { name: "sequence_id", dtype: utf8, shape: "", doc: "the sequence id within its split (Argoverse 1: the file stem)" },
    ColumnSpec { name: "city", dtype: utf8, shape: "", doc: "city name (Argoverse 1: PIT or MIA)" },
    ColumnSpec { name: "origin_x", dtype: f64_, shape: "", doc: "scene origin (AGENT at t = 0; WOMD: the SDC), city frame, m" },
    ColumnSpec { name: "origin_y", dtype: f64_, shape: "", doc: "scene origin (AGENT at t = 0; WOMD: the SDC), city frame, m" },
    ColumnSpec {
        name: "theta",
        dtype: f64_,
        shape: "",
        doc: "scene x-axis heading in the city frame, rad (city = R(theta)·scene + origin)",
    },
    ColumnSpec { name: "heading_source", dtype: utf8, shape: "", doc: "displacement | lane | city_axis: where theta came from" },
    ColumnSpec {
        name: "timestamps",
        dtype: list_f64,
        shape: "[T]",
        doc: "step times relative to t = 0 (step t_hst - 1), s; T = t_hst + t_fut, or t_hst in a test split",
    },
    ColumnSpec { name: "has_future", dtype: bool_, shape: "", doc: "all t_hst + t_fut steps present" },
    ColumnSpec {
        name: "agent_track_id",
        dtype: list_utf8,
        shape: "[A]",
        doc: "the track id of the dataset; AGENT first, AV second, OTHERS by track id (WOMD: the tracks to predict first, in the file's order, then the SDC, then the others by track id)",
    },
    ColumnSpec { name: "agent_class", dtype: list_i8, shape: "[A]", doc: "0 AGENT, 1 AV, 2 OTHERS" },
    ColumnSpec { name: "agent_position", dtype: list2_f32, shape: "[A, 2]", doc: "position at t = 0, scene frame, m" },
    ColumnSpec {
        name: "agent_history",
        dtype: list3_f32,
        shape: "[A, t_hst, 2]",
        doc: "positions at the history steps (the last is t = 0), scene frame, m; 0 where not observed",
    },
    ColumnSpec { name: "agent_history_valid", dtype: list2_bool, shape: "[A, t_hst]", doc: "observed at the history steps" },
    ColumnSpec {
        name: "agent_features",
        dtype: list3_f32,
        shape: "[A, t_hst, 4]",
        doc: "a_t = (dx, dy, class, flag): displacement from the previous observed frame (0 for the first), class code, observed flag",
    },
    ColumnSpec {
        name: "agent_future",
        dtype: list3_f32,
        shape: "[A, t_fut, 2]",
        doc: "positions at the future steps, scene frame, m; 0 where not observed",
    },
    ColumnSpec { name: "agent_future_valid", dtype: list2_bool, shape: "[A, t_fut]", doc: "observed at the future steps" },
    ColumnSpec {
        name: "agent_object_type",
        dtype: list_utf8,
        shape: "[A]",
        doc: "vehicle, pedestrian, motorcyclist, cyclist, bus, static, background, construction, riderless_bicycle, unknown (Argoverse 1: vehicle)",
    },
    ColumnSpec {
        name: "agent_category",
        dtype: list_i8,
        shape: "[A]",
        doc: "0 fragment, 1 unscored, 2 scored, 3 focal (Argoverse 1: 3 for the AGENT, 1 for the others)",
    },
    ColumnSpec {
        name: "agent_heading",
        dtype: list2_f32,
        shape: "[A, t_hst + t_fut] or []",
        doc: "the dataset's own heading at every step, scene frame, rad; 0 where not observed; empty where the dataset has none (Argoverse 1)",
    },
    ColumnSpec {
        name: "agent_velocity",
        dtype: list3_f32,
        shape: "[A, t_hst + t_fut, 2] or []",
        doc: "the dataset's own velocity at every step, scene frame, m/s; 0 where not observed; empty where the dataset has none (Argoverse 1)",
    },
    ColumnSpec {
        name: "future_track_id",
        dtype: list_utf8,
        shape: "[L]",
        doc: "the tracks observed in the future but not at t = 0, inside the ROI where first seen after it (not agents: no model input; the labels' leaders may be one), by track id",
    },
    ColumnSpec { name: "future_track_object_type", dtype: list_utf8, shape: "[L]", doc: "as agent_object_type" },
    ColumnSpec {
        name: "future_track_positions",
        dtype: list3_f32,
        shape: "[L, t_fut, 2]",
        doc: "their positions at the future steps, scene frame, m; 0 where not observed",
    },
    ColumnSpec { name: "future_track_valid", dtype: list2_bool, shape: "[L, t_fut]", doc: "observed at the future steps" },
    ColumnSpec { name: "lane_id", dtype: list_i64, shape: "[V]", doc: "map lane id of each vector; lanes by id, vectors in driving order" },
    ColumnSpec { name: "lane_index", dtype: list_i32, shape: "[V]", doc: "index of the vector within its lane (0 = first segment)" },
    ColumnSpec { name: "vector_position", dtype: list2_f32, shape: "[V, 2]", doc: "segment midpoint, scene frame, m" },
    ColumnSpec {
        name: "vector_features",
        dtype: list2_f32,
        shape: "[V, 6]",
        doc: "m_f = (dx, dy, heading, turn, traf, intersect): segment vector (m), heading in the scene frame (rad), turn LEFT +1 / NONE 0 / RIGHT -1, has_traffic_control 0/1, is_intersection 0/1",
    },
    ColumnSpec {
        name: "vector_lane_type",
        dtype: list_i8,
        shape: "[V]",
        doc: "who the vector's lane is for: 0 VEHICLE, 1 BIKE, 2 BUS (Argoverse 1: 0)",
    },
    edge_col!("pre_1", "(u, v): v is exactly 1 step upstream of u"),
    edge_col!("pre_2", "(u, v): v is exactly 2 steps upstream of u"),
    edge_col!("pre_3", "(u, v): v is exactly 3 steps upstream of u"),
    edge_col!("pre_4", "(u, v): v is exactly 4 steps upstream of u"),
    edge_col!("pre_5", "(u, v): v is exactly 5 steps upstream of u"),
    edge_col!("pre_6", "(u, v): v is exactly 6 steps upstream of u"),
    edge_col!("suc_1", "(u, v): v is exactly 1 step downstream of u"),
    edge_col!("suc_2", "(u, v): v is exactly 2 steps downstream of u"),
    edge_col!("suc_3", "(u, v): v is exactly 3 steps downstream of u"),
    edge_col!("suc_4", "(u, v): v is exactly 4 steps downstream of u"),
    edge_col!("suc_5", "(u, v): v is exactly 5 steps downstream of u"),
    edge_col!("suc_6", "(u, v): v is exactly 6 steps downstream of u"),
    edge_col!("left", "(u, v): v is u's left vector (at most one per u)"),
    edge_col!("right", "(u, v): v is u's right vector (at most one per u)"),
    edge_col!("merge", "(u, v): u and v merge (several 1-step predecessors or successors); symmetric"),
    edge_col!("overlap", "(u, v): segments of different lanes closer than th_o, not a plain 1-to-1 link; symmetric; contains merge"),
];

fn list2_i8() -> DataType {
    list(list(DataType::Int8))
}
fn list_f32() -> DataType {
    list(DataType::Float32)
}

/// The scene columns written where the dataset provides them (WOMD, docs/reference.md §7):
/// the challenge's roles, the boxes, and what the map tells of each vector's lane beyond m_f.
/// A shard has all of them or none (Argoverse 1 and 2: none); readers take them where present.
pub const SCENE_DETAIL_COLUMNS: &[ColumnSpec] = &[
    ColumnSpec {
        name: "agent_role",
        dtype: list_i8,
        shape: "[A]",
        doc: "the challenge's lists, bit flags: 1 a track to predict, 2 the SDC, 4 an object of interest (0: another track)",
    },
    ColumnSpec {
        name: "agent_difficulty",
        dtype: list_i8,
        shape: "[A]",
        doc: "a track to predict's difficulty: 0 unset, 1 LEVEL_1, 2 LEVEL_2; -1 for another track",
    },
    ColumnSpec {
        name: "agent_box_size",
        dtype: list3_f32,
        shape: "[A, t_hst + t_fut, 2]",
        doc: "the box (length, width) at every step, m; 0 where not observed",
    },
    ColumnSpec {
        name: "vector_road_class",
        dtype: list_i8,
        shape: "[V]",
        doc: "the road of the vector's lane: 0 undefined, 1 freeway, 2 surface street, 3 bike lane (WOMD's lane type)",
    },
    ColumnSpec {
        name: "vector_speed_limit",
        dtype: list_f32,
        shape: "[V]",
        doc: "the lane's speed limit, m/s; 0 where the map gives none",
    },
    ColumnSpec {
        name: "vector_signal_state",
        dtype: list2_i8,
        shape: "[V, t_hst]",
        doc: "the lane's traffic-signal state at each history step: 0 unknown, 1 arrow stop, 2 arrow caution, 3 arrow go, 4 stop, 5 caution, 6 go, 7 flashing stop, 8 flashing caution; -1 where the step lists none for the lane",
    },
];

pub use crate::dataset::MAX_SCENE_COORDINATE_M;

/// The bound of every float column of a scene shard, `(column, largest |value|)`: what the
/// readers let in (docs/reference.md §2.6), in the scene frame. Every decoder, Rust and Python
/// (`max_abs` in schemas/scene.schema.json), refuses a scene holding a value past it or not
/// finite: a shard whose bytes changed behind a matching digest, or a writer's fault.
pub const SCENE_VALUE_BOUNDS: &[(&str, f64)] = &[
    ("origin_x", crate::dataset::MAX_COORDINATE_M),
    ("origin_y", crate::dataset::MAX_COORDINATE_M),
    ("theta", crate::dataset::MAX_HEADING_RAD),
    // relative to t = 0: two timestamps within ±1e10 s apart
    ("timestamps", 2.0 * crate::dataset::MAX_TIMESTAMP_S),
    ("agent_position", MAX_SCENE_COORDINATE_M),
    ("agent_history", MAX_SCENE_COORDINATE_M),
    // displacements between two positions, class codes and flags
    ("agent_features", 2.0 * MAX_SCENE_COORDINATE_M),
    ("agent_future", MAX_SCENE_COORDINATE_M),
    ("agent_heading", crate::dataset::MAX_HEADING_RAD),
    // each component of a speed within 100 m/s, with float32 rounding
    ("agent_velocity", crate::dataset::MAX_SPEED_M_S + 1e-3),
    ("future_track_positions", MAX_SCENE_COORDINATE_M),
    ("vector_position", MAX_SCENE_COORDINATE_M),
    // a segment between two positions, its heading, turn and flags
    ("vector_features", 2.0 * MAX_SCENE_COORDINATE_M),
    // the boxes of the largest vehicles are ~30 m; 1 km is no object
    ("agent_box_size", crate::dataset::MAX_BOX_SIZE_M),
    // 200 mph
    ("vector_speed_limit", 89.5),
];

/// The bound of float column `name` of a scene shard ([`SCENE_VALUE_BOUNDS`]).
pub fn scene_value_bound(name: &str) -> Option<f64> {
    SCENE_VALUE_BOUNDS.iter().find(|b| b.0 == name).map(|b| b.1)
}

/// The largest speed a label measures, m/s: a step or a least-squares slope between positions
/// within the scene bound (2√2 · 3e7 m apart at most) over the 1e-6 s floor of a tick. A broken
/// track measures far above any road user (it is U above `label.broken_speed`), never this.
const MAX_LABEL_SPEED_M_S: f64 = 1e14;
/// The largest distance a label measures, m: between two positions within the scene bound.
const MAX_LABEL_DISTANCE_M: f64 = 1e8;

/// The bound of every float column of a label shard, `(column, largest |value|)`: what
/// `label_scene` can give from scenes within [`SCENE_VALUE_BOUNDS`] (docs/reference.md §2.6).
/// Every value is finite within it, or NaN in a column of [`LABEL_NAN_COLUMNS`]; the writer
/// and every decoder, Rust and Python (`max_abs` and `nan` in schemas/label.schema.json),
/// refuse anything else.
pub const LABEL_VALUE_BOUNDS: &[(&str, f64)] = &[
    ("max_step_speed", MAX_LABEL_SPEED_M_S),
    ("speed_t0", MAX_LABEL_SPEED_M_S),
    ("min_future_speed", MAX_LABEL_SPEED_M_S),
    // durations within the sequence: two timestamps within ±1e10 s
    ("stop_duration", 2.0 * crate::dataset::MAX_TIMESTAMP_S),
    ("lane_change_hold", 2.0 * crate::dataset::MAX_TIMESTAMP_S),
    ("lateral_shift", MAX_LABEL_DISTANCE_M),
    ("nudge_offset", MAX_LABEL_DISTANCE_M),
    // a heading difference, degrees
    ("nudge_angle", 180.0 + 1e-3),
    ("follow_share", 1.0 + 1e-6),
    ("leader_gap", MAX_LABEL_DISTANCE_M),
];

/// The float columns of a label shard where NaN is a value: "not measured" (their docs say when).
pub const LABEL_NAN_COLUMNS: &[&str] = &["speed_t0", "min_future_speed", "leader_gap"];

/// Version of the label shard layout.
pub const LABEL_SCHEMA_VERSION: &str = "htkit.label/4";

fn i8_() -> DataType {
    DataType::Int8
}
fn i32_() -> DataType {
    DataType::Int32
}
fn f32_() -> DataType {
    DataType::Float32
}

/// The label shard: one row per (scene, agent), in scene order then agent order (docs/reference.md §4).
pub const LABEL_COLUMNS: &[ColumnSpec] = &[
    ColumnSpec { name: "scene_id", dtype: utf8, shape: "", doc: "key: the scene's `<split>/<sequence_id>`" },
    ColumnSpec { name: "agent_index", dtype: i32_, shape: "", doc: "key: index of the agent in the scene's agent lists" },
    ColumnSpec { name: "track_id", dtype: utf8, shape: "", doc: "the agent's track id" },
    ColumnSpec { name: "city", dtype: utf8, shape: "", doc: "city name (Argoverse 1: PIT or MIA)" },
    ColumnSpec { name: "object_class", dtype: i8_, shape: "", doc: "0 AGENT, 1 AV, 2 OTHERS" },
    ColumnSpec {
        name: "maneuver",
        dtype: utf8,
        shape: "",
        doc: "S (yield+stop), N (yield+nudge/lane change), D (yield+decrease speed), F (following), I (ignore), U (unknown: too short or too broken to judge)",
    },
    ColumnSpec { name: "maneuver_code", dtype: i8_, shape: "", doc: "0..5 in the order S N D F I U (the model contract's order)" },
    ColumnSpec { name: "is_yield", dtype: bool_, shape: "", doc: "maneuver is S, N or D" },
    ColumnSpec {
        name: "rule",
        dtype: utf8,
        shape: "",
        doc: "the rule that decided: too_short, identity_switch, broken, static_moving (U); parked, stop (S); lane_change, lane_change_at_window_end, nudge (N); decelerate (D); follow, follow_along_path (F); ignore (I)",
    },
    ColumnSpec {
        name: "trajectory_type",
        dtype: utf8,
        shape: "",
        doc: "the motion-forecasting challenge's trajectory-type bucket of the ground truth, from t = 0 to the last observed future step, as its metrics compute it (WOMD's eight: stationary, straight, straight_left, straight_right, left_u_turn, left_turn, right_u_turn, right_turn); empty where the dataset has no heading or velocity (Argoverse 1) or no future step is observed",
    },
    ColumnSpec {
        name: "parked",
        dtype: bool_,
        shape: "",
        doc: "still (robust speed below label.still_speed) over every observed step of the sequence; such agents are S",
    },
    ColumnSpec { name: "cleaned_repeated", dtype: i32_, shape: "", doc: "frames dropped as a repeated position of a moving object" },
    ColumnSpec { name: "cleaned_jumps", dtype: i32_, shape: "", doc: "frames dropped as a physically impossible jump" },
    ColumnSpec {
        name: "valid_history",
        dtype: i32_,
        shape: "",
        doc: "history steps the dataset observed, less those after an identity switch (U below the steps of label.min_history_seconds)",
    },
    ColumnSpec {
        name: "valid_future",
        dtype: i32_,
        shape: "",
        doc: "future steps the dataset observed, less those after an identity switch (U below the steps of label.min_future_seconds)",
    },
    ColumnSpec {
        name: "max_step_speed",
        dtype: f32_,
        shape: "",
        doc: "largest speed between consecutive cleaned frames, m/s (U above label.broken_speed)",
    },
    ColumnSpec { name: "speed_t0", dtype: f32_, shape: "", doc: "robust speed (1 s least-squares fit) at t = 0, m/s (NaN when undefined)" },
    ColumnSpec { name: "min_future_speed", dtype: f32_, shape: "", doc: "minimum robust future speed, m/s (NaN when undefined)" },
    ColumnSpec { name: "stop_duration", dtype: f32_, shape: "", doc: "longest future stop (robust speed below label.stop_speed), s" },
    ColumnSpec {
        name: "lane_change_hold",
        dtype: f32_,
        shape: "",
        doc: "longest time a lane reached sideways is held, s (lane change from label.lane_change_hold)",
    },
    ColumnSpec {
        name: "lateral_shift",
        dtype: f32_,
        shape: "",
        doc: "the lane change's largest signed lateral shift from the lanes the agent drives, outside junctions, m (lane change from label.lane_change_offset); measured only where a sideways lane is reached and held, else 0",
    },
    ColumnSpec { name: "lane_change", dtype: bool_, shape: "", doc: "a lane change: both of the above" },
    ColumnSpec {
        name: "nudge_offset",
        dtype: f32_,
        shape: "",
        doc: "largest lateral shift held for label.nudge_hold while the heading left the lane by more than label.nudge_angle_deg, m",
    },
    ColumnSpec {
        name: "nudge_angle",
        dtype: f32_,
        shape: "",
        doc: "largest heading deviation from the path lane while moving, outside junctions, degrees",
    },
    ColumnSpec {
        name: "follow_share",
        dtype: f32_,
        shape: "",
        doc: "share of observed future frames with a leader on the lane path (any candidate lane and downstream)",
    },
    ColumnSpec { name: "leader_track_id", dtype: utf8, shape: "", doc: "most frequent leader's track id (empty when none)" },
    ColumnSpec { name: "leader_gap", dtype: f32_, shape: "", doc: "mean gap to that leader, m (NaN when none)" },
    ColumnSpec {
        name: "lane_sequence",
        dtype: list_i64,
        shape: "[L]",
        doc: "lane ids matched at t = 0 and over the future, repeats collapsed",
    },
    ColumnSpec {
        name: "num_vectors",
        dtype: i32_,
        shape: "",
        doc: "V of the scene: lane pairs of this agent = V, negatives = V - positives",
    },
    ColumnSpec {
        name: "lane_positive",
        dtype: list_i32,
        shape: "[P]",
        doc: "lane-decision ground truth: indices of the positive lane vectors (of lanes matched for label.lane_decision_hold), ascending",
    },
];

pub fn label_schema() -> Arc<Schema> {
    Arc::new(arrow_schema(LABEL_COLUMNS))
}

/// Version of the per-agent evaluation rows (`agents.parquet` of `htkit eval`).
pub const EVAL_AGENT_SCHEMA_VERSION: &str = "htkit.eval_agents/1";

fn f64_col() -> DataType {
    DataType::Float64
}

/// One row per scored agent and run (model, noise level).
pub const EVAL_AGENT_COLUMNS: &[ColumnSpec] = &[
    ColumnSpec { name: "scene_id", dtype: utf8, shape: "", doc: "scene id" },
    ColumnSpec { name: "agent_index", dtype: i32_, shape: "", doc: "agent index in the scene" },
    ColumnSpec { name: "track_id", dtype: utf8, shape: "", doc: "track id (empty for --predictions without scenes)" },
    ColumnSpec { name: "model", dtype: utf8, shape: "", doc: "model name (file name, cv, cyra)" },
    ColumnSpec {
        name: "noise",
        dtype: utf8,
        shape: "",
        doc: "clean, or the level (po=0.05, pn=0.03), with \" seed N\" when a level is drawn with several seeds (--seeds)",
    },
    ColumnSpec { name: "ade_k1", dtype: f64_col, shape: "", doc: "K=1 ADE, m" },
    ColumnSpec { name: "fde_k1", dtype: f64_col, shape: "", doc: "K=1 FDE, m" },
    ColumnSpec { name: "min_ade_k6", dtype: f64_col, shape: "", doc: "K=6 minADE (ADE of the least-FDE mode), m" },
    ColumnSpec { name: "min_fde_k6", dtype: f64_col, shape: "", doc: "K=6 minFDE, m" },
    ColumnSpec { name: "miss_k6", dtype: bool_, shape: "", doc: "minFDE > 2.0 m" },
    ColumnSpec { name: "brier_min_fde_k6", dtype: f64_col, shape: "", doc: "minFDE + (1 - p_best)^2" },
    ColumnSpec { name: "true_class", dtype: utf8, shape: "", doc: "label S N D F I U (empty without labels)" },
    ColumnSpec { name: "predicted_class", dtype: utf8, shape: "", doc: "argmax of the maneuver output (empty without one)" },
];

pub fn eval_agent_schema() -> Arc<Schema> {
    Arc::new(arrow_schema(EVAL_AGENT_COLUMNS))
}

pub const EVAL_PART_SCHEMA_VERSION: &str = "htkit.eval_part_agents/1";

/// One row per scored agent and run of one `eval --partition i/n` part
/// (`agents.part-i-of-n.parquet`), in (shard, run) order: what `htkit merge` needs to rebuild
/// a whole run's figures exactly (f64 as written, the best mode, the shard).
pub const EVAL_PART_COLUMNS: &[ColumnSpec] = &[
    ColumnSpec { name: "shard", dtype: i32_, shape: "", doc: "index of the scene shard in the preprocess manifest" },
    ColumnSpec { name: "run", dtype: i32_, shape: "", doc: "index of the (model, noise level, seed) run in the part's identity" },
    ColumnSpec { name: "scene_id", dtype: utf8, shape: "", doc: "scene id" },
    ColumnSpec { name: "agent_index", dtype: i32_, shape: "", doc: "agent index in the scene" },
    ColumnSpec { name: "track_id", dtype: utf8, shape: "", doc: "track id" },
    ColumnSpec { name: "ade_k1", dtype: f64_col, shape: "", doc: "K=1 ADE, m" },
    ColumnSpec { name: "fde_k1", dtype: f64_col, shape: "", doc: "K=1 FDE, m" },
    ColumnSpec { name: "min_ade_k6", dtype: f64_col, shape: "", doc: "K=6 minADE, m" },
    ColumnSpec { name: "min_fde_k6", dtype: f64_col, shape: "", doc: "K=6 minFDE, m" },
    ColumnSpec { name: "miss_k6", dtype: bool_, shape: "", doc: "minFDE > the miss threshold" },
    ColumnSpec { name: "brier_min_fde_k6", dtype: f64_col, shape: "", doc: "minFDE + (1 - p_best)^2" },
    ColumnSpec { name: "best_mode", dtype: i32_, shape: "", doc: "index of the best K=6 mode" },
    ColumnSpec { name: "true_class", dtype: i8_, shape: "", doc: "label class code 0-5 (S N D F I U), -1 without a label" },
    ColumnSpec { name: "predicted_class", dtype: i8_, shape: "", doc: "predicted class code 0-5, -1 without a maneuver output" },
];

pub fn eval_part_schema() -> Arc<Schema> {
    Arc::new(arrow_schema(EVAL_PART_COLUMNS))
}

pub fn arrow_schema(columns: &[ColumnSpec]) -> Schema {
    Schema::new(columns.iter().map(|c| Field::new(c.name, (c.dtype)(), false)).collect::<Vec<_>>())
}

pub fn scene_schema() -> Arc<Schema> {
    Arc::new(arrow_schema(SCENE_COLUMNS))
}

/// The scene schema of a dataset that provides the detail columns ([`SCENE_DETAIL_COLUMNS`]
/// after the others) or not.
pub fn scene_schema_for(details: bool) -> Arc<Schema> {
    if !details {
        return scene_schema();
    }
    let all: Vec<&ColumnSpec> = SCENE_COLUMNS.iter().chain(SCENE_DETAIL_COLUMNS).collect();
    Arc::new(Schema::new(all.iter().map(|c| Field::new(c.name, (c.dtype)(), false)).collect::<Vec<_>>()))
}

/// A short, stable type name: `list<list<float32>>`.
pub fn type_name(dt: &DataType) -> String {
    match dt {
        DataType::List(f) => format!("list<{}>", type_name(f.data_type())),
        DataType::Utf8 => "string".into(),
        DataType::Float64 => "float64".into(),
        DataType::Float32 => "float32".into(),
        DataType::Int8 => "int8".into(),
        DataType::Int32 => "int32".into(),
        DataType::Int64 => "int64".into(),
        DataType::Boolean => "bool".into(),
        other => format!("{other}"),
    }
}

/// The machine-readable description written to `schemas/<kind>.schema.json`; a column of
/// `bounds` has its `max_abs`, one of `nan` says `"nan": true` (NaN is a value there).
pub fn schema_json(version: &str, rows: &str, columns: &[ColumnSpec], bounds: &[(&str, f64)], nan: &[&str]) -> serde_json::Value {
    serde_json::json!({
        "schema": version,
        "format": format!("parquet (zstd), {rows}"),
        "columns": columns.iter().map(|c| {
            let mut col = serde_json::json!({
                "name": c.name,
                "type": type_name(&(c.dtype)()),
                "shape": c.shape,
                "doc": c.doc,
            });
            if let Some(b) = bounds.iter().find(|b| b.0 == c.name) {
                col["max_abs"] = serde_json::json!(b.1);
            }
            if nan.contains(&c.name) {
                col["nan"] = serde_json::json!(true);
            }
            col
        }).collect::<Vec<_>>(),
    })
}
