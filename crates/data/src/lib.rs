//! Samples for training and evaluation, framework-independent: the targets of
//! docs/targets.md computed from ground-truth poses, the BEV ground truth, the
//! paper's augmentations applied consistently to inputs and targets, and a
//! loader that prepares samples on worker threads in a deterministic order,
//! and the [`Predictor`] interface that evaluation asks of a model.

pub mod augment;
pub mod bev;
pub mod corrupt;
pub mod loader;
pub mod predictor;
pub mod sample;
pub mod targets;

pub use predictor::Predictor;
pub use sample::{FrameData, RunMember, SampleData, SampleLabels, SampleRun, SampleSet};
pub use targets::{Command, Targets};
