//! The model's tests, in one binary so that burn is linked once.

mod checkpoint;
mod common;
mod gradients;
mod missing;
mod prior;
mod sampling;
mod shapes;
mod streaming;
