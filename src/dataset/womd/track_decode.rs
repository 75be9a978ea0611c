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
    if let Some(read) = fixed_state(bytes) {
        return Some(read);
    }
    let (body, used) = wire::delimited(bytes)?;
    Some((state(body)?, used))
}

/// The keys of a state's ten fields, in field order, each followed by its value (center x, y,
/// z doubles; length, width, height, heading, velocity x, y floats; valid a varint): 59 bytes.
const STATE_KEYS: [u8; 10] = [0x11, 0x19, 0x21, 0x2d, 0x35, 0x3d, 0x45, 0x4d, 0x55, 0x58];

/// A state in one of the layouts its writers give it, read at fixed offsets: all ten fields
/// (59 bytes) in field order (WOMD's own records) or in reverse order (the `womd_scenario_input`
/// flavour), or an unobserved step's z and valid alone (11 bytes) either way; valid a one-byte
/// varint. None for anything else: [`state`] reads it field by field.
fn fixed_state(bytes: &[u8]) -> Option<(ObjectState, usize)> {
    let (&len, rest) = bytes.split_first()?;
    let b = rest.get(..usize::from(len))?;
    let double = |at: usize| wire::at(b, at).map(f64::from_le_bytes);
    let float = |at: usize| wire::at(b, at).map(f32::from_le_bytes);
    let valid = |at: usize| (b[at] < 0x80).then_some(b[at] != 0);
    // The offsets of the keys (each value follows its key): a double takes 9 bytes with its key,
    // a float 5, valid 2.
    const FORWARD: [usize; 10] = [0, 9, 18, 27, 32, 37, 42, 47, 52, 57];
    const REVERSE: [usize; 10] = [50, 41, 32, 27, 22, 17, 12, 7, 2, 0];
    // z and valid alone: (z's key, valid's key).
    const UNOBSERVED: [(usize, usize); 2] = [(0, 9), (2, 0)];
    let state = match len {
        59 => {
            let o = [FORWARD, REVERSE].into_iter().find(|o| o.iter().zip(STATE_KEYS).all(|(&at, key)| b[at] == key))?;
            ObjectState {
                center_x: double(o[0] + 1),
                center_y: double(o[1] + 1),
                length: float(o[3] + 1),
                width: float(o[4] + 1),
                heading: float(o[6] + 1),
                velocity_x: float(o[7] + 1),
                velocity_y: float(o[8] + 1),
                valid: Some(valid(o[9] + 1)?),
            }
        }
        11 => {
            let (_, v) = UNOBSERVED.into_iter().find(|&(z, v)| (b[z], b[v]) == (STATE_KEYS[2], STATE_KEYS[9]))?;
            ObjectState { valid: Some(valid(v + 1)?), ..ObjectState::default() }
        }
        _ => return None,
    };
    Some((state, 1 + usize::from(len)))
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

    /// The fixed layouts (all ten fields in field order and in reverse, z and valid alone
    /// either way) read as prost reads them, whole, cut anywhere and beside their near misses
    /// (a key changed, valid of two bytes, a length one short), which the field loop reads.
    #[test]
    fn fixed_layout_states_read_as_prost_reads_them() {
        let field = |i: usize, v: f64| -> Vec<u8> {
            let key = STATE_KEYS[i];
            match i {
                0..=2 => [&[key][..], &v.to_le_bytes()].concat(),
                3..=8 => [&[key][..], &(v as f32).to_le_bytes()].concat(),
                _ => vec![key, u8::from(v != 0.0)],
            }
        };
        let values = [1000.25, -2000.5, 3.0, 4.5, 1.9, 1.6, 0.75, 3.5, -0.5];
        let forward = |valid: f64| -> Vec<u8> { (0..10).flat_map(|i| field(i, if i < 9 { values[i] } else { valid })).collect() };
        let reverse = |valid: f64| -> Vec<u8> { (0..10).rev().flat_map(|i| field(i, if i < 9 { values[i] } else { valid })).collect() };
        let unobserved = [field(2, -1.0), field(9, 0.0)].concat();
        let unobserved_reversed = [field(9, 0.0), field(2, -1.0)].concat();
        let states = [forward(1.0), forward(0.0), reverse(1.0), reverse(0.0), unobserved.clone(), unobserved_reversed.clone()];
        assert_eq!(states.iter().map(Vec::len).collect::<Vec<_>>(), [59, 59, 59, 59, 11, 11]);
        let wrap = |state: &[u8]| [&[0x1a, state.len() as u8][..], state].concat();
        let track: Vec<u8> = [&[0x08, 0x07][..], &states.iter().flat_map(|s| wrap(s)).collect::<Vec<u8>>()].concat();
        let read = Track::decode(&track[..]).unwrap();
        let full = ObjectState {
            center_x: Some(1000.25),
            center_y: Some(-2000.5),
            length: Some(4.5),
            width: Some(1.9),
            heading: Some(0.75),
            velocity_x: Some(3.5),
            velocity_y: Some(-0.5),
            valid: Some(true),
        };
        let unseen = ObjectState { valid: Some(false), ..ObjectState::default() };
        let not_valid = ObjectState { valid: Some(false), ..full.clone() };
        assert_eq!(read.states, [full.clone(), not_valid.clone(), full, not_valid, unseen.clone(), unseen]);
        assert!(states.iter().all(|s| fixed_state(&[&[s.len() as u8][..], s].concat()).is_some()));
        for cut in 0..track.len() {
            same(&track[..cut]);
        }
        let mut near_misses = Vec::new();
        for s in &states {
            for at in 0..s.len() {
                let mut m = s.clone();
                m[at] ^= 0x08; // a key's tag or a value's bit
                near_misses.push(m);
            }
            near_misses.push(s[..s.len() - 1].to_vec());
        }
        let mut two_byte_valid = forward(1.0);
        two_byte_valid.truncate(58);
        two_byte_valid.extend_from_slice(&[0x81, 0x00]);
        near_misses.push(two_byte_valid);
        for m in &near_misses {
            same(&wrap(m));
        }
    }
}
