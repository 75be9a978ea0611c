//! [`Track`]'s `prost::Message`, written by hand for the one message a Scenario holds by the
//! thousand: its [`ObjectState`]s (one per step, ~90 per track). Each state is read straight
//! from the buffer's bytes where it lies whole in them and holds nothing unusual; anything else
//! (a wrong wire type, a group, a varint of ten bytes, a state that runs past the buffer's
//! contiguous bytes) goes to prost's own decoding from the same place, so the result and every
//! error are prost's. The rest is what `#[derive(prost::Message)]` writes for the same fields.

use bytes::{Buf, BufMut};
use prost::DecodeError;
use prost::encoding::{DecodeContext, WireType, int32, message, skip_field};

use super::proto::{ObjectState, Track};
use super::wire;

/// The states one track is given room for at its first (WOMD: 91 steps, 11 + 80).
const STATES_PER_TRACK: usize = 91;

impl prost::Message for Track {
    fn encode_raw(&self, buf: &mut impl BufMut) {
        if let Some(v) = &self.id {
            int32::encode(1, v, buf);
        }
        if let Some(v) = &self.object_type {
            int32::encode(2, v, buf);
        }
        for state in &self.states {
            message::encode(3, state, buf);
        }
    }

    fn merge_field(&mut self, tag: u32, wire_type: WireType, buf: &mut impl Buf, ctx: DecodeContext) -> Result<(), DecodeError> {
        let at = |field: &'static str| {
            move |mut e: DecodeError| {
                e.push("Track", field);
                e
            }
        };
        match tag {
            1 => int32::merge(wire_type, self.id.get_or_insert_with(Default::default), buf, ctx).map_err(at("id")),
            2 => int32::merge(wire_type, self.object_type.get_or_insert_with(Default::default), buf, ctx).map_err(at("object_type")),
            3 => {
                if self.states.capacity() == 0 {
                    self.states.reserve(STATES_PER_TRACK);
                }
                if wire_type == WireType::LengthDelimited
                    && let Some((state, used)) = state_in(buf.chunk())
                {
                    self.states.push(state);
                    buf.advance(used);
                    return Ok(());
                }
                message::merge_repeated(wire_type, &mut self.states, buf, ctx).map_err(at("states"))
            }
            _ => skip_field(wire_type, tag, buf, ctx),
        }
    }

    fn encoded_len(&self) -> usize {
        self.id.as_ref().map_or(0, |v| int32::encoded_len(1, v))
            + self.object_type.as_ref().map_or(0, |v| int32::encoded_len(2, v))
            + message::encoded_len_repeated(3, &self.states)
    }

    fn clear(&mut self) {
        self.id = None;
        self.object_type = None;
        self.states.clear();
    }
}

/// A length-delimited [`ObjectState`] at the start of `bytes` and the bytes it takes, length
/// prefix included; None where prost should decide (see the module's note).
fn state_in(bytes: &[u8]) -> Option<(ObjectState, usize)> {
    let (body, used) = wire::delimited(bytes)?;
    Some((state(body)?, used))
}

/// The fields of one [`ObjectState`], as prost reads them (the last of a repeated field wins,
/// unknown fields skipped); None where prost would fail or where this reader does not go.
fn state(mut p: &[u8]) -> Option<ObjectState> {
    let mut s = ObjectState::default();
    while !p.is_empty() {
        match wire::key(&mut p)? {
            (2, 1) => s.center_x = Some(f64::from_le_bytes(wire::take(&mut p)?)),
            (3, 1) => s.center_y = Some(f64::from_le_bytes(wire::take(&mut p)?)),
            (5, 5) => s.length = Some(f32::from_le_bytes(wire::take(&mut p)?)),
            (6, 5) => s.width = Some(f32::from_le_bytes(wire::take(&mut p)?)),
            (8, 5) => s.heading = Some(f32::from_le_bytes(wire::take(&mut p)?)),
            (9, 5) => s.velocity_x = Some(f32::from_le_bytes(wire::take(&mut p)?)),
            (10, 5) => s.velocity_y = Some(f32::from_le_bytes(wire::take(&mut p)?)),
            (11, 0) => s.valid = Some(wire::next_varint(&mut p)? != 0),
            // A declared field in another wire type: prost's error.
            (2 | 3 | 5 | 6 | 8 | 9 | 10 | 11, _) => return None,
            (_, wire_type) => wire::skip(&mut p, wire_type)?,
        }
    }
    Some(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message;

    fn full_state(i: u32) -> ObjectState {
        ObjectState {
            center_x: Some(1000.0 + f64::from(i) * 0.37),
            center_y: Some(-2000.0 - f64::from(i) * 0.11),
            length: Some(4.5),
            width: Some(1.9),
            heading: Some(0.25 * i as f32),
            velocity_x: Some(3.0),
            velocity_y: Some(-0.5),
            valid: Some(!i.is_multiple_of(3)),
        }
    }

    /// prost's own decoding of a Track's bytes, field by field (what the derive would do; named
    /// `Track` too, since prost's errors name the message).
    mod derived {
        use super::ObjectState;

        #[derive(Clone, PartialEq, prost::Message)]
        pub struct Track {
            #[prost(int32, optional, tag = "1")]
            pub id: Option<i32>,
            #[prost(int32, optional, tag = "2")]
            pub object_type: Option<i32>,
            #[prost(message, repeated, tag = "3")]
            pub states: Vec<ObjectState>,
        }
    }

    fn same(bytes: &[u8]) {
        let ours = Track::decode(bytes).map(|t| (t.id, t.object_type, t.states)).map_err(|e| e.to_string());
        let theirs = derived::Track::decode(bytes).map(|t| (t.id, t.object_type, t.states)).map_err(|e| e.to_string());
        assert_eq!(ours, theirs, "bytes {bytes:?}");
    }

    #[test]
    fn a_track_reads_as_prost_reads_it_whole_and_cut_anywhere() {
        let mut states: Vec<ObjectState> = (0..5).map(full_state).collect();
        states.push(ObjectState { center_x: Some(1.0), valid: None, ..Default::default() });
        states.push(ObjectState::default());
        let track = Track { id: Some(-7), object_type: Some(1), states };
        let bytes = track.encode_to_vec();
        assert_eq!(bytes, derived::Track { id: track.id, object_type: track.object_type, states: track.states.clone() }.encode_to_vec());
        assert_eq!(Track::decode(&bytes[..]).ok(), Some(track));
        for cut in 0..bytes.len() {
            same(&bytes[..cut]);
        }
    }

    #[test]
    fn unusual_states_read_as_prost_reads_them() {
        let key = |tag: u8, wire: u8| (tag << 3) | wire;
        let wrap = |state: &[u8]| {
            let mut b = vec![key(3, 2), state.len() as u8];
            b.extend_from_slice(state);
            b
        };
        let mut x = vec![key(2, 1)];
        x.extend_from_slice(&1.5f64.to_le_bytes());
        let cases: Vec<Vec<u8>> = vec![
            // z (4, double) and height (7, float) skipped; an unknown varint, bytes, fixed32.
            wrap(
                &[
                    &x[..],
                    &[key(4, 1)],
                    &[0; 8],
                    &[key(7, 5)],
                    &[0; 4],
                    &[key(12, 0), 0x96, 0x01],
                    &[key(13, 2), 2, 9, 9],
                    &[key(14, 5), 1, 2, 3, 4],
                ]
                .concat(),
            ),
            // a field twice: the last wins; valid as a varint of two bytes
            wrap(&[&x[..], &x[..], &[key(11, 0), 0x80, 0x01]].concat()),
            // a declared field in the wrong wire type
            wrap(&[key(2, 5), 0, 0, 0, 0]),
            wrap(&[key(11, 2), 0]),
            // a group, an invalid wire type, tag 0, a ten-byte varint
            wrap(&[key(15, 3), key(15, 4)]),
            wrap(&[key(15, 6)]),
            wrap(&[0, 0]),
            wrap(&[&[key(11, 0)][..], &[0xff; 9], &[0x01]].concat()),
            wrap(&[&[key(11, 0)][..], &[0xff; 9], &[0x02]].concat()),
            // a state whose length runs past the track
            vec![key(3, 2), 200, key(2, 1)],
            // states in another wire type
            vec![key(3, 0), 1],
        ];
        for bytes in cases {
            same(&bytes);
        }
    }
}
