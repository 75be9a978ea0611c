//! SHA-256 digests as lowercase hex: the identity of inputs, maps, models and manifests.

use sha2::{Digest, Sha256};
use std::path::Path;

use crate::error::{Error, Result};

pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

pub fn sha256_file(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io("read", path, e))?;
    Ok(sha256_hex(&bytes))
}

/// Lowercase hex of a digest.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_digests() {
        assert_eq!(sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    }
}

/// The one fast, deterministic hasher of htkit: small integer keys (lane ids, agent indices)
/// in the labeller's maps and lane graph, and track-id strings in the CSV reader. std's SipHash
/// (built against hash flooding, which ids read from our own files cannot mount) cost 4 % of a
/// label run and byte-wise FNV a tenth of the CSV parse. Word-at-a-time multiply-rotate in the
/// manner of rustc's FxHash; `finish` folds the well-mixed high half into the low bits, from
/// which hashbrown takes its bucket index.
#[derive(Debug, Default, Clone, Copy)]
pub struct IdHasher(u64);

impl IdHasher {
    const K: u64 = 0x517c_c1b7_2722_0a95;

    fn add(&mut self, word: u64) {
        self.0 = (self.0.rotate_left(5) ^ word).wrapping_mul(Self::K);
    }
}

impl std::hash::Hasher for IdHasher {
    fn write(&mut self, bytes: &[u8]) {
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            let mut word = [0u8; 8];
            word.copy_from_slice(c);
            self.add(u64::from_le_bytes(word));
        }
        let rest = chunks.remainder();
        if !rest.is_empty() {
            let mut word = [0u8; 8];
            word[..rest.len()].copy_from_slice(rest);
            self.add(u64::from_le_bytes(word) ^ ((rest.len() as u64) << 59));
        }
    }

    fn write_u8(&mut self, n: u8) {
        self.add(n as u64);
    }

    fn write_u64(&mut self, n: u64) {
        self.add(n);
    }

    fn write_i64(&mut self, n: i64) {
        self.add(n as u64);
    }

    fn write_usize(&mut self, n: usize) {
        self.add(n as u64);
    }

    fn write_u32(&mut self, n: u32) {
        self.add(n as u64);
    }

    fn finish(&self) -> u64 {
        self.0 ^ (self.0 >> 32)
    }
}

/// Builds [`IdHasher`]s: `HashMap<K, V, IdHashing>`.
pub type IdHashing = std::hash::BuildHasherDefault<IdHasher>;

#[cfg(test)]
mod id_hasher_tests {
    use super::*;
    use std::hash::{BuildHasher, Hasher as _};

    #[test]
    fn distinct_ids_hash_apart_and_the_same_id_alike() {
        let h = |n: i64| IdHashing::default().hash_one(n);
        assert_eq!(h(42), h(42));
        let hashes: std::collections::BTreeSet<u64> = (0..10_000).map(h).collect();
        assert_eq!(hashes.len(), 10_000);
        let mut bytes = IdHasher::default();
        bytes.write(&[1, 2, 3]);
        assert_ne!(bytes.finish(), IdHasher::default().finish());
    }
}
