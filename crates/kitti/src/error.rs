use std::path::{Path, PathBuf};

/// Everything that can be wrong with KITTI input. Each variant names the file,
/// so that a user can open it and see the problem.
#[derive(Debug, thiserror::Error)]
pub enum KittiError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: scan of {len} bytes is not a whole number of 16-byte points (x, y, z, reflectance as float32)")]
    ScanSize { path: PathBuf, len: u64 },
    #[error("{path}: not a readable PNG image: {reason}")]
    Image { path: PathBuf, reason: String },
    #[error("{path}: image is {found}, but earlier images of this sequence are {expected}")]
    ImageSizeChanged {
        path: PathBuf,
        expected: fusenav_core::ImageSize,
        found: fusenav_core::ImageSize,
    },
    #[error("{path}: missing calibration keys: {}", keys.join(", "))]
    CalibMissingKeys { path: PathBuf, keys: Vec<String> },
    #[error("{path}: calibration key {key} has {found} numbers, expected {expected}")]
    CalibCount {
        path: PathBuf,
        key: String,
        expected: usize,
        found: usize,
    },
    #[error("{path}:{line}: {what}")]
    Syntax {
        path: PathBuf,
        line: usize,
        what: String,
    },
    #[error("{path}:{line}: pose has {found} numbers, expected 12 (a row-major 3x4 matrix)")]
    PoseColumns {
        path: PathBuf,
        line: usize,
        found: usize,
    },
    #[error("{path}: {found} poses for {expected} frames")]
    PoseCount {
        path: PathBuf,
        found: usize,
        expected: usize,
    },
    #[error("{path}: {found} timestamps for {expected} frames")]
    TimeCount {
        path: PathBuf,
        found: usize,
        expected: usize,
    },
    #[error("{path}:{line}: timestamp {value} s does not increase (previous {previous} s)")]
    TimesNotMonotonic {
        path: PathBuf,
        line: usize,
        previous: f64,
        value: f64,
    },
    #[error("{path}:{line}: oxts record has {found} numbers, expected 30")]
    OxtsColumns {
        path: PathBuf,
        line: usize,
        found: usize,
    },
    #[error("{path}: {what}")]
    Layout { path: PathBuf, what: String },
    #[error("{path}: {what}")]
    Config { path: PathBuf, what: String },
}

pub type Result<T, E = KittiError> = std::result::Result<T, E>;

impl KittiError {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    pub fn syntax(path: &Path, line: usize, what: impl Into<String>) -> Self {
        Self::Syntax {
            path: path.to_path_buf(),
            line,
            what: what.into(),
        }
    }

    pub fn layout(path: &Path, what: impl Into<String>) -> Self {
        Self::Layout {
            path: path.to_path_buf(),
            what: what.into(),
        }
    }
}

/// Reads a whole text file, naming it in the error.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| KittiError::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        KittiError::syntax(
            path,
            1 + e.as_bytes()[..e.utf8_error().valid_up_to()]
                .iter()
                .filter(|&&b| b == b'\n')
                .count(),
            "not UTF-8 text",
        )
    })
}

/// Parses one whitespace-separated number of a text file.
pub(crate) fn parse_number(path: &Path, line: usize, token: &str) -> Result<f64> {
    let value: f64 = token
        .parse()
        .map_err(|_| KittiError::syntax(path, line, format!("`{token}` is not a number")))?;
    if value.is_finite() {
        Ok(value)
    } else {
        Err(KittiError::syntax(
            path,
            line,
            format!("`{token}` is not finite"),
        ))
    }
}
