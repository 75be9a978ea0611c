//! htkit's one error type: what went wrong, and the file, shard, scene or line it concerns.
//!
//! Every layer returns [`Error`]; outer layers add where it happened with [`Context`]
//! (`.in_file(path)`, `.context("shard scenes-00003.parquet")`), and `main` prints it and exits
//! with status 2. An input refused while a run goes on is not an error but a
//! [`Rejection`](crate::rejection::Rejection): it is listed and the run continues.

use std::fmt;
use std::path::{Path, PathBuf};

#[derive(Debug)]
pub enum Error {
    /// A command-line argument, a config value or an output directory that cannot be used as
    /// given; the message says what was expected.
    Usage(String),
    /// A file or directory that could not be opened, listed, created, written or renamed.
    Io { action: &'static str, path: PathBuf, to: Option<PathBuf>, source: std::io::Error },
    /// An output that could not be started, written or finished (never an input's fault).
    Output { action: &'static str, path: PathBuf, message: String },
    /// A file that is not what it should be (a shard, a manifest, a predictions file): the
    /// message names the column, row group or row at fault. `path` is filled in by the layer
    /// that knows the file.
    Data { path: Option<PathBuf>, message: String },
    /// One scene's data or its model call.
    Scene { scene_id: String, message: String },
    /// A vector map that cannot be used at all (file and line).
    Map(MapError),
    /// An ONNX model or the ONNX Runtime library.
    Model(String),
    /// A picture that could not be drawn (its SVG, its size, the PNG encoder); the caller
    /// names the file it was for.
    Picture(String),
    /// Where an inner error happened, added by an outer layer.
    Context { context: String, source: Box<Error> },
}

/// A vector map that cannot be used at all: file, line (when known) and what is wrong. The
/// vector-map reader (`dataset::av1::xml`) returns it; defined here so that this layer imports nothing above it.
#[derive(Debug, Clone, PartialEq)]
pub struct MapError {
    pub path: PathBuf,
    pub line: Option<u64>,
    pub message: String,
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "map {}:{l}: {}", self.path.display(), self.message),
            None => write!(f, "map {}: {}", self.path.display(), self.message),
        }
    }
}

impl std::error::Error for MapError {}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn usage(message: impl Into<String>) -> Error {
        Error::Usage(message.into())
    }

    /// A content error whose file the caller names later (with [`Context::in_file`]).
    pub fn data(message: impl Into<String>) -> Error {
        Error::Data { path: None, message: message.into() }
    }

    pub fn io(action: &'static str, path: &Path, source: std::io::Error) -> Error {
        Error::Io { action, path: path.to_path_buf(), to: None, source }
    }

    pub fn rename(from: &Path, to: &Path, source: std::io::Error) -> Error {
        Error::Io { action: "rename", path: from.to_path_buf(), to: Some(to.to_path_buf()), source }
    }

    pub fn output(action: &'static str, path: &Path, message: impl fmt::Display) -> Error {
        Error::Output { action, path: path.to_path_buf(), message: message.to_string() }
    }

    pub fn scene(scene_id: &str, message: impl Into<String>) -> Error {
        Error::Scene { scene_id: scene_id.to_string(), message: message.into() }
    }

    /// The file this error concerns, when it names one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Error::Io { path, .. } | Error::Output { path, .. } => Some(path),
            Error::Data { path, .. } => path.as_deref(),
            Error::Map(m) => Some(&m.path),
            Error::Context { source, .. } => source.path(),
            _ => None,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Usage(m) | Error::Model(m) | Error::Picture(m) => f.write_str(m),
            Error::Io { action, path, to: None, source } => write!(f, "cannot {action} {}: {source}", path.display()),
            Error::Io { action, path, to: Some(to), source } => {
                write!(f, "cannot {action} {} to {}: {source}", path.display(), to.display())
            }
            Error::Output { action, path, message } => write!(f, "cannot {action} {}: {message}", path.display()),
            Error::Data { path: Some(p), message } => write!(f, "{}: {message}", p.display()),
            Error::Data { path: None, message } => f.write_str(message),
            Error::Scene { scene_id, message } => write!(f, "scene {scene_id}: {message}"),
            Error::Map(m) => m.fmt(f),
            Error::Context { context, source } => write!(f, "{context}: {source}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            Error::Context { source, .. } => Some(source.as_ref()),
            _ => None,
        }
    }
}

impl From<MapError> for Error {
    fn from(e: MapError) -> Error {
        Error::Map(e)
    }
}

/// Adds where an error happened.
pub trait Context<T> {
    /// The file the error concerns: fills in a content error's path, else prefixes the path.
    fn in_file(self, path: &Path) -> Result<T>;
    /// A prefix naming where it happened (`shard scenes-00003.parquet`, `--predictions x`).
    fn context(self, context: impl fmt::Display) -> Result<T>;
}

impl<T> Context<T> for Result<T> {
    fn in_file(self, path: &Path) -> Result<T> {
        self.map_err(|e| match e {
            Error::Data { path: None, message } => Error::Data { path: Some(path.to_path_buf()), message },
            e => Error::Context { context: path.display().to_string(), source: Box::new(e) },
        })
    }

    fn context(self, context: impl fmt::Display) -> Result<T> {
        self.map_err(|e| Error::Context { context: context.to_string(), source: Box::new(e) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_file_and_where() {
        let e: Result<()> = Err(Error::data("row group 2: missing column `pre_1`"));
        let e = e.in_file(Path::new("out/scenes-00000.parquet")).unwrap_err();
        assert_eq!(e.to_string(), "out/scenes-00000.parquet: row group 2: missing column `pre_1`");
        assert_eq!(e.path(), Some(Path::new("out/scenes-00000.parquet")));
        let io = Error::io("read", Path::new("a.toml"), std::io::Error::from(std::io::ErrorKind::NotFound));
        let wrapped: Result<()> = Err(io);
        let e = wrapped.context("config").unwrap_err();
        assert_eq!(e.to_string(), "config: cannot read a.toml: entity not found");
        assert_eq!(e.path(), Some(Path::new("a.toml")));
        let r = Error::rename(Path::new("x.partial"), Path::new("x"), std::io::Error::from(std::io::ErrorKind::PermissionDenied));
        assert_eq!(r.to_string(), "cannot rename x.partial to x: permission denied");
        assert_eq!(
            Error::scene("val/7", "overlap names vector 105, outside 0..100").to_string(),
            "scene val/7: overlap names vector 105, outside 0..100"
        );
    }
}
