//! Outputs that appear whole or not at all: written under `<name>.partial`, then renamed.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// `<path>.partial`: where an output is written before it is renamed into place.
pub fn partial_path(dest: &Path) -> PathBuf {
    let mut name = dest.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    dest.with_file_name(name)
}

/// Writes a small file atomically (temporary name, then rename). A write that fails (a full
/// disk, a file-size limit) or a rename that does (`dest` a directory) removes the temporary
/// file: nothing is left but what was there before.
pub fn write_atomic(dest: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(dest, |tmp| std::fs::write(tmp, bytes).map_err(|e| Error::io("write", tmp, e)))
}

/// Writes `dest` atomically by `write`, which writes the temporary file it is given (and may
/// stream it: nothing is held in memory here); the same cleanup as [`write_atomic`] on a
/// failed write or rename. Returns what `write` returns.
pub fn write_atomic_with<T>(dest: &Path, write: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
    let tmp = partial_path(dest);
    let done = write(&tmp).and_then(|v| std::fs::rename(&tmp, dest).map(|()| v).map_err(|e| Error::rename(&tmp, dest, e)));
    if done.is_err() && tmp.is_file() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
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

/// Sort key of a file name: numeric stems first, in numeric order, then the rest by name
/// (`2.csv` before `10.csv`; `scenes-00002.parquet` before `scenes-00010.parquet` either way).
fn natural_order(name: &str, extension: &str) -> (u8, u128, String) {
    let stem = if name.len() >= extension.len() && name[name.len() - extension.len()..].eq_ignore_ascii_case(extension) {
        &name[..name.len() - extension.len()]
    } else {
        name
    };
    match stem.parse::<u128>() {
        Ok(n) => (0, n, name.to_string()),
        Err(_) => (1, 0, name.to_string()),
    }
}

/// The name of a directory, through symbolic links and `.` (`data` when it has none).
pub fn directory_name(dir: &Path) -> String {
    let canon = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    canon.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "data".to_string())
}

/// The names of the files of `dir` (not recursive) ending in `extension`, whatever its case
/// (`.CSV` as well as `.csv`: the case of an extension says nothing about the content), in a
/// stable order: numeric stems first, in numeric order, then the rest by name.
pub fn list_file_names(dir: &Path, extension: &str) -> Result<Vec<String>> {
    // A link that leads nowhere (dangling, or a loop) is listed too: reading it fails, so the
    // run lists it as a rejected input instead of skipping it without a word.
    let extension_lower = extension.to_ascii_lowercase();
    let mut names =
        list_entry_names(dir, |name, e| name.to_ascii_lowercase().ends_with(&extension_lower) && (e.path().is_file() || leads_nowhere(e)))?;
    names.sort_by_cached_key(|n| natural_order(n, extension));
    Ok(names)
}

/// The names of the entries of `dir` that `keep` (given the name and the entry) keeps, in
/// name order; an error naming the directory when it cannot be listed.
pub fn list_entry_names(dir: &Path, keep: impl Fn(&str, &std::fs::DirEntry) -> bool) -> Result<Vec<String>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io("list", dir, e))?;
    let mut names: Vec<String> = Vec::new();
    for e in entries {
        let e = e.map_err(|e| Error::io("list", dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if keep(&name, &e) {
            names.push(name);
        }
    }
    names.sort();
    Ok(names)
}

/// Whether a directory entry is a symbolic link that leads nowhere (dangling, or a loop): the
/// listings keep it, so that reading it fails and the run names it as a rejected input.
pub fn leads_nowhere(e: &std::fs::DirEntry) -> bool {
    e.file_type().is_ok_and(|t| t.is_symlink()) && std::fs::metadata(e.path()).is_err()
}

/// [`list_file_names`] as paths in `dir`.
pub fn list_files(dir: &Path, extension: &str) -> Result<Vec<PathBuf>> {
    Ok(list_file_names(dir, extension)?.into_iter().map(|n| dir.join(n)).collect())
}

/// Serialises `value` as a `serde_json::Value` would: every object's keys in name order,
/// whatever the field order of its structs (`#[serde(serialize_with = "in_key_order")]`). For
/// the typed fields of files that earlier versions wrote from JSON values: their bytes stay
/// what they were.
pub fn in_key_order<T: serde::Serialize, S: serde::Serializer>(value: &T, serializer: S) -> std::result::Result<S::Ok, S::Error> {
    use serde::Serialize;
    serde_json::to_value(value).map_err(serde::ser::Error::custom)?.serialize(serializer)
}

/// A JSON file read as `T`: an unreadable file, text that is not JSON, or JSON of another
/// shape names the file and says so.
pub fn read_json_as<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read(path).map_err(|e| Error::io("read", path, e))?;
    serde_json::from_slice(&text)
        .map_err(|e| Error::Data { path: Some(path.to_path_buf()), message: format!("not the JSON expected: {e}") })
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
        // A directory where the file goes: the rename fails, the temporary file is removed.
        create_dir(&dir.join("d")).unwrap();
        let err = write_atomic(&dir.join("d"), b"{}").unwrap_err();
        assert!(err.to_string().contains("d.partial") && dir.join("d").is_dir(), "{err}");
        assert!(!partial_path(&dir.join("d")).exists(), "no debris");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn dangling_links_and_loops_are_listed_directories_are_not() {
        let dir = std::env::temp_dir().join(format!("htkit-fs-links-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        create_dir(&dir.join("d.txt")).unwrap();
        std::fs::write(dir.join("1.txt"), b"x").unwrap();
        std::os::unix::fs::symlink(dir.join("missing.txt"), dir.join("2.txt")).unwrap();
        std::os::unix::fs::symlink(dir.join("3.txt"), dir.join("3.txt")).unwrap();
        std::os::unix::fs::symlink(dir.join("1.txt"), dir.join("4.txt")).unwrap();
        assert_eq!(list_file_names(&dir, ".txt").unwrap(), ["1.txt", "2.txt", "3.txt", "4.txt"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn files_sort_numerically_then_by_name() {
        let mut v = vec!["10.txt", "b.txt", "2.txt", "a.txt", "1.TXT"];
        v.sort_by_cached_key(|n| natural_order(n, ".txt"));
        assert_eq!(v, ["1.TXT", "2.txt", "10.txt", "a.txt", "b.txt"]);
    }
}
