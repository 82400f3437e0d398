//! The camera + LiDAR fusion network of the paper (sections II.B-II.D) and a
//! TransFuser-style peer, in burn 0.22 on any backend chosen at run time
//! (flex on the CPU; `wgpu` and `cuda` behind features).
//!
//! Data flow: [`input::FrameInput::from_frame`] turns one decoded KITTI
//! frame into plain arrays (the point preprocessing of `fusenav-points`
//! runs here, outside the autodiff graph) and [`prior::motion_prior`] gives
//! its LiDAR odometry; [`batch::NavBatch::from_samples`] stacks samples of
//! `T` frames into tensors; [`model::FusionNet::forward`] (batched) or
//! [`model::FusionNet::step`] (streaming, the same window) returns a
//! [`output::NavOutput`]. [`network::Network`] loads, saves and runs any
//! trained network; [`predictor`] turns its outputs into decisions.

pub mod batch;
pub mod bev_cells;
pub mod blocks;
pub mod checkpoint;
pub mod config;
pub mod error;
pub mod fusion;
pub mod head;
pub mod image_branch;
pub mod input;
pub mod light_head;
pub mod model;
pub mod network;
pub mod output;
pub mod point_branch;
pub mod predictor;
pub mod prior;
pub mod reliability;
pub mod sampling;
pub mod summary;
pub mod temporal;
pub mod transfuser;

pub use batch::{FrameTensors, LevelTensors, NavBatch};
pub use config::{FusionNetConfig, Variant};
pub use error::ModelError;
pub use input::{FrameInput, NavSample};
pub use model::{FusionNet, StreamState};
pub use network::{ModelKind, Network, NetworkInfo};
pub use output::{NavModel, NavOutput};
pub use predictor::{decisions, NetworkPredictor};
pub use transfuser::{TransFuser, TransFuserConfig};
