//! `fusenav synth`: procedural driving worlds laid out around real KITTI
//! trajectories (or seeded procedural ones), ray-cast into KITTI-format
//! camera images and Velodyne HDL-64E scans under day, dusk/dawn and night
//! light and fog, rain and snow, with moving cars, cyclists and pedestrians,
//! written in the KITTI odometry layout with the fusenav sidecar
//! (`fusenav_kitti::sidecar`: scenario tags, object boxes, BEV ground truth).
//!
//! Data flow per sequence: [`trajectory`] gives the ego poses and the road
//! line; [`layout`] lays roads, buildings, trees, lamps and parked cars out
//! around it; [`agents`] gives the moving objects their own trajectories;
//! per frame [`scene`] holds the world at that time, [`camera`] and [`lidar`]
//! ray-cast it ([`bvh`], [`geometry`], [`road`] for the ground) under
//! [`light`] and [`weather`], [`bev`] derives the ground truth, and
//! [`writer`] stores it all; [`generate`] runs a whole config, resumably.
//! [`objects`] holds the shape and agent-state types these share.

pub mod agents;
pub mod bev;
pub mod bvh;
pub mod calib;
pub mod camera;
pub mod config;
pub mod error;
pub mod expert;
pub mod generate;
pub mod geometry;
pub mod layout;
pub mod lidar;
pub mod light;
pub mod materials;
pub mod noise;
pub mod objects;
pub mod road;
pub mod scene;
pub mod sequence;
pub mod traffic;
pub mod trajectory;
pub mod weather;
pub mod writer;

pub use config::{
    CameraConfig, Driver, LidarConfig, LightsConfig, ScenarioChange, SequenceConfig, SynthConfig,
    TrajectorySource,
};
pub use error::{Result, SynthError};
pub use generate::{generate, Progress, Summary};
pub use sequence::{FrameOutput, SequenceRenderer};
