use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("a batch needs at least one sample")]
    EmptyBatch,
    #[error("every sample of a batch needs the same number of frames (at least one)")]
    RaggedSteps,
    #[error("frames of one batch were preprocessed with different sizes")]
    MixedSizes,
    #[error(transparent)]
    Points(#[from] fusenav_points::PointsError),
    #[error("{path}: {reason}")]
    Checkpoint { path: PathBuf, reason: String },
    #[error("{0}")]
    Config(String),
    #[error("resizing the image: {0}")]
    Image(String),
    #[error("no calibration to project the points with")]
    NoCalibration,
    #[error("sequence {sequence} frame {frame}: {source}")]
    Frame {
        sequence: String,
        frame: usize,
        source: Box<ModelError>,
    },
    #[error("unknown variant `{name}`; known: {known}")]
    UnknownVariant { name: String, known: String },
}
