//! Vector-map reader: bad maps get clear errors, bad lanes are dropped and listed.

mod common;

use common::{lane, toy_map_xml};
use htkit::dataset::av1::xml::parse_city_map;
use htkit::rejection::RejectKind;
use std::path::Path;

fn parse(xml: &str) -> Result<htkit::map::LaneMap, htkit::dataset::av1::xml::MapError> {
    parse_city_map(xml.as_bytes(), Path::new("m.xml"), "PIT", 1.0)
}

#[test]
fn malformed_xml_fails_with_file_and_line() {
    let good = toy_map_xml(&[lane(1, &[[0.0, 0.0], [1.0, 0.0]])]);
    let broken = good.replace("<way lane_id=\"1\">", "<way lane_id=\"1\"");
    let e = parse(&broken).unwrap_err();
    assert_eq!(e.path, Path::new("m.xml"));
    assert!(e.line.is_some(), "{e}");
    assert!(e.to_string().contains("m.xml:"), "{e}");

    let e = parse(&good.replace("x=\"1\"", "x=\"east\"")).unwrap_err();
    assert_eq!(e.line, Some(3), "{e}");
    assert!(e.message.contains("east"), "{e}");

    let e = parse(&good.replace("v=\"NONE\"", "v=\"UP\"")).unwrap_err();
    assert!(e.message.contains("turn_direction"), "{e}");

    let e = parse("<osm><node id=\"0\" x=\"0\" y=\"0\"/></osm>").unwrap_err();
    assert!(e.message.contains("ArgoverseVectorMap"), "{e}");
    assert!(parse("").is_err());
    let cut = &good[..good.find("</way>").unwrap()];
    assert!(parse(cut).is_err(), "a file cut inside a way is an error");
}

#[test]
fn a_way_naming_a_missing_node_drops_that_lane_only() {
    let xml = toy_map_xml(&[lane(1, &[[0.0, 0.0], [1.0, 0.0]]), lane(2, &[[5.0, 0.0], [6.0, 0.0]])])
        .replace("<nd ref=\"3\" />", "<nd ref=\"77\" />");
    let map = parse(&xml).unwrap();
    assert_eq!(map.lanes.len(), 1);
    assert_eq!(map.lanes[0].id, 1);
    assert_eq!(map.rejections.len(), 1);
    let r = &map.rejections[0];
    assert_eq!((r.kind, r.lane_id), (RejectKind::MissingNode, Some(2)));
    assert!(r.message.contains("77"));
    assert!(r.line.is_some());
}

#[test]
fn a_way_with_one_node_is_dropped() {
    let map = parse(&toy_map_xml(&[lane(1, &[[0.0, 0.0], [1.0, 0.0]]), lane(2, &[[5.0, 0.0]])])).unwrap();
    assert_eq!(map.lanes.len(), 1);
    assert_eq!(map.rejections[0].kind, RejectKind::DegenerateLane);
    assert_eq!(map.rejections[0].lane_id, Some(2));
}

#[test]
fn a_node_beyond_the_coordinate_bound_fails_with_its_line() {
    let good = toy_map_xml(&[lane(1, &[[0.0, 0.0], [1.0, 0.0]])]);
    // 1e39 is finite in float64 and inf in the float32 of a shard: refused, not written.
    for (far, shown) in [("1e39", "1e39"), ("-20000000", "-20000000")] {
        let e = parse(&good.replace("x=\"1\"", &format!("x=\"{far}\""))).unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
        assert_eq!(e.message, format!("<node> attribute x=`{shown}` is outside ±1e7 m (not a position)"), "{e}");
    }
    assert!(parse(&good.replace("x=\"1\"", "x=\"9999999\"")).is_ok());
}
