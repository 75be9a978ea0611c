//! The WOMD protocol buffers htkit reads (docs/reference.md §7), as its own prost messages:
//! written by hand from the field numbers and types of waymo-open-dataset's `scenario.proto`
//! and `map.proto` (proto2, package `waymo.open_dataset`); no build script, no generated code.
//!
//! Only the fields htkit uses are declared: prost skips every other field of a record (z
//! coordinates, heights, camera tokens and lidar of the later releases, …). Types follow the
//! `.proto` exactly, since a wrong one decodes silently wrong: positions and timestamps are
//! `double`, box sizes, headings and velocities `float`, track ids and indices `int32`, map
//! feature ids `int64`; proto2 scalars are optional (`Option`, to tell a missing value from a
//! zero), repeated scalars unpacked except `entry_lanes` / `exit_lanes` (`[packed = true]`).
//! prost decodes either encoding of a repeated scalar, so the packing matters only to what
//! the tests encode. Enumerations are kept as their `i32` ([`ObjectType::try_from`] reads one).
//!
//! [`Example`] is the other flavour's message (`tf.train.Example`), declared only so far as to
//! recognise a tf.Example record and refuse it by name.

use std::collections::BTreeMap;

/// One record of a Scenario TFRecord (`scenario.proto`, `Scenario`).
#[derive(Clone, PartialEq, prost::Message)]
pub struct Scenario {
    /// Field 5.
    #[prost(string, optional, tag = "5")]
    pub scenario_id: Option<String>,
    /// Field 1: one per step, seconds.
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub timestamps_seconds: Vec<f64>,
    /// Field 10: the step of t = 0.
    #[prost(int32, optional, tag = "10")]
    pub current_time_index: Option<i32>,
    /// Field 2.
    #[prost(message, repeated, tag = "2")]
    pub tracks: Vec<Track>,
    /// Field 7: one per step.
    #[prost(message, repeated, tag = "7")]
    pub dynamic_map_states: Vec<DynamicMapState>,
    /// Field 8.
    #[prost(message, repeated, tag = "8")]
    pub map_features: Vec<MapFeature>,
    /// Field 6: index into `tracks` of the autonomous vehicle.
    #[prost(int32, optional, tag = "6")]
    pub sdc_track_index: Option<i32>,
    /// Field 4: track ids (not indices) of interacting objects.
    #[prost(int32, repeated, packed = "false", tag = "4")]
    pub objects_of_interest: Vec<i32>,
    /// Field 11.
    #[prost(message, repeated, tag = "11")]
    pub tracks_to_predict: Vec<RequiredPrediction>,
}

/// `Track`: one object over every step. Its `prost::Message` is written by hand
/// (`track_decode`: the states read without prost's per-field calls where nothing is unusual).
#[derive(Clone, PartialEq, Debug, Default)]
pub struct Track {
    /// Field 1.
    pub id: Option<i32>,
    /// Field 2: an [`ObjectType`].
    pub object_type: Option<i32>,
    /// Field 3: one per step of the scenario.
    pub states: Vec<ObjectState>,
}

/// `Track.ObjectType`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum ObjectType {
    /// `TYPE_UNSET` (0): an invalid state (the file's own word: an error).
    TypeUnset = 0,
    /// `TYPE_VEHICLE` (1).
    TypeVehicle = 1,
    /// `TYPE_PEDESTRIAN` (2).
    TypePedestrian = 2,
    /// `TYPE_CYCLIST` (3).
    TypeCyclist = 3,
    /// `TYPE_OTHER` (4).
    TypeOther = 4,
}

/// `ObjectState`: one object at one step (z and height not read).
#[derive(Clone, PartialEq, prost::Message)]
pub struct ObjectState {
    /// Field 2, m.
    #[prost(double, optional, tag = "2")]
    pub center_x: Option<f64>,
    /// Field 3, m.
    #[prost(double, optional, tag = "3")]
    pub center_y: Option<f64>,
    /// Field 5, m (float).
    #[prost(float, optional, tag = "5")]
    pub length: Option<f32>,
    /// Field 6, m.
    #[prost(float, optional, tag = "6")]
    pub width: Option<f32>,
    /// Field 8, rad.
    #[prost(float, optional, tag = "8")]
    pub heading: Option<f32>,
    /// Field 9, m/s.
    #[prost(float, optional, tag = "9")]
    pub velocity_x: Option<f32>,
    /// Field 10, m/s.
    #[prost(float, optional, tag = "10")]
    pub velocity_y: Option<f32>,
    /// Field 11.
    #[prost(bool, optional, tag = "11")]
    pub valid: Option<bool>,
}

/// `DynamicMapState`: the traffic signals at one step.
#[derive(Clone, PartialEq, prost::Message)]
pub struct DynamicMapState {
    /// Field 1.
    #[prost(message, repeated, tag = "1")]
    pub lane_states: Vec<TrafficSignalLaneState>,
}

/// `TrafficSignalLaneState` (map.proto).
#[derive(Clone, PartialEq, prost::Message)]
pub struct TrafficSignalLaneState {
    /// Field 1: the id of the lane's map feature.
    #[prost(int64, optional, tag = "1")]
    pub lane: Option<i64>,
    /// Field 2: a [`SignalState`].
    #[prost(enumeration = "SignalState", optional, tag = "2")]
    pub state: Option<i32>,
    /// Field 3.
    #[prost(message, optional, tag = "3")]
    pub stop_point: Option<MapPoint>,
}

/// `TrafficSignalLaneState.State`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum SignalState {
    /// `LANE_STATE_UNKNOWN` (0).
    LaneStateUnknown = 0,
    /// `LANE_STATE_ARROW_STOP` (1).
    LaneStateArrowStop = 1,
    /// `LANE_STATE_ARROW_CAUTION` (2).
    LaneStateArrowCaution = 2,
    /// `LANE_STATE_ARROW_GO` (3).
    LaneStateArrowGo = 3,
    /// `LANE_STATE_STOP` (4).
    LaneStateStop = 4,
    /// `LANE_STATE_CAUTION` (5).
    LaneStateCaution = 5,
    /// `LANE_STATE_GO` (6).
    LaneStateGo = 6,
    /// `LANE_STATE_FLASHING_STOP` (7).
    LaneStateFlashingStop = 7,
    /// `LANE_STATE_FLASHING_CAUTION` (8).
    LaneStateFlashingCaution = 8,
}

/// `RequiredPrediction`: a track the challenge scores.
#[derive(Clone, PartialEq, prost::Message)]
pub struct RequiredPrediction {
    /// Field 1: index into `tracks`.
    #[prost(int32, optional, tag = "1")]
    pub track_index: Option<i32>,
    /// Field 2: a [`Difficulty`].
    #[prost(enumeration = "Difficulty", optional, tag = "2")]
    pub difficulty: Option<i32>,
}

/// `RequiredPrediction.DifficultyLevel`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum Difficulty {
    /// `NONE` (0).
    None = 0,
    /// `LEVEL_1` (1).
    Level1 = 1,
    /// `LEVEL_2` (2).
    Level2 = 2,
}

/// `MapFeature`: an id and one kind of feature (`prost::Message` by hand: `polyline_decode`).
#[derive(Clone, PartialEq, Debug, Default)]
pub struct MapFeature {
    /// Field 1.
    pub id: Option<i64>,
    /// The `feature_data` oneof: fields 3, 4, 5, 7, 8, 9, 10.
    pub feature_data: Option<FeatureData>,
}

/// `MapFeature.feature_data`.
#[derive(Clone, PartialEq, prost::Oneof)]
pub enum FeatureData {
    /// Field 3.
    #[prost(message, tag = "3")]
    Lane(LaneCenter),
    /// Field 4.
    #[prost(message, tag = "4")]
    RoadLine(RoadLine),
    /// Field 5.
    #[prost(message, tag = "5")]
    RoadEdge(RoadEdge),
    /// Field 7.
    #[prost(message, tag = "7")]
    StopSign(StopSign),
    /// Field 8.
    #[prost(message, tag = "8")]
    Crosswalk(Polygon),
    /// Field 9.
    #[prost(message, tag = "9")]
    SpeedBump(Polygon),
    /// Field 10.
    #[prost(message, tag = "10")]
    Driveway(Polygon),
}

/// `MapPoint` (z not read), m.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct MapPoint {
    /// Field 1.
    #[prost(double, optional, tag = "1")]
    pub x: Option<f64>,
    /// Field 2.
    #[prost(double, optional, tag = "2")]
    pub y: Option<f64>,
}

/// `BoundarySegment`: a stretch of a lane with one boundary beside it.
#[derive(Clone, PartialEq, prost::Message)]
pub struct BoundarySegment {
    /// Field 1: index into the lane's polyline.
    #[prost(int32, optional, tag = "1")]
    pub lane_start_index: Option<i32>,
    /// Field 2.
    #[prost(int32, optional, tag = "2")]
    pub lane_end_index: Option<i32>,
    /// Field 3: a road line's or road edge's feature id.
    #[prost(int64, optional, tag = "3")]
    pub boundary_feature_id: Option<i64>,
    /// Field 4: a `RoadLine.RoadLineType`.
    #[prost(int32, optional, tag = "4")]
    pub boundary_type: Option<i32>,
}

/// `LaneNeighbor`: a neighbour lane over part of this lane.
#[derive(Clone, PartialEq, prost::Message)]
pub struct LaneNeighbor {
    /// Field 1.
    #[prost(int64, optional, tag = "1")]
    pub feature_id: Option<i64>,
    /// Field 2: first point of this lane's polyline beside the neighbour.
    #[prost(int32, optional, tag = "2")]
    pub self_start_index: Option<i32>,
    /// Field 3: last point (inclusive).
    #[prost(int32, optional, tag = "3")]
    pub self_end_index: Option<i32>,
    /// Field 4: first point of the neighbour's polyline beside this lane.
    #[prost(int32, optional, tag = "4")]
    pub neighbor_start_index: Option<i32>,
    /// Field 5: last point (inclusive).
    #[prost(int32, optional, tag = "5")]
    pub neighbor_end_index: Option<i32>,
}

/// `LaneCenter.LaneType`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum LaneType {
    /// `TYPE_UNDEFINED` (0).
    TypeUndefined = 0,
    /// `TYPE_FREEWAY` (1).
    TypeFreeway = 1,
    /// `TYPE_SURFACE_STREET` (2).
    TypeSurfaceStreet = 2,
    /// `TYPE_BIKE_LANE` (3).
    TypeBikeLane = 3,
}

/// `LaneCenter`: a lane's centre line and its topology. Its `prost::Message` is written by
/// hand (`polyline_decode`: the points read without prost's per-field calls).
#[derive(Clone, PartialEq, Debug, Default)]
pub struct LaneCenter {
    /// Field 1.
    pub speed_limit_mph: Option<f64>,
    /// Field 2: a [`LaneType`].
    pub r#type: Option<i32>,
    /// Field 3.
    pub interpolating: Option<bool>,
    /// Field 8: ~0.5 m apart, in driving order.
    pub polyline: Vec<MapPoint>,
    /// Field 9 (packed).
    pub entry_lanes: Vec<i64>,
    /// Field 10 (packed).
    pub exit_lanes: Vec<i64>,
    /// Field 13.
    pub left_boundaries: Vec<BoundarySegment>,
    /// Field 14.
    pub right_boundaries: Vec<BoundarySegment>,
    /// Field 11.
    pub left_neighbors: Vec<LaneNeighbor>,
    /// Field 12.
    pub right_neighbors: Vec<LaneNeighbor>,
}

/// `RoadLine` and `RoadEdge` have the same layout: a type and a polyline (`prost::Message` by
/// hand: `polyline_decode`).
#[derive(Clone, PartialEq, Debug, Default)]
pub struct RoadLine {
    /// Field 1: a `RoadLineType`.
    pub r#type: Option<i32>,
    /// Field 2.
    pub polyline: Vec<MapPoint>,
}

/// `RoadEdge`.
pub type RoadEdge = RoadLine;

/// `StopSign`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct StopSign {
    /// Field 1: ids of the lanes it controls (unpacked).
    #[prost(int64, repeated, packed = "false", tag = "1")]
    pub lane: Vec<i64>,
    /// Field 2.
    #[prost(message, optional, tag = "2")]
    pub position: Option<MapPoint>,
}

/// `Crosswalk`, `SpeedBump` and `Driveway`: a closed polygon, field 1 (`prost::Message` by
/// hand: `polyline_decode`).
#[derive(Clone, PartialEq, Debug, Default)]
pub struct Polygon {
    /// Field 1.
    pub polygon: Vec<MapPoint>,
}

/// `tf.train.Example`, as far as its feature names: enough to recognise the tf.Example
/// flavour of the motion data.
#[derive(Clone, PartialEq, prost::Message)]
pub struct Example {
    /// Field 1.
    #[prost(message, optional, tag = "1")]
    pub features: Option<Features>,
}

/// `tf.train.Features`: a map from feature name to feature (its values not read).
#[derive(Clone, PartialEq, prost::Message)]
pub struct Features {
    /// Field 1.
    #[prost(btree_map = "string, message", tag = "1")]
    pub feature: BTreeMap<String, Feature>,
}

/// `tf.train.Feature`: its values are skipped.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct Feature {}
