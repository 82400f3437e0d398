//! The real-time runtime: streams a KITTI-layout sequence through a
//! navigation policy (the trained network of `fusenav-model`, [`network`])
//! frame by frame, as a robot would. A sensor thread reads,
//! decodes and preprocesses while the network runs on a pool of its own,
//! joined by a bounded queue; the policy carries its temporal state from
//! frame to frame. A missing, empty or corrupt input degrades the frame
//! instead of stopping the run.

pub mod network;
pub mod pipeline;
pub mod policy;
pub mod stats;

pub use fusenav_core::nav::Decision;
pub use network::{NetworkInput, StreamInput, StreamingNetwork, DEFAULT_GOAL};
pub use pipeline::{
    default_network_threads, network_pool, read_frame, run, FrameOutput, FrameStatus, RunOptions,
    RunSummary,
};
pub use policy::{Policy, Preprocess};
