//! Outputs that appear whole or not at all: written under `<name>.partial`, then renamed.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// `<path>.partial`: where an output is written before it is renamed into place.
pub fn partial_path(dest: &Path) -> PathBuf {
    let mut name = dest.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    dest.with_file_name(name)
}

/// Writes a small file atomically (temporary name, then rename).
pub fn write_atomic(dest: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = partial_path(dest);
    std::fs::write(&tmp, bytes).map_err(|e| Error::io("write", &tmp, e))?;
    std::fs::rename(&tmp, dest).map_err(|e| Error::rename(&tmp, dest, e))
}

/// `serde_json::to_vec_pretty` of a value htkit built itself (maps with string keys only).
pub fn pretty_json<T: serde::Serialize>(value: &T) -> Result<Vec<u8>> {
    serde_json::to_vec_pretty(value).map_err(|e| Error::data(format!("cannot serialise: {e}")))
}

/// A JSON file: an unreadable file names it, text that is not JSON names it and says so.
pub fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read(path).map_err(|e| Error::io("read", path, e))?;
    serde_json::from_slice(&text).map_err(|e| Error::Data { path: Some(path.to_path_buf()), message: format!("not JSON: {e}") })
}

/// Creates a directory and its parents.
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io("create", dir, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_leaves_no_partial_file() {
        let dir = std::env::temp_dir().join(format!("htkit-fs-{}", std::process::id()));
        create_dir(&dir).unwrap();
        let dest = dir.join("a.json");
        assert_eq!(partial_path(&dest), dir.join("a.json.partial"));
        write_atomic(&dest, b"{}").unwrap();
        assert_eq!(std::fs::read(&dest).unwrap(), b"{}");
        assert!(!partial_path(&dest).exists());
        let err = write_atomic(&dir.join("no/such/dir/x"), b"").unwrap_err();
        assert!(err.to_string().starts_with("cannot write "), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
