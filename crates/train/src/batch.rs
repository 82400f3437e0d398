//! From a loaded sample to what the network and the losses read: the
//! network input prepared on a loader thread, the targets kept as plain
//! numbers until the batch is stacked into tensors.

use burn::prelude::*;
use fusenav_core::nav::{RelativePose, Waypoints, POSE_DOF, WAYPOINTS};
use fusenav_data::SampleData;
use fusenav_model::{ModelError, NavSample};
use fusenav_points::PreprocessConfig;

/// A sample ready for a step: the network input and its targets.
#[derive(Clone, Debug)]
pub struct Prepared {
    pub input: NavSample,
    pub targets: TargetData,
}

/// Splits prepared samples into the network inputs and the targets, moving
/// the image and point buffers rather than copying them.
pub fn split(prepared: Vec<Prepared>) -> (Vec<NavSample>, Vec<TargetData>) {
    prepared.into_iter().map(|p| (p.input, p.targets)).unzip()
}

#[derive(Clone, Debug)]
pub struct TargetData {
    pub waypoints: Waypoints,
    pub command: usize,
    pub relative_pose: RelativePose,
    /// BEV classes, row-major in the layout of `fusenav_kitti::sidecar`.
    pub bev: Vec<u8>,
    /// The known health of (camera, LiDAR): 1 unless a training corruption
    /// degraded the sensor (`fusenav_data::augment::corrupt`).
    pub health: [f32; 2],
}

/// The network input of a sample (as evaluation and the runtime prepare
/// it) and its targets.
pub fn prepare(
    sample: &SampleData,
    steps: usize,
    preprocess: &PreprocessConfig,
) -> Result<Prepared, ModelError> {
    Ok(Prepared {
        input: NavSample::from_sample(sample, steps, preprocess)?,
        targets: TargetData::of(sample),
    })
}

impl TargetData {
    pub fn of(sample: &SampleData) -> Self {
        let t = &sample.targets;
        Self {
            waypoints: t.waypoints,
            command: t.command.index(),
            relative_pose: t.relative_pose,
            bev: sample.bev.cells.iter().map(|&c| c as u8).collect(),
            health: [1.0, 1.0],
        }
    }
}

/// The targets of a batch as tensors.
#[derive(Clone, Debug)]
pub struct TargetTensors {
    /// `[B, 10, 2]`
    pub waypoints: Tensor<3>,
    /// `[B]`
    pub command: Tensor<1, Int>,
    /// `[B, 6]`
    pub relative_pose: Tensor<2>,
    /// `[B * 64 * 64]` cell classes.
    pub bev: Tensor<1, Int>,
    /// `[B, 2]` (camera, LiDAR) health.
    pub health: Tensor<2>,
}

impl TargetTensors {
    pub fn new(targets: &[TargetData], device: &Device) -> Self {
        let b = targets.len();
        let waypoints: Vec<f32> = targets
            .iter()
            .flat_map(|t| t.waypoints.iter().flatten().copied())
            .collect();
        let command: Vec<i64> = targets.iter().map(|t| t.command as i64).collect();
        let pose: Vec<f32> = targets.iter().flat_map(|t| t.relative_pose).collect();
        let bev: Vec<i64> = targets
            .iter()
            .flat_map(|t| t.bev.iter().map(|&c| i64::from(c)))
            .collect();
        let cells = bev.len();
        let health: Vec<f32> = targets.iter().flat_map(|t| t.health).collect();
        Self {
            waypoints: Tensor::from_data(TensorData::new(waypoints, [b, WAYPOINTS, 2]), device),
            command: Tensor::from_data(TensorData::new(command, [b]), device),
            relative_pose: Tensor::from_data(TensorData::new(pose, [b, POSE_DOF]), device),
            bev: Tensor::from_data(TensorData::new(bev, [cells]), device),
            health: Tensor::from_data(TensorData::new(health, [b, 2]), device),
        }
    }
}
