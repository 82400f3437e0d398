//! The metrics of docs/metrics.md as plain functions over predictions and
//! ground truth, independent of the network and the framework.

pub mod bev;
pub mod navigation;
pub mod odometry;
pub mod robustness;
