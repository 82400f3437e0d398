//! The real-time runtime: streams a KITTI-layout sequence through a
//! navigation policy frame by frame, as a robot would. Reading and decoding,
//! preprocessing and the network run on their own threads with bounded
//! queues; the policy carries its temporal state from frame to frame. A
//! missing, empty or corrupt input degrades the frame instead of stopping
//! the run.

pub mod pipeline;
pub mod policy;
pub mod stats;

pub use pipeline::{read_frame, run, FrameOutput, FrameStatus, RunOptions, RunSummary};
pub use policy::{Decision, Policy, Preprocess};
