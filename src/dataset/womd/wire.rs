//! The protocol-buffer wire format at the byte level, for the hand-written fast paths of
//! [`super::track_decode`] and [`super::polyline_decode`]: each reader takes what prost would
//! read the same way and answers None for anything else (a varint of ten bytes, a group, an
//! invalid wire type, bytes cut short), so that prost decides there.

/// A length-delimited field's payload at the start of `bytes` and the bytes it takes, length
/// prefix included.
pub fn delimited(bytes: &[u8]) -> Option<(&[u8], usize)> {
    let (len, prefix) = varint(bytes)?;
    let end = prefix.checked_add(usize::try_from(len).ok()?)?;
    Some((bytes.get(prefix..end)?, end))
}

/// The next field's key at the start of `p` as (tag, wire type), `p` moved past it; None for a
/// key prost refuses (tag 0, above `u32::MAX`).
pub fn key(p: &mut &[u8]) -> Option<(u64, u64)> {
    let key = next_varint(p)?;
    let tag = key >> 3;
    (tag != 0 && key <= u64::from(u32::MAX)).then_some((tag, key & 7))
}

/// Moves `p` past one field's value of wire type `wire_type` (varint, 64-bit,
/// length-delimited or 32-bit).
pub fn skip(p: &mut &[u8], wire_type: u64) -> Option<()> {
    match wire_type {
        0 => {
            next_varint(p)?;
        }
        1 => *p = p.get(8..)?,
        2 => {
            let (_, used) = delimited(p)?;
            *p = &p[used..];
        }
        5 => *p = p.get(4..)?,
        _ => return None,
    }
    Some(())
}

/// [`skip`], and a varint of ten bytes too (a negative int32 or int64): for walking a message
/// whose values are not read.
pub fn skip_any(p: &mut &[u8], wire_type: u64) -> Option<()> {
    if wire_type == 0 {
        let len = p.iter().take(10).position(|&b| b < 0x80)? + 1;
        *p = &p[len..];
        return Some(());
    }
    skip(p, wire_type)
}

/// The `N` bytes of `bytes` from `at` (a value at a fixed offset), if it holds them.
pub fn at<const N: usize>(bytes: &[u8], at: usize) -> Option<[u8; N]> {
    bytes.get(at..)?.first_chunk::<N>().copied()
}

/// The next `N` bytes of `p`, `p` moved past them.
pub fn take<const N: usize>(p: &mut &[u8]) -> Option<[u8; N]> {
    let (head, rest) = p.split_first_chunk::<N>()?;
    *p = rest;
    Some(*head)
}

/// The varint at the start of `p`, `p` moved past it.
pub fn next_varint(p: &mut &[u8]) -> Option<u64> {
    let (value, used) = varint(p)?;
    *p = &p[used..];
    Some(value)
}

/// A varint at the start of `p` and its length in bytes, for varints of at most 9 bytes (their
/// value fits in 63 bits: no overflow for prost to refuse); None for a longer or cut one.
fn varint(p: &[u8]) -> Option<(u64, usize)> {
    // Keys and small values: one byte.
    if let Some(&b) = p.first()
        && b < 0x80
    {
        return Some((u64::from(b), 1));
    }
    let mut value = 0u64;
    for (i, &b) in p.iter().take(9).enumerate() {
        value |= u64::from(b & 0x7f) << (7 * i);
        if b < 0x80 {
            return Some((value, i + 1));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints_keys_and_skips() {
        assert_eq!(varint(&[0x96, 0x01, 7]), Some((150, 2)));
        assert_eq!(varint(&[0x80]), None);
        assert_eq!(varint(&[0xff; 10]), None);
        assert_eq!(varint(&[&[0xff; 8][..], &[0x7f]].concat()), Some((u64::MAX >> 1, 9)));
        let mut p: &[u8] = &[0x08, 0x00];
        assert_eq!(key(&mut p), Some((1, 0)));
        assert_eq!(key(&mut &[0x00][..]), None);
        let mut p: &[u8] = &[3, 1, 2, 3, 9];
        assert_eq!(skip(&mut p, 2), Some(()));
        assert_eq!(p, &[9]);
        assert_eq!(skip(&mut &[1u8, 2][..], 5), None);
        assert_eq!(skip(&mut &[0u8; 8][..], 3), None);
        // A negative int32: ten bytes, which skip leaves to prost and skip_any walks.
        let negative = [&[0xff; 9][..], &[0x01, 9]].concat();
        assert_eq!(skip(&mut &negative[..], 0), None);
        let mut p = &negative[..];
        assert_eq!(skip_any(&mut p, 0), Some(()));
        assert_eq!(p, &[9]);
        assert_eq!(skip_any(&mut &[0xffu8; 10][..], 0), None);
        let mut p: &[u8] = &[2, 7, 7, 9];
        assert_eq!(skip_any(&mut p, 2), Some(()));
        assert_eq!(p, &[9]);
        assert_eq!(at::<2>(&[1, 2, 3], 1), Some([2, 3]));
        assert_eq!(at::<2>(&[1, 2, 3], 2), None);
        assert_eq!(at::<1>(&[1, 2, 3], 9), None);
    }
}
