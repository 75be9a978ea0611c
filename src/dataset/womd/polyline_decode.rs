//! `prost::Message` written by hand for the three messages that hold a Scenario's map points
//! by the thousand ([`LaneCenter`], [`RoadLine`], [`Polygon`]) and for the [`MapFeature`] that
//! holds one of them: each [`MapPoint`] of their polylines is read straight from the buffer's
//! bytes where it lies whole in them and holds nothing unusual, prost's own decoding from the
//! same place anywhere else (see [`super::wire`]), so the points and every error are prost's.
//! A feature whose bytes lie whole in the buffer is read on its own bytes, its points one after
//! the other without prost's field loop. The rest is what `#[derive(prost::Message)]` writes
//! for the same fields, in tag order.

use bytes::{Buf, BufMut};
use prost::DecodeError;
use prost::encoding::{DecodeContext, WireType, bool, double, int32, int64, message, skip_field};

use super::proto::{FeatureData, LaneCenter, MapFeature, MapPoint, Polygon, RoadLine};
use super::wire;

/// An error of field `field` of message `name`, as the derive's `map_err` makes it.
fn at(name: &'static str, field: &'static str) -> impl FnOnce(DecodeError) -> DecodeError {
    move |mut e| {
        e.push(name, field);
        e
    }
}

/// One point of a repeated `MapPoint` field into `points` (field `field` of message `name`).
fn merge_point(
    name: &'static str,
    field: &'static str,
    wire_type: WireType,
    points: &mut Vec<MapPoint>,
    buf: &mut impl Buf,
    ctx: DecodeContext,
) -> Result<(), DecodeError> {
    if wire_type == WireType::LengthDelimited
        && let Some((point, used)) = point_in(buf.chunk())
    {
        points.push(point);
        buf.advance(used);
        return Ok(());
    }
    message::merge_repeated(wire_type, points, buf, ctx).map_err(at(name, field))
}

/// A length-delimited [`MapPoint`] at the start of `bytes` and the bytes it takes; None where
/// prost should decide.
fn point_in(bytes: &[u8]) -> Option<(MapPoint, usize)> {
    // The layout every writer gives a full point: 27 bytes of x, y and z, in field order.
    // (Length 27; keys 0x09, 0x11, 0x19: fields 1, 2, 3 as 64-bit.) z is not read.
    if let Some(b) = bytes.first_chunk::<28>()
        && (b[0], b[1], b[10], b[19]) == (27, 0x09, 0x11, 0x19)
    {
        let double = |at: usize| wire::at(b, at).map(f64::from_le_bytes);
        return Some((MapPoint { x: double(2), y: double(11) }, 28));
    }
    let (mut p, used) = wire::delimited(bytes)?;
    let mut point = MapPoint::default();
    while !p.is_empty() {
        match wire::key(&mut p)? {
            (1, 1) => point.x = Some(f64::from_le_bytes(wire::take(&mut p)?)),
            (2, 1) => point.y = Some(f64::from_le_bytes(wire::take(&mut p)?)),
            // A declared field in another wire type: prost's error.
            (1 | 2, _) => return None,
            (_, wire_type) => wire::skip(&mut p, wire_type)?,
        }
    }
    Some((point, used))
}

/// The messages of a feature that hold its points, with their point field's tag.
trait WithPoints: prost::Message + Default {
    const POINTS: u32;
    fn points(&mut self) -> &mut Vec<MapPoint>;
}

impl WithPoints for LaneCenter {
    const POINTS: u32 = 8;
    fn points(&mut self) -> &mut Vec<MapPoint> {
        &mut self.polyline
    }
}

impl WithPoints for RoadLine {
    const POINTS: u32 = 2;
    fn points(&mut self) -> &mut Vec<MapPoint> {
        &mut self.polyline
    }
}

impl WithPoints for Polygon {
    const POINTS: u32 = 1;
    fn points(&mut self) -> &mut Vec<MapPoint> {
        &mut self.polygon
    }
}

/// A length-delimited `M` at the start of `bytes` and the bytes it takes, read on its own
/// bytes: its points by [`point_in`] one after the other, every other field by `M`'s own
/// `merge_field`. None where the message runs past `bytes` or anything fails: prost's
/// `message::merge` then reads it from the same place and says why. (The recursion limit is not
/// counted down for the one level: WOMD's messages nest four deep, prost's limit is 100.)
fn with_points_in<M: WithPoints>(bytes: &[u8], ctx: &DecodeContext) -> Option<(M, usize)> {
    let (mut body, used) = wire::delimited(bytes)?;
    let mut m = M::default();
    while !body.is_empty() {
        let (tag, wire_type) = prost::encoding::decode_key(&mut body).ok()?;
        if tag == M::POINTS
            && wire_type == WireType::LengthDelimited
            && let Some((point, n)) = point_in(body)
        {
            m.points().push(point);
            body = &body[n..];
        } else {
            m.merge_field(tag, wire_type, &mut body, ctx.clone()).ok()?;
        }
    }
    Some((m, used))
}

impl prost::Message for MapFeature {
    fn encode_raw(&self, buf: &mut impl BufMut) {
        if let Some(v) = &self.id {
            int64::encode(1, v, buf);
        }
        if let Some(data) = &self.feature_data {
            data.encode(buf);
        }
    }

    fn merge_field(&mut self, tag: u32, wire_type: WireType, buf: &mut impl Buf, ctx: DecodeContext) -> Result<(), DecodeError> {
        const NAME: &str = "MapFeature";
        match tag {
            1 => int64::merge(wire_type, self.id.get_or_insert_with(Default::default), buf, ctx).map_err(at(NAME, "id")),
            3 | 4 | 5 | 7 | 8 | 9 | 10 => {
                // A feature of the kind already held merges into it (prost's oneof): prost does that.
                let held = self.feature_data.as_ref().is_some_and(|d| feature_tag(d) == tag);
                if wire_type == WireType::LengthDelimited && !held {
                    let bytes = buf.chunk();
                    let read = match tag {
                        3 => with_points_in(bytes, &ctx).map(|(m, n)| (FeatureData::Lane(m), n)),
                        4 => with_points_in(bytes, &ctx).map(|(m, n)| (FeatureData::RoadLine(m), n)),
                        5 => with_points_in(bytes, &ctx).map(|(m, n)| (FeatureData::RoadEdge(m), n)),
                        8 => with_points_in(bytes, &ctx).map(|(m, n)| (FeatureData::Crosswalk(m), n)),
                        9 => with_points_in(bytes, &ctx).map(|(m, n)| (FeatureData::SpeedBump(m), n)),
                        10 => with_points_in(bytes, &ctx).map(|(m, n)| (FeatureData::Driveway(m), n)),
                        _ => None,
                    };
                    if let Some((data, used)) = read {
                        self.feature_data = Some(data);
                        buf.advance(used);
                        return Ok(());
                    }
                }
                FeatureData::merge(&mut self.feature_data, tag, wire_type, buf, ctx).map_err(at(NAME, "feature_data"))
            }
            _ => skip_field(wire_type, tag, buf, ctx),
        }
    }

    fn encoded_len(&self) -> usize {
        self.id.as_ref().map_or(0, |v| int64::encoded_len(1, v)) + self.feature_data.as_ref().map_or(0, FeatureData::encoded_len)
    }

    fn clear(&mut self) {
        *self = MapFeature::default();
    }
}

/// The field number of a feature's kind.
fn feature_tag(data: &FeatureData) -> u32 {
    match data {
        FeatureData::Lane(_) => 3,
        FeatureData::RoadLine(_) => 4,
        FeatureData::RoadEdge(_) => 5,
        FeatureData::StopSign(_) => 7,
        FeatureData::Crosswalk(_) => 8,
        FeatureData::SpeedBump(_) => 9,
        FeatureData::Driveway(_) => 10,
    }
}

impl prost::Message for LaneCenter {
    fn encode_raw(&self, buf: &mut impl BufMut) {
        if let Some(v) = &self.speed_limit_mph {
            double::encode(1, v, buf);
        }
        if let Some(v) = &self.r#type {
            int32::encode(2, v, buf);
        }
        if let Some(v) = &self.interpolating {
            bool::encode(3, v, buf);
        }
        message::encode_repeated(8, &self.polyline, buf);
        int64::encode_packed(9, &self.entry_lanes, buf);
        int64::encode_packed(10, &self.exit_lanes, buf);
        message::encode_repeated(11, &self.left_neighbors, buf);
        message::encode_repeated(12, &self.right_neighbors, buf);
        message::encode_repeated(13, &self.left_boundaries, buf);
        message::encode_repeated(14, &self.right_boundaries, buf);
    }

    fn merge_field(&mut self, tag: u32, wire_type: WireType, buf: &mut impl Buf, ctx: DecodeContext) -> Result<(), DecodeError> {
        const NAME: &str = "LaneCenter";
        match tag {
            1 => double::merge(wire_type, self.speed_limit_mph.get_or_insert_with(Default::default), buf, ctx)
                .map_err(at(NAME, "speed_limit_mph")),
            2 => int32::merge(wire_type, self.r#type.get_or_insert_with(Default::default), buf, ctx).map_err(at(NAME, "r#type")),
            3 => {
                bool::merge(wire_type, self.interpolating.get_or_insert_with(Default::default), buf, ctx).map_err(at(NAME, "interpolating"))
            }
            8 => merge_point(NAME, "polyline", wire_type, &mut self.polyline, buf, ctx),
            9 => int64::merge_repeated(wire_type, &mut self.entry_lanes, buf, ctx).map_err(at(NAME, "entry_lanes")),
            10 => int64::merge_repeated(wire_type, &mut self.exit_lanes, buf, ctx).map_err(at(NAME, "exit_lanes")),
            11 => message::merge_repeated(wire_type, &mut self.left_neighbors, buf, ctx).map_err(at(NAME, "left_neighbors")),
            12 => message::merge_repeated(wire_type, &mut self.right_neighbors, buf, ctx).map_err(at(NAME, "right_neighbors")),
            13 => message::merge_repeated(wire_type, &mut self.left_boundaries, buf, ctx).map_err(at(NAME, "left_boundaries")),
            14 => message::merge_repeated(wire_type, &mut self.right_boundaries, buf, ctx).map_err(at(NAME, "right_boundaries")),
            _ => skip_field(wire_type, tag, buf, ctx),
        }
    }

    fn encoded_len(&self) -> usize {
        self.speed_limit_mph.as_ref().map_or(0, |v| double::encoded_len(1, v))
            + self.r#type.as_ref().map_or(0, |v| int32::encoded_len(2, v))
            + self.interpolating.as_ref().map_or(0, |v| bool::encoded_len(3, v))
            + message::encoded_len_repeated(8, &self.polyline)
            + int64::encoded_len_packed(9, &self.entry_lanes)
            + int64::encoded_len_packed(10, &self.exit_lanes)
            + message::encoded_len_repeated(11, &self.left_neighbors)
            + message::encoded_len_repeated(12, &self.right_neighbors)
            + message::encoded_len_repeated(13, &self.left_boundaries)
            + message::encoded_len_repeated(14, &self.right_boundaries)
    }

    fn clear(&mut self) {
        *self = LaneCenter::default();
    }
}

impl prost::Message for RoadLine {
    fn encode_raw(&self, buf: &mut impl BufMut) {
        if let Some(v) = &self.r#type {
            int32::encode(1, v, buf);
        }
        message::encode_repeated(2, &self.polyline, buf);
    }

    fn merge_field(&mut self, tag: u32, wire_type: WireType, buf: &mut impl Buf, ctx: DecodeContext) -> Result<(), DecodeError> {
        const NAME: &str = "RoadLine";
        match tag {
            1 => int32::merge(wire_type, self.r#type.get_or_insert_with(Default::default), buf, ctx).map_err(at(NAME, "r#type")),
            2 => merge_point(NAME, "polyline", wire_type, &mut self.polyline, buf, ctx),
            _ => skip_field(wire_type, tag, buf, ctx),
        }
    }

    fn encoded_len(&self) -> usize {
        self.r#type.as_ref().map_or(0, |v| int32::encoded_len(1, v)) + message::encoded_len_repeated(2, &self.polyline)
    }

    fn clear(&mut self) {
        *self = RoadLine::default();
    }
}

impl prost::Message for Polygon {
    fn encode_raw(&self, buf: &mut impl BufMut) {
        message::encode_repeated(1, &self.polygon, buf);
    }

    fn merge_field(&mut self, tag: u32, wire_type: WireType, buf: &mut impl Buf, ctx: DecodeContext) -> Result<(), DecodeError> {
        match tag {
            1 => merge_point("Polygon", "polygon", wire_type, &mut self.polygon, buf, ctx),
            _ => skip_field(wire_type, tag, buf, ctx),
        }
    }

    fn encoded_len(&self) -> usize {
        message::encoded_len_repeated(1, &self.polygon)
    }

    fn clear(&mut self) {
        self.polygon.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::super::proto::{BoundarySegment, LaneNeighbor};
    use super::*;
    use prost::Message;

    /// prost's own decoding of the same fields (what the derive does; named as the messages
    /// are, since prost's errors name them).
    mod derived {
        use super::super::super::proto::{BoundarySegment, LaneNeighbor, MapPoint};

        #[derive(Clone, PartialEq, prost::Message)]
        pub struct LaneCenter {
            #[prost(double, optional, tag = "1")]
            pub speed_limit_mph: Option<f64>,
            #[prost(int32, optional, tag = "2")]
            pub r#type: Option<i32>,
            #[prost(bool, optional, tag = "3")]
            pub interpolating: Option<bool>,
            #[prost(message, repeated, tag = "8")]
            pub polyline: Vec<MapPoint>,
            #[prost(int64, repeated, packed = "true", tag = "9")]
            pub entry_lanes: Vec<i64>,
            #[prost(int64, repeated, packed = "true", tag = "10")]
            pub exit_lanes: Vec<i64>,
            #[prost(message, repeated, tag = "13")]
            pub left_boundaries: Vec<BoundarySegment>,
            #[prost(message, repeated, tag = "14")]
            pub right_boundaries: Vec<BoundarySegment>,
            #[prost(message, repeated, tag = "11")]
            pub left_neighbors: Vec<LaneNeighbor>,
            #[prost(message, repeated, tag = "12")]
            pub right_neighbors: Vec<LaneNeighbor>,
        }

        #[derive(Clone, PartialEq, prost::Message)]
        pub struct RoadLine {
            #[prost(int32, optional, tag = "1")]
            pub r#type: Option<i32>,
            #[prost(message, repeated, tag = "2")]
            pub polyline: Vec<MapPoint>,
        }

        #[derive(Clone, PartialEq, prost::Message)]
        pub struct Polygon {
            #[prost(message, repeated, tag = "1")]
            pub polygon: Vec<MapPoint>,
        }

        #[derive(Clone, PartialEq, prost::Message)]
        pub struct MapFeature {
            #[prost(int64, optional, tag = "1")]
            pub id: Option<i64>,
            #[prost(oneof = "FeatureData", tags = "3, 4, 5, 7, 8, 9, 10")]
            pub feature_data: Option<FeatureData>,
        }

        #[derive(Clone, PartialEq, prost::Oneof)]
        pub enum FeatureData {
            #[prost(message, tag = "3")]
            Lane(LaneCenter),
            #[prost(message, tag = "4")]
            RoadLine(RoadLine),
            #[prost(message, tag = "5")]
            RoadEdge(RoadLine),
            #[prost(message, tag = "7")]
            StopSign(super::super::super::proto::StopSign),
            #[prost(message, tag = "8")]
            Crosswalk(Polygon),
            #[prost(message, tag = "9")]
            SpeedBump(Polygon),
            #[prost(message, tag = "10")]
            Driveway(Polygon),
        }
    }

    /// Ours as the derive's (the same fields).
    fn derived_feature(f: &MapFeature) -> derived::MapFeature {
        let road = |r: &RoadLine| derived::RoadLine { r#type: r.r#type, polyline: r.polyline.clone() };
        let polygon = |p: &Polygon| derived::Polygon { polygon: p.polygon.clone() };
        derived::MapFeature {
            id: f.id,
            feature_data: f.feature_data.as_ref().map(|d| match d {
                FeatureData::Lane(l) => derived::FeatureData::Lane(derived_lane(l)),
                FeatureData::RoadLine(r) => derived::FeatureData::RoadLine(road(r)),
                FeatureData::RoadEdge(r) => derived::FeatureData::RoadEdge(road(r)),
                FeatureData::StopSign(s) => derived::FeatureData::StopSign(s.clone()),
                FeatureData::Crosswalk(p) => derived::FeatureData::Crosswalk(polygon(p)),
                FeatureData::SpeedBump(p) => derived::FeatureData::SpeedBump(polygon(p)),
                FeatureData::Driveway(p) => derived::FeatureData::Driveway(polygon(p)),
            }),
        }
    }

    fn same_feature(bytes: &[u8]) {
        let ours = MapFeature::decode(bytes).map(|f| derived_feature(&f)).map_err(|e| e.to_string());
        assert_eq!(ours, derived::MapFeature::decode(bytes).map_err(|e| e.to_string()), "feature, bytes {bytes:?}");
    }

    fn lane() -> LaneCenter {
        LaneCenter {
            speed_limit_mph: Some(25.0),
            r#type: Some(2),
            interpolating: Some(true),
            polyline: (0..6).map(|i| MapPoint { x: Some(100.0 + f64::from(i)), y: (i != 3).then_some(-5.5 * f64::from(i)) }).collect(),
            entry_lanes: vec![3, 400_000],
            exit_lanes: vec![-1],
            left_boundaries: vec![BoundarySegment {
                lane_start_index: Some(0),
                lane_end_index: Some(5),
                boundary_feature_id: Some(9),
                boundary_type: Some(1),
            }],
            right_boundaries: vec![],
            left_neighbors: vec![LaneNeighbor { feature_id: Some(12), self_start_index: Some(1), ..Default::default() }],
            right_neighbors: vec![LaneNeighbor::default()],
        }
    }

    fn derived_lane(l: &LaneCenter) -> derived::LaneCenter {
        derived::LaneCenter {
            speed_limit_mph: l.speed_limit_mph,
            r#type: l.r#type,
            interpolating: l.interpolating,
            polyline: l.polyline.clone(),
            entry_lanes: l.entry_lanes.clone(),
            exit_lanes: l.exit_lanes.clone(),
            left_boundaries: l.left_boundaries.clone(),
            right_boundaries: l.right_boundaries.clone(),
            left_neighbors: l.left_neighbors.clone(),
            right_neighbors: l.right_neighbors.clone(),
        }
    }

    fn same(bytes: &[u8]) {
        let ours = LaneCenter::decode(bytes).map(|l| derived_lane(&l)).map_err(|e| e.to_string());
        assert_eq!(ours, derived::LaneCenter::decode(bytes).map_err(|e| e.to_string()), "lane, bytes {bytes:?}");
        let ours = RoadLine::decode(bytes).map(|r| (r.r#type, r.polyline)).map_err(|e| e.to_string());
        let theirs = derived::RoadLine::decode(bytes).map(|r| (r.r#type, r.polyline)).map_err(|e| e.to_string());
        assert_eq!(ours, theirs, "road line, bytes {bytes:?}");
        let ours = Polygon::decode(bytes).map(|p| p.polygon).map_err(|e| e.to_string());
        assert_eq!(ours, derived::Polygon::decode(bytes).map(|p| p.polygon).map_err(|e| e.to_string()), "polygon, bytes {bytes:?}");
    }

    #[test]
    fn the_messages_encode_and_read_as_prost_does_whole_and_cut_anywhere() {
        let l = lane();
        let bytes = l.encode_to_vec();
        assert_eq!(bytes, derived_lane(&l).encode_to_vec());
        assert_eq!(LaneCenter::decode(&bytes[..]).ok(), Some(l.clone()));
        let road = RoadLine { r#type: Some(6), polyline: l.polyline.clone() };
        let road_bytes = road.encode_to_vec();
        assert_eq!(road_bytes, derived::RoadLine { r#type: road.r#type, polyline: road.polyline.clone() }.encode_to_vec());
        assert_eq!(RoadLine::decode(&road_bytes[..]).ok(), Some(road));
        let polygon = Polygon { polygon: l.polyline.clone() };
        let polygon_bytes = polygon.encode_to_vec();
        assert_eq!(polygon_bytes, derived::Polygon { polygon: polygon.polygon.clone() }.encode_to_vec());
        assert_eq!(Polygon::decode(&polygon_bytes[..]).ok(), Some(polygon));
        for b in [&bytes, &road_bytes, &polygon_bytes] {
            for cut in 0..=b.len() {
                same(&b[..cut]);
            }
        }
    }

    /// A feature read on its own bytes (its points in one run) decodes as prost's derive: each
    /// kind, full points among others, a kind given twice (merged), a kind replaced by
    /// another, whole and cut at every byte.
    #[test]
    fn features_read_as_prost_reads_them_whole_and_cut_anywhere() {
        let key = |tag: u32, wire: u8| (tag << 3) as u8 | wire;
        let framed = |tag: u32, body: &[u8]| {
            let mut b = vec![key(tag, 2)];
            prost::encoding::encode_varint(body.len() as u64, &mut b);
            b.extend_from_slice(body);
            b
        };
        let double = |tag: u32, v: f64| [&[key(tag, 1)][..], &v.to_le_bytes()].concat();
        let full = |tag: u32, i: f64| framed(tag, &[double(1, 1.5 * i), double(2, -2.0 * i), double(3, 0.5)].concat());
        // A lane: its fields, and full points before, among and after its short ones.
        let lane_body = [full(8, 1.0), lane().encode_to_vec(), full(8, 2.0), full(8, 3.0)].concat();
        let road = [RoadLine { r#type: Some(7), polyline: vec![] }.encode_to_vec(), full(2, 4.0), full(2, 5.0)].concat();
        let polygon = [full(1, 6.0), Polygon { polygon: lane().polyline }.encode_to_vec(), full(1, 7.0)].concat();
        let stop =
            super::super::proto::StopSign { lane: vec![4, 5], position: Some(MapPoint { x: Some(1.0), y: Some(2.0) }) }.encode_to_vec();
        let id = [key(1, 0), 42].to_vec();
        let features = [
            [&id[..], &framed(3, &lane_body)].concat(),
            [framed(4, &road), id.clone()].concat(),
            framed(5, &road),
            framed(7, &stop),
            framed(8, &polygon),
            framed(9, &polygon),
            [&id[..], &framed(10, &polygon)].concat(),
            // the same kind twice merges; another kind replaces
            [framed(3, &lane_body), framed(3, &lane_body)].concat(),
            [framed(3, &lane_body), framed(8, &polygon)].concat(),
        ];
        for f in &features {
            let ours = MapFeature::decode(&f[..]).unwrap();
            assert!(ours.feature_data.is_some(), "{ours:?}");
            for cut in 0..=f.len() {
                same_feature(&f[..cut]);
            }
        }
        let read = MapFeature::decode(&features[0][..]).unwrap();
        let Some(FeatureData::Lane(l)) = &read.feature_data else { panic!("{read:?}") };
        assert_eq!(
            (read.id, l.polyline.len(), l.polyline[0], l.polyline[8]),
            (Some(42), 9, MapPoint { x: Some(1.5), y: Some(-2.0) }, MapPoint { x: Some(4.5), y: Some(-6.0) })
        );
        let twice = MapFeature::decode(&features[7][..]).unwrap();
        assert!(matches!(&twice.feature_data, Some(FeatureData::Lane(l)) if l.polyline.len() == 18));
        // A full point that runs past its lane: prost's error.
        let mut past = framed(3, &full(8, 1.0));
        past[1] = 20;
        same_feature(&past);
        assert!(MapFeature::decode(&past[..]).is_err());
    }

    #[test]
    fn unusual_points_read_as_prost_reads_them() {
        let key = |tag: u8, wire: u8| (tag << 3) | wire;
        let mut x = vec![key(1, 1)];
        x.extend_from_slice(&2.5f64.to_le_bytes());
        let points: Vec<Vec<u8>> = vec![
            // z skipped (as a double, and in other wire types), unknown fields, x twice
            [&x[..], &[key(3, 1)], &[0; 8], &[key(3, 0), 5, key(3, 2), 1, 7, key(3, 5), 0, 0, 0, 0], &x[..]].concat(),
            // a declared field in the wrong wire type, a group, an invalid wire type, tag 0
            vec![key(1, 5), 0, 0, 0, 0],
            vec![key(2, 0), 1],
            vec![key(3, 3), key(3, 4)],
            vec![key(3, 7)],
            vec![0, 0],
            [&[key(3, 0)][..], &[0xff; 9], &[0x01]].concat(),
            // a point that runs past its message
            vec![key(1, 1), 0, 0],
        ];
        for point in points {
            for tag in [1u8, 2, 8] {
                let mut bytes = vec![key(tag, 2), point.len() as u8];
                bytes.extend_from_slice(&point);
                same(&bytes);
                // the point's length says more than there is
                same(&[&[key(tag, 2), point.len() as u8 + 3][..], &point].concat());
            }
        }
        // The layout every writer gives a full point (x, y, z in field order, 27 bytes), read
        // without the field loop: whole, cut anywhere, two in a row, and its near misses in
        // the field loop (another order, z in another wire type, x twice).
        let double = |tag: u8, v: f64| [&[key(tag, 1)][..], &v.to_le_bytes()].concat();
        let full = [double(1, 10.25), double(2, -3.5), double(3, 7.0)].concat();
        assert_eq!(full.len(), 27);
        let framed = [&[key(8, 2), 27][..], &full].concat();
        same(&framed);
        same(&[&framed[..], &framed[..]].concat());
        for cut in 0..framed.len() {
            same(&framed[..cut]);
        }
        assert_eq!(point_in(&framed[1..]), Some((MapPoint { x: Some(10.25), y: Some(-3.5) }, 28)));
        let near_misses = [
            [double(2, -3.5), double(1, 10.25), double(3, 7.0)].concat(),
            [double(1, 10.25), double(2, -3.5), double(1, 7.0)].concat(),
            [double(1, 10.25), double(2, -3.5), vec![key(3, 0), 1, 0, 0, 0, 0, 0, 0, 0]].concat(),
        ];
        for point in near_misses {
            assert_eq!(point.len(), 27);
            for tag in [1u8, 2, 8] {
                same(&[&[key(tag, 2), 27][..], &point].concat());
            }
        }
        // points in another wire type
        same(&[key(8, 0), 1]);
        same(&[key(2, 5), 1, 2, 3, 4]);
    }
}
