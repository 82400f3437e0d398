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
    #[error("{path}: {found} timestamps, but {} numbered past them: {}", files_are(*count), list_files(files, *count))]
    FilesPastTimes {
        path: PathBuf,
        found: usize,
        /// How many files are numbered past the last timestamp...
        count: usize,
        /// ...and the first few of them.
        files: Vec<PathBuf>,
    },
    #[error("{path}: {len} bytes, more than the {limit} bytes a {what} may have")]
    TooLarge {
        path: PathBuf,
        len: u64,
        limit: u64,
        what: &'static str,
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

fn files_are(count: usize) -> String {
    if count == 1 {
        "1 file is".into()
    } else {
        format!("{count} files are")
    }
}

fn list_files(files: &[PathBuf], count: usize) -> String {
    let mut text = files
        .iter()
        .map(|f| f.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    if count > files.len() {
        text.push_str(&format!(" and {} more", count - files.len()));
    }
    text
}

/// The most bytes a text file of any KITTI layout (calibration, poses,
/// timestamps, oxts, the sidecar's JSON) is read from: the largest KITTI
/// publishes, sequence 02's 4661 poses, is 0.6 MB.
pub const MAX_TEXT_BYTES: u64 = 64 << 20;

/// Reads a whole file of at most `limit` bytes, naming it in the error: a
/// larger one (a huge sparse file, a device) is refused before anything is
/// allocated for it, never read into memory.
pub fn read_capped(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>> {
    use std::io::Read;
    let io_err = |e| KittiError::io(path, e);
    let file = std::fs::File::open(path).map_err(io_err)?;
    let len = file.metadata().map_err(io_err)?.len();
    let too_large = |len| KittiError::TooLarge {
        path: path.to_path_buf(),
        len,
        limit,
        what,
    };
    if len > limit {
        return Err(too_large(len));
    }
    // `len` is at most `limit`; the `take` bounds files whose length the
    // metadata does not tell (pipes, /proc) or that grow while read.
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(io_err)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// Reads a whole text file (at most [`MAX_TEXT_BYTES`]), naming it in the error.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    text_from_bytes(path, read_capped(path, MAX_TEXT_BYTES, "text file")?)
}

/// The bytes of a text file as UTF-8 text, naming the first line that is not.
pub fn text_from_bytes(path: &Path, bytes: Vec<u8>) -> Result<String> {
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
