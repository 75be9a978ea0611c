//! Shard integrity: every shard htkit writes is hashed (SHA-256 and byte size) as it is
//! written, the digest goes into the shard's report (`*.report.json`, the shard's entry of the
//! output), and every reader of the shard checks it before decoding a byte. A flipped bit, a
//! truncated copy or a shard swapped in from another run is refused with the file named,
//! instead of decoding into different numbers.
//!
//! Why not Parquet page checksums alone: the parquet crate (60) verifies page CRCs where a
//! writer stored them (pyarrow's `write_page_checksum=True`; htkit reads with the `crc`
//! feature), but it does not write them; and a page CRC does not cover the footer, which
//! holds every offset and statistic. The whole-file digest covers all of it.

use bytes::Bytes;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};

/// What a shard file was when it was written.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardDigest {
    pub bytes: u64,
    pub sha256: String,
}

impl ShardDigest {
    pub fn of(bytes: &[u8]) -> ShardDigest {
        ShardDigest { bytes: bytes.len() as u64, sha256: crate::util::hash::sha256_hex(bytes) }
    }
}

/// A writer that hashes what goes through it: the digest of a file costs no second read.
pub struct HashingWriter<W: Write> {
    inner: W,
    hash: Sha256,
    bytes: u64,
}

impl<W: Write> HashingWriter<W> {
    pub fn new(inner: W) -> Self {
        HashingWriter { inner, hash: Sha256::new(), bytes: 0 }
    }

    /// The inner writer and the digest of everything written.
    pub fn finish(self) -> (W, ShardDigest) {
        let sha256 = crate::util::hash::hex(&self.hash.finalize());
        (self.inner, ShardDigest { bytes: self.bytes, sha256 })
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
/// SHA-256). The bytes are then decoded from memory: one sequential read, whatever columns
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
    if have.sha256 != want.sha256 {
        return Err(Error::Data {
            path: Some(path.to_path_buf()),
            message: format!(
                "checksum mismatch (SHA-256 {}…, its report says {}…): the file changed after htkit wrote it (a disk or copy error); remove it and its report and run the job that wrote it again (it redoes only the missing shards)",
                &have.sha256[..12],
                &want.sha256[..want.sha256.len().min(12)]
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
        message: "no shard digest (`digest`: bytes and sha256); it was written by an older htkit: run the job again into a new output".into(),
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
        // SHA-256("abc"), FIPS 180-2 appendix B.1.
        assert_eq!(d, ShardDigest { bytes: 3, sha256: "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad".into() });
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
