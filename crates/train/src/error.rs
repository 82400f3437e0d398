use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("{path}: {what}")]
    Config { path: PathBuf, what: String },
    #[error(transparent)]
    Data(#[from] fusenav_kitti::KittiError),
    #[error("model: {0}")]
    Model(#[from] fusenav_model::ModelError),
    #[error("{path}: {what}")]
    Checkpoint { path: PathBuf, what: String },
    #[error("sample: {0}")]
    Sample(String),
    #[error("the training part has no sample ({0})")]
    NoSamples(String),
    #[error("the loss became {value} at step {step} (epoch {epoch}); the last good checkpoint is kept in {checkpoint}")]
    NonFinite {
        step: usize,
        epoch: usize,
        value: f32,
        checkpoint: PathBuf,
    },
    #[error("stopped after {steps} steps as asked (a simulated crash)")]
    Interrupted { steps: usize },
    #[error("validation: {0}")]
    Eval(#[from] fusenav_eval::evaluate::EvalError),
    #[error("the validation part has no sample")]
    NoValidationSamples,
    #[error("a replica's thread panicked")]
    ReplicaPanicked,
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The error of an I/O operation on `path`.
pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The error of a checkpoint or log file that could not be encoded or decoded.
pub(crate) fn checkpoint(path: &std::path::Path, what: impl ToString) -> TrainError {
    TrainError::Checkpoint {
        path: path.to_path_buf(),
        what: what.to_string(),
    }
}
