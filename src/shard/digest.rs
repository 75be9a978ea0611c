//! Shard integrity: every shard htkit writes is checksummed (byte size and CRC-32 of the whole
//! file) as it is written, the digest goes into the shard's report (`*.report.json`, the
//! shard's entry of the output), and every reader of the shard checks it before decoding a
//! byte. A flipped bit, a truncated copy or a shard swapped in from another run is refused
//! with the file named, instead of decoding into different numbers.
//!
//! Why CRC-32 and not SHA-256: the digest guards against accidents (disks, copies, half
//! transfers), not against an adversary, and it is computed on every write and every read.
//! On the benchmark machine (no SHA instructions) SHA-256 runs at ~100 MB/s per core and cost
//! a third of preprocess and half of label; CRC-32 (crc32fast, carry-less multiply) runs at
//! several GB/s. A CRC-32 detects every error burst up to 32 bits and any other corruption but
//! one in 2^32. Python checks it as `zlib.crc32(open(f, "rb").read())`.
//!
//! Why not Parquet page checksums alone: the parquet crate (60) verifies page CRCs where a
//! writer stored them (pyarrow's `write_page_checksum=True`; htkit reads with the `crc`
//! feature), but it does not write them; and a page CRC does not cover the footer, which
//! holds every offset and statistic. The whole-file digest covers all of it.

use bytes::Bytes;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};

/// What a shard file was when it was written.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardDigest {
    pub bytes: u64,
    /// CRC-32 (IEEE, as zlib and gzip) of the file, 8 hex digits.
    pub crc32: String,
}

impl ShardDigest {
    pub fn of(bytes: &[u8]) -> ShardDigest {
        ShardDigest { bytes: bytes.len() as u64, crc32: format!("{:08x}", crc32fast::hash(bytes)) }
    }
}

/// A writer that hashes what goes through it: the digest of a file costs no second read.
pub struct HashingWriter<W: Write> {
    inner: W,
    hash: crc32fast::Hasher,
    bytes: u64,
}

impl<W: Write> HashingWriter<W> {
    pub fn new(inner: W) -> Self {
        HashingWriter { inner, hash: crc32fast::Hasher::new(), bytes: 0 }
    }

    /// The inner writer and the digest of everything written.
    pub fn finish(self) -> (W, ShardDigest) {
        (self.inner, ShardDigest { bytes: self.bytes, crc32: format!("{:08x}", self.hash.finalize()) })
    }
}

impl<W: Write> Write for HashingWriter<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hash.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Reads a whole shard into memory and checks it against its digest (size first, then
/// CRC-32). The bytes are then decoded from memory: one sequential read, whatever columns
/// the caller decodes.
pub fn read_verified(path: &Path, want: &ShardDigest) -> Result<Bytes> {
    let data = std::fs::read(path).map_err(|e| Error::io("read", path, e))?;
    let have = ShardDigest::of(&data);
    if have.bytes != want.bytes {
        return Err(Error::Data {
            path: Some(path.to_path_buf()),
            message: format!(
                "{} bytes, its report says {}: the shard is not the file htkit wrote (truncated or replaced); remove it and its report and run the job that wrote it again (it redoes only the missing shards)",
                have.bytes, want.bytes
            ),
        });
    }
    if have.crc32 != want.crc32 {
        return Err(Error::Data {
            path: Some(path.to_path_buf()),
            message: format!(
                "checksum mismatch (CRC-32 {}, its report says {}): the file changed after htkit wrote it (a disk or copy error); remove it and its report and run the job that wrote it again (it redoes only the missing shards)",
                have.crc32, want.crc32
            ),
        });
    }
    Ok(Bytes::from(data))
}

/// The digest a shard report (`*.report.json`) records for its shard.
pub fn digest_in_report(report_path: &Path) -> Result<ShardDigest> {
    let v = crate::util::fs::read_json(report_path)?;
    serde_json::from_value::<ShardDigest>(v["digest"].clone()).map_err(|_| Error::Data {
        path: Some(report_path.to_path_buf()),
        message: "no shard digest (`digest`: bytes and crc32); it was written by an older htkit: run the job again into a new output"
            .into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_writer_hashes_what_it_writes() {
        let mut w = HashingWriter::new(Vec::new());
        w.write_all(b"ab").unwrap();
        w.write_all(b"c").unwrap();
        let (inner, d) = w.finish();
        assert_eq!(inner, b"abc");
        // CRC-32 of "abc" (the zlib / gzip CRC; Python: zlib.crc32(b"abc")).
        assert_eq!(d, ShardDigest { bytes: 3, crc32: "352441c2".into() });
    }

    #[test]
    fn a_changed_or_cut_file_is_refused() {
        let dir = std::env::temp_dir().join(format!("htkit-digest-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("s.parquet");
        std::fs::write(&p, b"abc").unwrap();
        let want = ShardDigest::of(b"abc");
        assert_eq!(&read_verified(&p, &want).unwrap()[..], b"abc");
        std::fs::write(&p, b"abd").unwrap();
        let e = read_verified(&p, &want).unwrap_err().to_string();
        assert!(e.contains("s.parquet") && e.contains("checksum mismatch"), "{e}");
        std::fs::write(&p, b"ab").unwrap();
        let e = read_verified(&p, &want).unwrap_err().to_string();
        assert!(e.contains("2 bytes, its report says 3"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
