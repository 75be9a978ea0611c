//! Toy Argoverse 2 inputs written by the tests: scenario Parquet files (with the arrow and
//! parquet crates, in the columns av2-api writes) and map JSONs, and split directories of them.

use arrow_array::{ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray};
use arrow_schema::{Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::file::properties::WriterProperties;
use serde_json::json;
use std::path::Path;
use std::sync::Arc;

/// One row of a toy scenario: a track at a timestep.
#[derive(Clone)]
pub struct ToyRow {
    pub track: String,
    pub object_type: &'static str,
    pub category: i64,
    pub step: i64,
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub velocity: [f64; 2],
}

/// The columns of a scenario file as av2-api writes them, from `rows`.
pub fn scenario_columns(rows: &[ToyRow], scenario_id: &str, focal: &str, city: &str) -> Vec<(&'static str, ArrayRef)> {
    let n = rows.len();
    let strs = |f: &dyn Fn(&ToyRow) -> String| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(f))) };
    let f64s = |f: &dyn Fn(&ToyRow) -> f64| -> ArrayRef { Arc::new(Float64Array::from_iter_values(rows.iter().map(f))) };
    vec![
        ("observed", Arc::new(BooleanArray::from_iter(rows.iter().map(|r| Some(r.step < 50))))),
        ("track_id", strs(&|r| r.track.clone())),
        ("object_type", strs(&|r| r.object_type.to_string())),
        ("object_category", Arc::new(Int64Array::from_iter_values(rows.iter().map(|r| r.category)))),
        ("timestep", Arc::new(Int64Array::from_iter_values(rows.iter().map(|r| r.step)))),
        ("position_x", f64s(&|r| r.x)),
        ("position_y", f64s(&|r| r.y)),
        ("heading", f64s(&|r| r.heading)),
        ("velocity_x", f64s(&|r| r.velocity[0])),
        ("velocity_y", f64s(&|r| r.velocity[1])),
        ("scenario_id", strs(&|_| scenario_id.into())),
        ("start_timestamp", f64s(&|_| 3.159e17)),
        ("end_timestamp", f64s(&|_| 3.159e17 + 1.09e10)),
        ("num_timestamps", Arc::new(Int64Array::from_iter_values(std::iter::repeat_n(110, n)))),
        ("focal_track_id", strs(&|_| focal.into())),
        ("city", strs(&|_| city.into())),
    ]
}

/// Replaces the column `name`.
pub fn replace(columns: &mut [(&'static str, ArrayRef)], name: &str, array: ArrayRef) {
    columns.iter_mut().find(|c| c.0 == name).unwrap_or_else(|| panic!("no column {name}")).1 = array;
}

/// The Parquet bytes of `columns`, in row groups of `row_group` rows.
pub fn parquet_bytes(columns: Vec<(&'static str, ArrayRef)>, row_group: usize) -> Vec<u8> {
    let fields: Vec<Field> = columns.iter().map(|(n, a)| Field::new(*n, a.data_type().clone(), true)).collect();
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), columns.into_iter().map(|c| c.1).collect()).unwrap();
    let mut buf = Vec::new();
    let props = WriterProperties::builder().set_max_row_group_row_count(Some(row_group)).build();
    let mut w = ArrowWriter::try_new(&mut buf, batch.schema(), Some(props)).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
    buf
}

/// Points as the map JSON writes them.
pub fn points(p: &[[f64; 2]]) -> serde_json::Value {
    p.iter().map(|p| json!({"x": p[0], "y": p[1], "z": 0.0})).collect()
}

/// A vehicle lane of a toy map JSON with its centerline and the boundaries 1.75 m either side
/// (for a lane along x), no links.
pub fn toy_lane(id: i64, centerline: &[[f64; 2]]) -> serde_json::Value {
    let dir = if centerline[1][0] >= centerline[0][0] { 1.0 } else { -1.0 };
    let shift = |dy: f64| centerline.iter().map(|p| [p[0], p[1] + dir * dy]).collect::<Vec<_>>();
    json!({
        "id": id, "is_intersection": false, "lane_type": "VEHICLE",
        "left_lane_boundary": points(&shift(1.75)), "right_lane_boundary": points(&shift(-1.75)),
        "left_lane_mark_type": "DASHED_WHITE", "right_lane_mark_type": "NONE",
        "predecessors": [], "successors": [], "left_neighbor_id": null, "right_neighbor_id": null,
        "centerline": points(centerline),
    })
}

/// A map JSON of `lanes`, one pedestrian crossing and two drivable areas.
pub fn toy_map_json(lanes: Vec<serde_json::Value>) -> serde_json::Value {
    let segments: serde_json::Map<String, serde_json::Value> = lanes.into_iter().map(|l| (l["id"].to_string(), l)).collect();
    json!({
        "lane_segments": segments,
        "pedestrian_crossings": {"7": {"id": 7, "edge1": points(&[[0.0, -3.0], [0.0, 3.0]]), "edge2": points(&[[3.0, -3.0], [3.0, 3.0]])}},
        "drivable_areas": {"12": {"id": 12, "area_boundary": points(&[[-5.0, -5.0], [50.0, -5.0], [50.0, 10.0]])}, "9": {"id": 9, "area_boundary": points(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])}},
    })
}

/// Writes scenario folder `<split>/<id>/` with its scenario file from `rows` (focal track
/// `focal`) and, when given, its map JSON.
pub fn write_scenario(split: &Path, id: &str, rows: &[ToyRow], focal: &str, map: Option<&serde_json::Value>) {
    let dir = split.join(id);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(format!("scenario_{id}.parquet")), parquet_bytes(scenario_columns(rows, id, focal, "austin"), 1024)).unwrap();
    if let Some(map) = map {
        std::fs::write(dir.join(format!("log_map_archive_{id}.json")), map.to_string()).unwrap();
    }
}
