//! The real-time runtime: streams a KITTI-layout sequence through a
//! navigation policy frame by frame, as a robot would. A sensor thread reads,
//! decodes and preprocesses while the network runs on a pool of its own,
//! joined by a bounded queue; the policy carries its temporal state from
//! frame to frame. A missing, empty or corrupt input degrades the frame
//! instead of stopping the run.

pub mod pipeline;
pub mod policy;
pub mod stats;

pub use pipeline::{
    default_network_threads, network_pool, read_frame, run, FrameOutput, FrameStatus, RunOptions,
    RunSummary,
};
pub use policy::{Decision, Policy, Preprocess};
