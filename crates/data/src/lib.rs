//! Samples for training and evaluation, framework-independent: the targets of
//! SPEC section 3 computed from ground-truth poses, the BEV ground truth, the
//! paper's augmentations applied consistently to inputs and targets, and a
//! loader that prepares samples on worker threads in a deterministic order.

pub mod augment;
pub mod bev;
pub mod corrupt;
pub mod loader;
pub mod sample;
pub mod targets;

pub use sample::{FrameData, SampleData, SampleSet};
pub use targets::{Command, Targets};
