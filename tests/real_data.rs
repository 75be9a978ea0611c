//! Invariants of the scenes built from the shared real Argoverse data (both cities).

mod common;

use htkit::config::Config;
use htkit::dataset::av1::csv::read_sequence;
use htkit::dataset::av1::xml::read_city_map;
use htkit::map::LaneMap;
use htkit::scene::{HeadingSource, Scene, build_scene};
use htkit::sequence::ObjectClass;
use htkit::util::geometry::{SceneFrame, heading_difference, point_segment_distance};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, OnceLock};

struct Data {
    maps: BTreeMap<String, Arc<LaneMap>>,
    scenes: Vec<Scene>,
}

fn data() -> &'static Data {
    static DATA: OnceLock<Data> = OnceLock::new();
    DATA.get_or_init(|| {
        let cfg = Config::default();
        let mut maps = BTreeMap::new();
        for city in ["PIT", "MIA"] {
            let m = read_city_map(&common::city_map_file(city), city, cfg.adjacency.overlap_distance).expect("real map reads");
            maps.insert(city.to_string(), Arc::new(m));
        }
        let mut scenes = Vec::new();
        for dir in ["numbered_1_to_200", "forecasting_sample"] {
            let files = htkit::util::fs::list_files(&common::csv_dir(dir), ".csv").unwrap();
            for f in files {
                let seq = read_sequence(&f).expect("real CSV reads");
                let s = build_scene(&seq, dir, &maps[&seq.city], &cfg.scene, &cfg.adjacency, "t").expect("scene builds");
                scenes.push(s);
            }
        }
        Data { maps, scenes }
    })
}

#[test]
fn both_cities_and_all_sequences_are_there() {
    let d = data();
    assert_eq!(d.scenes.len(), 199);
    let cities: BTreeSet<&str> = d.scenes.iter().map(|s| s.city.as_str()).collect();
    assert_eq!(cities, BTreeSet::from(["MIA", "PIT"]));
    assert_eq!(d.maps["MIA"].counts.lanes, 12574);
    assert_eq!(d.maps["PIT"].counts.lanes, 4952);
    assert!(d.scenes.iter().all(|s| s.has_future() && s.timestamps.len() == 50));
    assert!(d.scenes.iter().all(|s| s.timestamps[19] == 0.0 && s.timestamps[0] < 0.0 && s.timestamps[49] > 0.0));
}

#[test]
fn agent_is_at_the_origin_heading_plus_x() {
    for s in &data().scenes {
        let a = &s.agents[0];
        assert_eq!(a.class, ObjectClass::Agent, "{}", s.scene_id);
        assert!(a.position[0].abs() < 1e-6 && a.position[1].abs() < 1e-6, "{}: {:?}", s.scene_id, a.position);
        if s.heading_source == HeadingSource::Displacement {
            // The reference position (latest earlier one at least 1 m away) lies on the -x axis.
            let r = (0..19)
                .rev()
                .filter(|&f| a.history_valid[f])
                .map(|f| a.history[f])
                .find(|p| (p[0] as f64).hypot(p[1] as f64) >= 1.0 - 1e-4)
                .expect("displacement reference");
            assert!(r[0] < -0.99 && r[1].abs() < 1e-3, "{}: reference {:?}", s.scene_id, r);
        }
        // Mapping back gives the CSV's city position.
        let city = s.frame.to_city([0.0, 0.0]);
        assert_eq!(city, s.frame.origin);
    }
}

#[test]
fn agents_are_ordered_and_inside_the_roi() {
    for s in &data().scenes {
        let classes: Vec<ObjectClass> = s.agents.iter().map(|a| a.class).collect();
        let mut sorted = classes.clone();
        sorted.sort();
        assert_eq!(classes, sorted, "{}", s.scene_id);
        let others: Vec<&str> = s.agents.iter().filter(|a| a.class == ObjectClass::Others).map(|a| a.track_id.as_str()).collect();
        assert!(others.windows(2).all(|w| w[0] < w[1]), "{}: OTHERS by track id", s.scene_id);
        for a in &s.agents {
            assert!(a.history_valid[19], "{}: {} observed at t = 0", s.scene_id, a.track_id);
            assert!(a.position[0].abs() <= 100.0 && a.position[1].abs() <= 100.0);
        }
    }
}

#[test]
fn merge_within_overlap_and_symmetric_relations() {
    for s in &data().scenes {
        let r = &s.relations;
        let overlap: BTreeSet<[u32; 2]> = r.overlap().iter().copied().collect();
        for m in r.merge() {
            assert!(overlap.contains(m), "{}: merge {m:?} not in overlap", s.scene_id);
            assert!(r.merge().contains(&[m[1], m[0]]), "{}: merge symmetric", s.scene_id);
        }
        for o in r.overlap() {
            assert!(overlap.contains(&[o[1], o[0]]), "{}: overlap {o:?} not symmetric", s.scene_id);
            assert_ne!(s.vectors[o[0] as usize].lane_id, s.vectors[o[1] as usize].lane_id, "{}: overlap within a lane", s.scene_id);
        }
        for k in 1..=6 {
            let mut rev: Vec<[u32; 2]> = r.pre(k).iter().map(|e| [e[1], e[0]]).collect();
            rev.sort_unstable();
            assert_eq!(r.suc(k), rev, "{}: suc_{k} is pre_{k} reversed", s.scene_id);
        }
        for side in [r.left(), r.right()] {
            let us: Vec<u32> = side.iter().map(|e| e[0]).collect();
            let unique: BTreeSet<u32> = us.iter().copied().collect();
            assert_eq!(us.len(), unique.len(), "{}: at most one left/right per vector", s.scene_id);
        }
        assert!(!r.merge().is_empty() || s.vectors.len() < 50, "{}: real junctions merge", s.scene_id);
    }
}

#[test]
fn relation_geometry_holds() {
    let d = data();
    for s in &d.scenes {
        let v = &s.vectors;
        // Every overlap pair, merge pairs included, is geometrically closer than th_o.
        for o in s.relations.overlap() {
            let (a0, a1) = v[o[0] as usize].endpoints();
            let (b0, b1) = v[o[1] as usize].endpoints();
            let d = point_segment_distance(a0, b0, b1)
                .min(point_segment_distance(a1, b0, b1))
                .min(point_segment_distance(b0, a0, a1))
                .min(point_segment_distance(b1, a0, a1));
            // 0 when the segments cross; otherwise the nearest endpoint distance.
            assert!(d < 1.0 + 1e-3 || crosses(a0, a1, b0, b1), "{}: overlap {o:?} at {d} m", s.scene_id);
        }
        for side in [s.relations.left(), s.relations.right()] {
            for e in side {
                let (p, q) = (v[e[0] as usize], v[e[1] as usize]);
                let d = ((p.position[0] - q.position[0]) as f64).hypot((p.position[1] - q.position[1]) as f64);
                assert!(d < 6.0, "{}: lateral {e:?} at {d} m", s.scene_id);
                assert!(heading_difference(p.heading as f64, q.heading as f64) < 45f64.to_radians());
            }
        }
        // 1-step links join the end of one vector to the start of the next (within the
        // derived maps' 1 cm).
        for e in s.relations.suc(1) {
            let (_, a1) = v[e[0] as usize].endpoints();
            let (b0, _) = v[e[1] as usize].endpoints();
            assert!((a1[0] - b0[0]).hypot(a1[1] - b0[1]) < 0.02, "{}: suc_1 {e:?}", s.scene_id);
        }
    }
}

fn crosses(a0: [f64; 2], a1: [f64; 2], b0: [f64; 2], b1: [f64; 2]) -> bool {
    let o = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]);
    o(a0, a1, b0) * o(a0, a1, b1) <= 0.0 && o(b0, b1, a0) * o(b0, b1, a1) <= 0.0
}

#[test]
fn lanes_are_exactly_those_meeting_the_roi() {
    let d = data();
    for s in d.scenes.iter().step_by(7) {
        let map = &d.maps[&s.city];
        let frame = SceneFrame::new(s.frame.origin, s.frame.theta);
        // Brute force over every lane of the city.
        let expect: Vec<i64> = map
            .lanes
            .iter()
            .filter(|l| {
                let pts: Vec<[f64; 2]> = l.centerline.iter().map(|&p| frame.to_scene(p)).collect();
                let (lo, hi) = htkit::map::bounding_box(&pts);
                lo[0] <= 100.0 && hi[0] >= -100.0 && lo[1] <= 100.0 && hi[1] >= -100.0
            })
            .map(|l| l.id)
            .collect();
        let mut got: Vec<i64> = s.vectors.iter().map(|v| v.lane_id).collect();
        got.dedup();
        assert_eq!(got, expect, "{}", s.scene_id);
        // Vectors are whole lanes, in driving order.
        for w in s.vectors.windows(2) {
            if w[0].lane_id == w[1].lane_id {
                assert_eq!(w[1].index_in_lane, w[0].index_in_lane + 1);
            } else {
                assert_eq!(w[1].index_in_lane, 0);
            }
        }
    }
}

/// Writes `scenes` as htkit writes a scene shard, in row groups of 16 (ZSTD level 1).
fn write_scene_shard(path: &std::path::Path, scenes: &[Scene]) {
    let props = htkit::shard::writer::scene_writer_properties(1, 16, htkit::dataset::DatasetKind::Argoverse1, &common::AV1);
    let mut sink = htkit::shard::writer::ParquetSink::create(path, htkit::shard::schema::scene_schema(), props).unwrap();
    sink.write(&htkit::shard::scenes::scenes_to_batch(scenes, &common::AV1)).unwrap();
    sink.finish().unwrap();
}

#[test]
fn shards_round_trip() {
    let d = data();
    let dir = common::temp_dir("round_trip");
    let path = dir.join("s.parquet");
    let scenes = &d.scenes[..40];
    write_scene_shard(&path, scenes);
    // An uncheckable file (no report beside it): read raw.
    let back: Vec<_> = htkit::shard::reader::read_batches(&path)
        .unwrap()
        .iter()
        .flat_map(|b| htkit::shard::scenes::batch_to_scenes(b, &common::AV1).unwrap())
        .collect();
    assert_eq!(back.len(), scenes.len());
    // The real sample's tracks first seen after t = 0 (a tracker's new ids mid-future) are there.
    assert!(scenes.iter().map(|s| s.future_tracks.len()).sum::<usize>() > 40, "future tracks on the sample");
    for (a, b) in scenes.iter().zip(&back) {
        assert_eq!(a.scene_id, b.scene_id);
        assert_eq!(a.agents, b.agents);
        assert_eq!(a.future_tracks, b.future_tracks);
        assert_eq!(a.relations, b.relations);
        assert_eq!(a.timestamps, b.timestamps);
        assert_eq!(a.vectors.len(), b.vectors.len());
        for (x, y) in a.vectors.iter().zip(&b.vectors) {
            assert_eq!(x.features(), y.features());
            assert_eq!((x.lane_id, x.index_in_lane, x.position), (y.lane_id, y.index_in_lane, y.position));
        }
    }
    // 40 scenes at 16 per row group: 16 + 16 + 8.
    let file = std::fs::File::open(&path).unwrap();
    let meta = parquet::file::reader::FileReader::metadata(&parquet::file::reader::SerializedFileReader::new(file).unwrap()).clone();
    let rows: Vec<i64> = meta.row_groups().iter().map(|g| g.num_rows()).collect();
    assert_eq!(rows, [16, 16, 8]);
    // Index lists are byte-stream-split, floats plain.
    let encodings = |leaf: &str| {
        let c = meta.row_group(0).columns().iter().find(|c| c.column_path().string() == leaf).unwrap();
        c.encodings().collect::<Vec<_>>()
    };
    use parquet::basic::Encoding::{BYTE_STREAM_SPLIT, PLAIN};
    for leaf in ["overlap.list.item", "pre_3.list.item", "lane_index.list.item", "lane_id.list.item"] {
        assert!(encodings(leaf).contains(&BYTE_STREAM_SPLIT), "{leaf}: {:?}", encodings(leaf));
    }
    let vf = encodings("vector_features.list.item.list.item");
    assert!(vf.contains(&PLAIN) && !vf.contains(&BYTE_STREAM_SPLIT), "{vf:?}");

    // Eval's path: the projected columns decode to the same model inputs as the scenes give.
    let mut lanes = Vec::new();
    let mut agents_only = Vec::new();
    for b in htkit::shard::reader::stream_batches(&path, 100, Some(htkit::shard::scenes::EVAL_INPUT_COLUMNS)).unwrap() {
        let b = b.unwrap();
        lanes.extend(htkit::shard::scenes::batch_to_lane_inputs(&b).unwrap());
        agents_only.extend(htkit::shard::scenes::batch_to_scenes(&b, &common::AV1).unwrap());
    }
    assert_eq!(lanes.len(), scenes.len());
    for ((a, l), s) in scenes.iter().zip(&lanes).zip(&agents_only) {
        assert_eq!(*l, htkit::predict::LaneInput::new(a));
        assert_eq!(l.edges.iter().map(Vec::len).sum::<usize>(), 2 * a.relations.edges.iter().map(Vec::len).sum::<usize>());
        assert_eq!((&s.agents, s.vectors.len()), (&a.agents, 0), "without lane_id, no lane vectors are decoded");
        assert!(s.future_tracks.is_empty(), "without the future_track columns, none are decoded");
    }
}

/// Through Arrow, as scenes and as model inputs.
#[test]
fn an_edge_outside_the_scene_is_refused_when_read() {
    let d = data();
    let mut scene = d.scenes[0].clone();
    let v = scene.vectors.len() as u32;
    scene.relations.edges[15].push([0, v + 5]);
    let batch = htkit::shard::scenes::scenes_to_batch(std::slice::from_ref(&scene), &common::AV1);
    let err = htkit::shard::scenes::batch_to_lane_inputs(&batch).unwrap_err().to_string();
    assert!(err.contains(&scene.scene_id) && err.contains(&format!("overlap names vector {}, outside 0..{v}", v + 5)), "{err}");
    let err = htkit::shard::scenes::batch_to_scenes(&batch, &common::AV1).unwrap_err().to_string();
    assert!(err.contains(&format!("overlap edge (0, {}) outside 0..{v}", v + 5)), "{err}");
}

/// Eval's model inputs are the same whatever layout another tool rewrote a shard in (v2 pages,
/// PLAIN, byte-stream-split floats, tiny pages, dictionary, delta, nullable columns), read in
/// batches that straddle the row groups.
#[test]
fn model_inputs_are_the_same_in_every_layout() {
    use htkit::shard::reader::stream_batches;
    use htkit::shard::scenes::{EVAL_INPUT_COLUMNS, batch_to_lane_inputs};
    use parquet::basic::{Compression, Encoding};
    use parquet::file::properties::{WriterProperties, WriterVersion};
    let d = data();
    let dir = common::temp_dir("lane_pages");
    let scenes = &d.scenes[..40];
    let batch = htkit::shard::scenes::scenes_to_batch(scenes, &common::AV1);
    let htkit_path = dir.join("htkit.parquet");
    write_scene_shard(&htkit_path, scenes);
    let want: Vec<htkit::predict::LaneInput> = scenes.iter().map(htkit::predict::LaneInput::new).collect();
    // Some relation lists are empty (rows with no levels but an empty list's).
    assert!(want.iter().any(|l| l.edges.iter().any(Vec::is_empty)));

    let rewrite_batch = |name: &str, batch: &arrow_array::RecordBatch, props: WriterProperties| {
        let path = dir.join(name);
        let mut w = parquet::arrow::ArrowWriter::try_new(std::fs::File::create(&path).unwrap(), batch.schema(), Some(props)).unwrap();
        w.write(batch).unwrap();
        w.close().unwrap();
        path
    };
    let rewrite = |name: &str, props: WriterProperties| rewrite_batch(name, &batch, props);
    let leaf = |r: &str| parquet::schema::types::ColumnPath::new(vec![r.into(), "list".into(), "item".into()]);
    let with_all = |mut b: parquet::file::properties::WriterPropertiesBuilder, e: Encoding| {
        for r in htkit::scene::RELATION_NAMES {
            b = b.set_column_encoding(leaf(r), e);
        }
        b
    };
    let base = || WriterProperties::builder().set_dictionary_enabled(false).set_max_row_group_row_count(Some(13));
    // Tiny pages: a page per row or more.
    let tiny = |b: parquet::file::properties::WriterPropertiesBuilder| b.set_write_batch_size(64).set_data_page_size_limit(256);
    let v2_plain =
        rewrite("v2_plain.parquet", tiny(with_all(base(), Encoding::PLAIN)).set_writer_version(WriterVersion::PARQUET_2_0).build());
    let vectors = ["vector_position", "vector_features"]
        .map(|n| parquet::schema::types::ColumnPath::new(vec![n.into(), "list".into(), "item".into(), "list".into(), "item".into()]));
    let split_floats = |mut b: parquet::file::properties::WriterPropertiesBuilder| {
        for v in &vectors {
            b = b.set_column_encoding(v.clone(), Encoding::BYTE_STREAM_SPLIT);
        }
        b
    };
    let v1_split = rewrite(
        "v1_split.parquet",
        split_floats(tiny(with_all(base(), Encoding::BYTE_STREAM_SPLIT))).set_compression(Compression::ZSTD(Default::default())).build(),
    );
    let dictionary = rewrite("dictionary.parquet", WriterProperties::builder().set_max_row_group_row_count(Some(13)).build());
    let delta = rewrite("delta.parquet", with_all(base(), Encoding::DELTA_BINARY_PACKED).build());
    let mut b = base();
    for v in &vectors {
        b = b.set_column_dictionary_enabled(v.clone(), true);
    }
    let float_dictionary = rewrite("float_dictionary.parquet", b.build());
    // Nullable columns (as a writer that does not keep the schema's non-null would give): one
    // more definition level.
    let fields: Vec<arrow_schema::Field> = batch.schema().fields().iter().map(|f| f.as_ref().clone().with_nullable(true)).collect();
    let nullable_batch =
        arrow_array::RecordBatch::try_new(std::sync::Arc::new(arrow_schema::Schema::new(fields)), batch.columns().to_vec()).unwrap();
    let nullable = rewrite_batch("nullable.parquet", &nullable_batch, base().build());

    for path in [&htkit_path, &v2_plain, &v1_split, &dictionary, &delta, &float_dictionary, &nullable] {
        let mut got = Vec::new();
        // Batches of 7 rows: they straddle the row groups of 13 and 16.
        for b in stream_batches(path, 7, Some(EVAL_INPUT_COLUMNS)).unwrap() {
            got.extend(batch_to_lane_inputs(&b.unwrap()).unwrap());
        }
        assert!(got == want, "{}", path.display());
    }
}
