//! The model's tests, in one binary so that burn is linked once.

mod checkpoint;
mod common;
mod gradients;
mod missing;
mod sampling;
mod shapes;
mod streaming;
