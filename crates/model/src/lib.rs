//! The camera + LiDAR fusion network of the paper (sections II.B-II.D) and a
//! TransFuser-style peer, in burn 0.22 on any backend chosen at run time
//! (flex on the CPU; `wgpu` and `cuda` behind features).
//!
//! Data flow: [`input::FrameInput::from_sensors`] turns one decoded KITTI
//! frame into plain arrays (the point preprocessing of `fusenav-points`
//! runs here, outside the autodiff graph); [`input::NavBatch::from_samples`]
//! stacks samples of `T` frames into tensors; [`model::FusionNet::forward`]
//! (batched) or [`model::FusionNet::step`] (streaming) returns a
//! [`output::NavOutput`].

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
pub mod model;
pub mod output;
pub mod point_branch;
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
pub use output::{NavModel, NavOutput};
pub use transfuser::{TransFuser, TransFuserConfig};
