use std::path::PathBuf;

/// What can go wrong while generating a dataset. Each variant names the file
/// or the config entry concerned.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error(transparent)]
    Kitti(#[from] fusenav_kitti::KittiError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {what}")]
    Config { path: PathBuf, what: String },
    #[error("sequence {sequence}: {what}")]
    Sequence { sequence: String, what: String },
    #[error(
        "{path}: was generated with other options or another seed; remove it or write elsewhere"
    )]
    OptionsChanged { path: PathBuf },
    #[error("stopped by the caller after {frames_done} frames; running again resumes")]
    Interrupted { frames_done: usize },
}

pub type Result<T, E = SynthError> = std::result::Result<T, E>;

impl SynthError {
    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    pub fn sequence(sequence: &str, what: impl Into<String>) -> Self {
        Self::Sequence {
            sequence: sequence.to_string(),
            what: what.into(),
        }
    }
}
